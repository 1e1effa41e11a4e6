"""A ring message's cost in-process, as a message object vs as CDR bytes (colpitts_graph.cdr), side by side.

Rows (us per message, median of interleaved rounds): rclpy's ``serialize_message`` / ``deserialize_message`` vs the
codec's encode / decode of an OscillatorState; and what a ring node pays per message on a topic with one reader in
the same process (the composed layout's case, RING_QOS): filling and publishing a message object vs encoding and
publishing bytes, and taking a message object and reading its fields vs taking bytes (``raw=True``) and decoding.
And the whole step: the composed ring (master, slave, controller, publish logs on) spun in this process as fast as
possible, the main thread's CPU time per step (that thread does the publishes, takes and intra-process deliveries;
CPU time, so a busy machine inflates it less than a wall-clock rate), per 500-step segment. And the controller node
alone under each law (issue 20), fed an offline run's states as bytes, as its subscriptions give them, with a
reader of its inputs and estimates in the same process: its CPU time per step (take and decode, the law, the
publishes), the laws interleaved round by round.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from tempfile import TemporaryDirectory

import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from std_srvs.srv import SetBool, Trigger

from backstepping_controller.controller_node import ControllerNode
from colpitts_core.adaptive import DEFAULT_ADAPTATION_GAIN, AdaptiveLoop, adaptive_law
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.control import control_input
from colpitts_core.gains import PAPER_GAINS
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate
from colpitts_graph.cdr import OSCILLATOR_STATE
from colpitts_graph.node_support import set_stamp, stamp
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import CONTROL_TOPIC, ESTIMATES_TOPIC, RING_QOS
from colpitts_master.master_node import MasterNode
from colpitts_msgs.msg import ControlInput, OscillatorState, ParameterEstimates
from colpitts_slave.slave_node import SlaveNode

BATCH = 2000  # messages per round, well inside RING_QOS's depth
ROUNDS = 7
STATE = (0.25, -1.5, 3.0)
RING_STEPS = 10_000
SEGMENT_STEPS = 500
CONTROLLER_STEPS = 5000
CONTROLLER_ROUNDS = 5


def _per_message_us(rounds: list[float]) -> float:
    return statistics.median(rounds) / BATCH * 1e6


def _codec_rows() -> None:
    msg = OscillatorState()
    msg.header.frame_id = "master"
    data = serialize_message(msg)
    encode = OSCILLATOR_STATE.encoder("master")
    calls = {
        "rclpy serialize_message": lambda: serialize_message(msg),
        "cdr encode": lambda: encode(1, 2, 3, 0.003, *STATE),
        "rclpy deserialize_message": lambda: deserialize_message(data, OscillatorState),
        "cdr decode_fields": lambda: OSCILLATOR_STATE.decode_fields(data),
    }
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(ROUNDS):
        for name, call in calls.items():
            start = time.perf_counter()
            for _ in range(BATCH):
                call()
            times[name].append(time.perf_counter() - start)
    print("| OscillatorState | us per message |\n|---|---|")
    for name, rounds in times.items():
        print(f"| {name} | {_per_message_us(rounds):.2f} |")


def _publish_take_rows() -> None:
    rclpy.init()
    node = rclpy.create_node("bench_messages")
    try:
        pub_object = node.create_publisher(OscillatorState, "bench/object", RING_QOS)
        pub_bytes = node.create_publisher(OscillatorState, "bench/bytes", RING_QOS)
        sub_object = node.create_subscription(OscillatorState, "bench/object", lambda _: None, RING_QOS)
        sub_bytes = node.create_subscription(OscillatorState, "bench/bytes", lambda _: None, RING_QOS, raw=True)
        msg = OscillatorState()
        msg.header.frame_id = "master"
        encode = OSCILLATOR_STATE.encoder("master")
        decode = OSCILLATOR_STATE.decode_fields
        time.sleep(0.5)  # matching, in one process: immediate, but let discovery settle

        def publish_object(k: int) -> None:
            msg.step, msg.t = k, k * 1e-3
            set_stamp(msg.header, k * 1e-3)
            msg.x, msg.y, msg.z = STATE
            pub_object.publish(msg)

        def publish_bytes(k: int) -> None:
            sec, nanosec = divmod(k * 1_000_000, 1_000_000_000)
            pub_bytes.publish(encode(sec, nanosec, k, k * 1e-3, *STATE))

        def take_object() -> None:
            handle = sub_object.handle
            while (taken := handle.take_message(OscillatorState, False)) is not None:
                m = taken[0]
                _ = (m.step, m.x, m.y, m.z)

        def take_bytes() -> None:
            handle = sub_bytes.handle
            while (taken := handle.take_message(OscillatorState, True)) is not None:
                _ = decode(taken[0])

        rows = {"message object": (publish_object, take_object), "bytes + cdr": (publish_bytes, take_bytes)}
        result: dict[tuple[str, str], list[float]] = {(kind, what): [] for kind in rows for what in ("publish", "take")}
        for _ in range(ROUNDS):
            for kind, (publish, take) in rows.items():
                start = time.perf_counter()
                for k in range(BATCH):
                    publish(k)
                middle = time.perf_counter()
                take()
                end = time.perf_counter()
                result[kind, "publish"].append(middle - start)
                result[kind, "take"].append(end - middle)
        print("\n| one reader in the process (RING_QOS) | fill + publish, us | take + read, us |\n|---|---|---|")
        for kind in rows:
            publish_us, take_us = (_per_message_us(result[kind, what]) for what in ("publish", "take"))
            print(f"| {kind} | {publish_us:.1f} | {take_us:.1f} |")
    finally:
        node.destroy_node()
        rclpy.shutdown()


def _ring_step_row() -> None:
    with TemporaryDirectory(prefix="bench_messages_") as tmp:
        params = Path(tmp) / "parameters.yaml"
        master_only = f"    rtf: 0.0\n    steps: {RING_STEPS}\n"
        params.write_text(
            "".join(
                f"{name}:\n  ros__parameters:\n    publish_log: '{tmp}/{name}.log'\n"
                + (master_only if name == "colpitts_master" else "")
                for name in ("colpitts_master", "colpitts_slave", "backstepping_controller")
            )
        )
        rclpy.init(args=["--ros-args", "--params-file", str(params)])
        master, slave, controller = MasterNode(), SlaveNode(), ControllerNode()
        nodes = [master, slave, controller]
        spinner = Spinner(nodes)
        segments = []
        try:
            controller.on_enable(SetBool.Request(data=True), SetBool.Response())
            for start in (slave.on_start, master.on_start):
                while not start(Trigger.Request(), Trigger.Response()).success:
                    spinner.spin_once(0.05)
            while slave._step < RING_STEPS:
                first, cpu = slave._step, time.thread_time()
                while slave._step < min(first + SEGMENT_STEPS, RING_STEPS):
                    spinner.spin_once(0.1)
                segments.append((time.thread_time() - cpu) / (slave._step - first))
        finally:
            spinner.close()
            for node in nodes:
                node.destroy_node()
            rclpy.shutdown()
    segments.sort()
    print(
        f"\ncomposed ring in this process, as fast as possible, {RING_STEPS} steps: main-thread CPU per step "
        f"{statistics.median(segments) * 1e6:.0f} us (median of {len(segments)} segments of {SEGMENT_STEPS}; "
        f"least {segments[0] * 1e6:.0f} us)"
    )


def _controller_step(law: str, master: list, slave: list, *, estimates_read: bool) -> float:
    """The controller node's CPU time per step (s) under ``law``, fed ``master`` and ``slave`` (encoded states);
    ``estimates_read``: with a reader of the estimates (so that the adaptive law publishes them)."""
    readers = int(estimates_read)
    rclpy.init(args=["--ros-args", "-p", f"law:={law}", "-p", f"estimates_min_subscribers:={readers}"])
    controller, reader = ControllerNode(), rclpy.create_node("bench_controller_reader")
    reader.create_subscription(ControlInput, CONTROL_TOPIC, lambda _: None, RING_QOS, raw=True)
    if estimates_read:
        reader.create_subscription(ParameterEstimates, ESTIMATES_TOPIC, lambda _: None, RING_QOS, raw=True)
    spinner = Spinner([controller, reader])
    try:
        controller.on_enable(SetBool.Request(data=True), SetBool.Response())
        controller.on_master_state(master[0])
        controller.on_slave_state(slave[0])
        while controller.status()[2]["step"] == 0:  # U_0 waits for the reader's subscriptions to match
            spinner.spin_once(0.01)
        cpu = time.thread_time()
        for j in range(1, len(master)):
            controller.on_master_state(master[j])
            controller.on_slave_state(slave[j])
        return (time.thread_time() - cpu) / (len(master) - 1)
    finally:
        spinner.close()
        controller.destroy_node()
        reader.destroy_node()
        rclpy.shutdown()


def _controller_step_rows() -> None:
    """The controller alone, per step, under each law (the adaptive one with a slave whose a, d are off, so that
    its estimates move), interleaved; the states are an offline run's, so the node computes what it would in the
    ring."""
    conditions = Conditions(slave_params=with_mismatch(PAPER_PARAMS, (0.1, 0.0, 0.0, 0.05, 0.0)))
    scenario = Scenario(dt=1e-3, t_final=CONTROLLER_STEPS * 1e-3, conditions=conditions, law=adaptive_law())
    run = simulate(scenario, PAPER_GAINS)
    encode_master, encode_slave = OSCILLATOR_STATE.encoder("master"), OSCILLATOR_STATE.encoder("slave")
    times = [k * scenario.dt for k in range(CONTROLLER_STEPS)]
    master = [encode_master(*stamp(t), k, t, *run.master[k]) for k, t in enumerate(times)]
    slave = [encode_slave(*stamp(t), k, t, *run.slave[k]) for k, t in enumerate(times)]
    cases = {
        "paper's law": ("paper", False),
        f"adaptive law (gain {DEFAULT_ADAPTATION_GAIN:g}), estimates not read": ("adaptive", False),
        "adaptive law, estimates read (published every step)": ("adaptive", True),
    }
    steps: dict[str, list[float]] = {case: [] for case in cases}
    for _ in range(CONTROLLER_ROUNDS):
        for case, (law, read) in cases.items():
            steps[case].append(_controller_step(law, master, slave, estimates_read=read))
    print(
        f"\ncontroller node alone, {CONTROLLER_STEPS} steps, CPU us per step (median of {CONTROLLER_ROUNDS} "
        "interleaved rounds; the rounds)\n| case | us per step | x paper's | rounds |\n|---|---|---|---|"
    )
    paper = statistics.median(steps["paper's law"])
    for case, rounds in steps.items():
        median = statistics.median(rounds)
        shown = ", ".join(f"{t * 1e6:.1f}" for t in rounds)
        print(f"| {case} | {median * 1e6:.1f} | {median / paper:.2f} | {shown} |")
    _law_alone_row(run)


def _law_alone_row(run) -> None:
    """The laws' arithmetic alone, as the node calls it: ``control_input`` vs ``AdaptiveLoop.input`` (its
    identifier update and input), on the run's states, interleaved."""
    params = PAPER_PARAMS.as_tuple()
    states = [(*run.master[k], *run.slave[k]) for k in range(CONTROLLER_STEPS)]
    k1, k3 = PAPER_GAINS.k1, PAPER_GAINS.k3
    times: dict[str, list[float]] = {"control_input": [], "AdaptiveLoop.input": []}
    for _ in range(CONTROLLER_ROUNDS):
        cpu = time.thread_time()
        for state in states:
            control_input(*state, k1, k3, params)
        times["control_input"].append((time.thread_time() - cpu) / len(states))
        loop = AdaptiveLoop(run.scenario.law, k1=k1, k3=k3, params=params, h=run.scenario.dt)
        cpu = time.thread_time()
        for k, state in enumerate(states):
            loop.input(*state, run.u[k - 1])
        times["AdaptiveLoop.input"].append((time.thread_time() - cpu) / len(states))
    print(
        "the laws alone, us per step (median of interleaved rounds): "
        + ", ".join(f"{name} {statistics.median(rounds) * 1e6:.2f}" for name, rounds in times.items())
    )


def main() -> None:
    _codec_rows()
    _publish_take_rows()
    _ring_step_row()
    _controller_step_rows()


if __name__ == "__main__":
    main()
