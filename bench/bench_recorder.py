"""Recorder benchmarks: the bag writer's ceiling, the recorder node's ceiling over DDS, the cost on the graph.

1. ``BagWriter.write`` alone (no ROS): messages/s for each chunk compression.
2. The recorder process fed by publishers in this process: paced rates
   (messages recorded vs published, CPU per message), and the graph's 1 kHz
   mix with and without batched takes (CPU share of a core).
3. The launcher with and without ``--record``: as fast as possible, and at
   1 kHz real time (steps, overruns, steps missing from the bag).
Figures are provisional on a shared machine; compare rows of one run.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

N_WRITE = 200_000
PACED_RATES = (2_000, 5_000, 10_000, 20_000, 40_000)
PACED_SECONDS = 2.0
GRAPH_SECONDS = 5.0


def bench_writer(tmp: Path) -> None:
    from rclpy.serialization import serialize_message

    from colpitts_msgs.msg import OscillatorState
    from colpitts_recorder.bag_writer import BagWriter, WriterOptions
    from colpitts_recorder.message_definitions import message_definition

    data = serialize_message(OscillatorState(step=123456, t=123.456, x=1.0, y=2.0, z=3.0))
    definition = message_definition("colpitts_msgs/msg/OscillatorState")
    print(f"{'BagWriter.write':<28} {'msgs':>8} {'msgs/s':>10} {'bytes/msg':>10}")
    for compression in ("zstd", "lz4", "none"):
        bag = tmp / f"w_{compression}"
        start = time.perf_counter()
        with BagWriter(bag, WriterOptions(compression=compression)) as writer:
            writer.add_topic("/master/state", definition, offered_qos_profiles=[])
            for k in range(N_WRITE):
                writer.write("/master/state", data, log_time_ns=k * 1_000_000, publish_time_ns=k)
        elapsed = time.perf_counter() - start
        size = writer.path.stat().st_size
        print(f"{'  ' + compression:<28} {N_WRITE:>8} {N_WRITE / elapsed:>10.0f} {size / N_WRITE:>10.1f}")


def bench_recorder_node(tmp: Path) -> None:
    """The recorder process fed from this process; its CPU from wait4's rusage, start-up subtracted.

    Paced: /master/state alone at rising rates, published in 10 ms slots.
    1 kHz: the graph's mix (/clock, both states, /controller/u) one step per ms,
    with the default batch period and with ``--batch-period 0`` (a take per wake-up).
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from colpitts_graph.topics import CLOCK_QOS, RING_QOS
    from colpitts_msgs.msg import ControlInput, OscillatorState
    from colpitts_recorder.metadata import read_metadata

    rclpy.init()
    node = Node("bench_recorder_feeder")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    state = node.create_publisher(OscillatorState, "/master/state", RING_QOS)
    others = [
        (node.create_publisher(Clock, "/clock", CLOCK_QOS), Clock()),
        (node.create_publisher(OscillatorState, "/slave/state", RING_QOS), OscillatorState()),
        (node.create_publisher(ControlInput, "/controller/u", RING_QOS), ControlInput()),
    ]

    def record(bag: Path, publish, publishers, *extra: str) -> tuple[int, float]:
        """(messages recorded, recorder CPU seconds) while ``publish()`` runs."""
        recorder = subprocess.Popen(
            [sys.executable, "-m", "colpitts_recorder", str(bag), *extra],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        # Wait for the publishers' side of the match, the one that decides delivery (~/ready
        # would wait for every recorded topic, and some have no publisher here).
        deadline = time.monotonic() + 60
        while any(p.get_subscription_count() < 1 for p in publishers):
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise TimeoutError("recorder not matched")
        publish()
        for p in publishers:
            p.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
        recorder.send_signal(signal.SIGINT)
        _, _, usage = os.wait4(recorder.pid, 0)
        recorded = sum(t.message_count for t in read_metadata(bag).topics if t.name != "/parameter_events")
        return recorded, usage.ru_utime + usage.ru_stime

    def paced(rate: int) -> None:
        n, msg = int(rate * PACED_SECONDS), OscillatorState()
        start, sent = time.perf_counter(), 0
        while sent < n:  # 10 ms slots: publish what is due, then sleep (leave the CPU to the recorder)
            due = min(n, int((time.perf_counter() - start) * rate) + 1)
            while sent < due:
                msg.step = sent
                state.publish(msg)
                sent += 1
            time.sleep(0.01)

    def one_khz() -> None:
        start, msg = time.perf_counter(), OscillatorState()
        for k in range(int(GRAPH_SECONDS * 1000)):
            while time.perf_counter() < start + k * 1e-3:
                time.sleep(0.0002)
            state.publish(msg)
            for publisher, message in others:
                publisher.publish(message)

    try:
        _, idle = record(tmp / "idle", lambda: None, [state])
        print(
            f"\n{'recorder over DDS (paced)':<28} {'rate':>8} {'sent':>8} {'recorded':>9} {'lost':>6} "
            f"{'cpu us/msg':>11}"
        )
        for rate in PACED_RATES:
            recorded, cpu = record(tmp / f"paced_{rate}", lambda rate=rate: paced(rate), [state])
            n = int(rate * PACED_SECONDS)
            print(
                f"{'':<28} {rate:>8} {n:>8} {recorded:>9} {n - recorded:>6} "
                f"{(cpu - idle) / max(recorded, 1) * 1e6:>11.0f}"
            )
        print(
            f"\n{'recorder, 1 kHz x 4 topics':<28} {'batch':>8} {'sent':>8} {'recorded':>9} {'lost':>6} "
            f"{'cpu cores':>11}"
        )
        publishers = [state] + [p for p, _ in others]
        for label, extra in (("5 ms", ()), ("0", ("--batch-period", "0"))):
            recorded, cpu = record(tmp / f"khz_{len(extra)}", one_khz, publishers, *extra)
            n = 4 * int(GRAPH_SECONDS * 1000)
            print(f"{'':<28} {label:>8} {n:>8} {recorded:>9} {n - recorded:>6} {(cpu - idle) / GRAPH_SECONDS:>11.2f}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _launch(tmp: Path, name: str, *, rtf: str, record: bool) -> dict:
    args = [
        sys.executable,
        "-m",
        "colpitts_bringup",
        "--duration",
        str(GRAPH_SECONDS),
        "--enable-at",
        "1",
        "--rtf",
        rtf,
        "--json",
    ]
    bag = tmp / name
    if record:
        args += ["--record", str(bag)]
    result = subprocess.run(args, capture_output=True, text=True, timeout=600, check=False)
    if result.returncode != 0:
        return {"error": result.stderr.strip().splitlines()[-1] if result.stderr.strip() else "failed"}
    summary = json.loads(result.stdout)
    if record:
        from colpitts_recorder.metadata import read_metadata

        counts = {t.name: t.message_count for t in read_metadata(bag).topics}
        summary["missing"] = max(0, summary["steps"] + 1 - counts.get("/master/state", 0))
    return summary


def bench_graph(tmp: Path) -> None:
    print(
        f"\n{'graph, ' + str(GRAPH_SECONDS) + ' s of sim time':<28} {'record':>7} {'steps/s':>9} {'wall s':>7} "
        f"{'overruns':>9} {'missing':>8}"
    )
    for label, rtf in (("as fast as possible", "0"), ("1 kHz real time", "1")):
        for record in (False, True):
            s = _launch(tmp, f"graph_{rtf}_{int(record)}", rtf=rtf, record=record)
            if "error" in s:
                print(f"{'  ' + label:<28} {record!s:>7} error: {s['error']}")
                continue
            rate, wall = s.get("achieved_rate_hz"), s.get("wall_time_s")
            print(
                f"{'  ' + label:<28} {record!s:>7} {rate or float('nan'):>9.0f} {wall or float('nan'):>7.2f} "
                f"{s.get('overruns') if s.get('overruns') is not None else '-':>9} "
                f"{s.get('missing', '-'):>8}"
            )


def main() -> None:
    tmp = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    try:
        bench_writer(tmp)
        bench_recorder_node(tmp)
        bench_graph(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
