"""The publish logs consumed as they grow, in this process: the nodes' writers (``PublishLog``) and the launcher's
consumer (``RunLogs``): bounded disk for a run of any length, a writer that waits for a lagging reader, and a
summary equal to the one of the whole logs, whatever the chunks the bytes come in."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from colpitts_bringup.run_logs import RunLogs, log_path
from colpitts_bringup.summary import StatesFile
from colpitts_core.run_record import RunRecord, enable_timeline, gains_timeline, tss_after_enable
from colpitts_graph import publish_log
from colpitts_graph.topics import CONTROLLER_NODE, MASTER_NODE, SLAVE_NODE

RING = (MASTER_NODE, SLAVE_NODE, CONTROLLER_NODE)
DT, DELAY = 1e-3, 2


def _run(n: int, *, seed: int) -> dict[str, np.ndarray]:
    """The three logs' records of a run of n steps at 1 kHz real time, as the nodes would write them: the
    controller on from step 300 with a delay of 2 steps, k3 changed at step 900, a few late steps."""
    rng = np.random.default_rng(seed)
    k = np.arange(n + 1)
    t0 = 1000.0
    master = np.zeros(n + 1, publish_log.STATE_RECORD)
    master["published"], master["deadline"], master["step"] = t0 + (k - 10) * DT, t0 + (k + 1) * DT, k
    slave = np.zeros(n + 1, publish_log.STATE_RECORD)
    slave["published"] = t0 + k * DT - 4e-4 + (rng.random(n + 1) < 0.01) * rng.exponential(2e-3, n + 1)
    slave["deadline"], slave["step"] = np.nan, k
    for name in ("x", "y", "z"):
        master[name] = rng.normal(size=n + 1)
        slave[name] = master[name] + rng.normal(size=n + 1) * np.exp(-k / 500)
    control = np.zeros(n, publish_log.CONTROL_RECORD)
    control["published"], control["step"] = t0 + k[:-1] * DT, k[:-1]
    control["measured"] = np.where(k[:-1] >= DELAY, k[:-1] - DELAY, -1)
    control["enabled"] = k[:-1] >= 300 + DELAY
    control["u"] = rng.normal(size=n) * control["enabled"]
    control["k1"], control["k3"] = 1e-7, np.where(k[:-1] >= 900, 3.0, 2.5)
    return {MASTER_NODE: master, SLAVE_NODE: slave, CONTROLLER_NODE: control}


def _whole(run: dict[str, np.ndarray]) -> tuple[RunRecord, np.ndarray, np.ndarray, np.ndarray]:
    """The run's record and its steps' release, deadline and finish times, from the whole logs."""
    master, slave, control = (run[node] for node in RING)
    record = RunRecord(
        dt=DT,
        delay_steps=DELAY,
        master=np.stack([master[c] for c in "xyz"], axis=1),
        slave=np.stack([slave[c] for c in "xyz"], axis=1),
        u=control["u"],
        enabled=control["enabled"],
        gains=np.stack([control[g] for g in ("k1", "k2", "k3")], axis=1),
    )
    return record, master["published"][:-1], master["deadline"][:-1], slave["published"][1:]


def _check_against_the_whole_logs(logs: RunLogs, run: dict[str, np.ndarray]) -> None:
    """``logs``' summary is the whole logs' as the launcher computed it before it streamed them: the record's
    facts, to the bit; every timing figure exact, the latency percentiles to the histogram's 0.5 µs."""
    facts, stats = logs.finish()
    record, released, deadline, finished = _whole(run)
    assert facts.enable_step == record.enable_step == 300
    assert facts.tss_after_enable == tss_after_enable(record)
    assert facts.final_error_norm == float(np.linalg.norm(record.error[-1]))
    assert facts.gains == gains_timeline(record) and facts.enable == enable_timeline(record)
    assert facts.diverged_at_step is None
    late, latency = finished > deadline, 1e3 * (finished - released)
    assert stats["overruns"] == np.count_nonzero(late) > 0
    assert stats["late_episodes"] == int(late[0]) + np.count_nonzero(late[1:] & ~late[:-1])
    assert stats["lateness_ms_max"] == float(1e3 * np.max(finished - deadline))
    assert stats["achieved_rate_hz"] == len(finished) / float(finished[-1] - released[0])
    assert stats["latency_ms_max"] == float(latency.max())
    for key, q in (("latency_ms_p50", 50), ("latency_ms_p99", 99)):
        assert abs(stats[key] - np.percentile(latency, q)) <= 0.5e-3


class _Trickle:
    """A byte source that gives a log's bytes a few at a time, cut anywhere (as a network stream would)."""

    def __init__(self, data: bytes, rng: np.random.Generator) -> None:
        self.data, self.rng, self.sent = data, rng, 0

    def wants_reading(self) -> bool:
        return self.sent < len(self.data)

    def read(self) -> bytes:
        size = int(self.rng.choice([0, 1, 7, 48, 1000, 20_000]))
        chunk = self.data[self.sent : self.sent + size]
        self.sent += len(chunk)
        return chunk


@pytest.mark.parametrize("seed", [1, 2])
def test_the_streamed_summary_equals_the_whole_logs_whatever_the_chunks(seed, tmp_path):
    n = 3000
    run = _run(n, seed=seed)
    rng = np.random.default_rng(seed)
    sources = {node: _Trickle(records.tobytes(), rng) for node, records in run.items()}
    states = StatesFile(tmp_path, n_steps=n, dt=DT)
    logs = RunLogs(sources, n_steps=n, dt=DT, delay_steps=DELAY, rtf=1.0, states=states)
    while any(source.sent < len(source.data) for source in sources.values()):
        logs.consume()
    logs.consume()
    _check_against_the_whole_logs(logs, run)
    states.save(str(tmp_path / "states.npz"))
    saved, (record, *_) = np.load(tmp_path / "states.npz"), _whole(run)
    for name in ("t", "master", "slave", "u", "enabled", "gains"):
        assert np.array_equal(saved[name], getattr(record, name)), name
    assert float(saved["dt"]) == DT


def _writers(log_dir: Path, segment: int) -> tuple[list[Node], dict[str, publish_log.PublishLog]]:
    """The three nodes' publish logs in ``log_dir``, ``segment`` records per file. They do not wait for their
    reader (the launcher's nodes would): the bound must hold by the consumer alone, and a consumer that did not
    delete fails the test instead of hanging it."""
    nodes, writers = [], {}
    for node_name, dtype in zip(RING, (publish_log.STATE_RECORD, publish_log.STATE_RECORD, publish_log.CONTROL_RECORD)):
        overrides = [
            Parameter("publish_log", value=str(log_path(log_dir, node_name))),
            Parameter("publish_log_segment", value=segment),
        ]
        nodes.append(Node(f"{node_name}_log", parameter_overrides=overrides))
        writers[node_name] = publish_log.PublishLog(nodes[-1], dtype)
    return nodes, writers


def _disk(log_dir: Path) -> int:
    return sum(path.stat().st_size for path in log_dir.iterdir())


def test_a_long_runs_logs_take_at_most_two_segments_of_disk_while_the_launcher_consumes_them(context, tmp_path):
    n, segment = 30_000, publish_log.BLOCK_RECORDS  # 30 segments of each log
    run = _run(n, seed=3)
    nodes, writers = _writers(tmp_path, segment)
    logs = RunLogs.in_directory(tmp_path, n_steps=n, dt=DT, delay_steps=DELAY, rtf=1.0)
    # Two segments of each log, and one block more at shutdown.
    bound = (2 * segment + publish_log.BLOCK_RECORDS) * (
        2 * publish_log.STATE_RECORD.itemsize + publish_log.CONTROL_RECORD.itemsize
    )
    largest, segments = 0, set()
    try:
        for k in range(n + 1):  # in the ring's order: M_k, U_k, S_{k+1}; the launcher polls every 500 steps
            writers[MASTER_NODE].append(*run[MASTER_NODE][k].tolist())
            if k < n:
                writers[CONTROLLER_NODE].append(*run[CONTROLLER_NODE][k].tolist())
            writers[SLAVE_NODE].append(*run[SLAVE_NODE][k].tolist())
            if k % 500 == 0:
                largest = max(largest, _disk(tmp_path))
                segments |= {path.name for path in tmp_path.iterdir()}
                logs.tick()  # as the launcher's driver: it reads at once a log that has ended a segment
    finally:
        for writer in writers.values():
            writer.close()
        for node in nodes:
            node.destroy_node()
    largest = max(largest, _disk(tmp_path))
    logs.consume()
    assert largest <= bound
    assert len(segments) > 3 * 25  # the logs went through their segments, and the consumer deleted them
    _check_against_the_whole_logs(logs, run)


def test_a_node_waits_for_a_lagging_reader_instead_of_a_third_segment(context, tmp_path):
    overrides = [
        Parameter("publish_log", value=str(tmp_path / "log.bin")),
        Parameter("publish_log_segment", value=publish_log.BLOCK_RECORDS),
        Parameter("publish_log_consumed", value=True),
    ]
    node = Node("lagging_reader_log", parameter_overrides=overrides)
    writer = publish_log.PublishLog(node, publish_log.STATE_RECORD)
    n = 5 * publish_log.BLOCK_RECORDS

    def write() -> None:
        for k in range(n):
            writer.append(0.0, 0.0, k, float(k), 0.0, 0.0)
        writer.close()

    thread = threading.Thread(target=write)
    thread.start()
    try:
        full = 2 * publish_log.BLOCK_RECORDS * publish_log.STATE_RECORD.itemsize
        while _disk(tmp_path) < full and thread.is_alive():  # until the writer has filled two segments
            time.sleep(0.01)
        time.sleep(0.2)  # room to begin a third, had it not waited
        assert thread.is_alive() and sorted(p.name for p in tmp_path.iterdir()) == ["log.bin.0", "log.bin.1"]
        reader = publish_log.RecordReader(publish_log.SegmentSource(tmp_path / "log.bin"), publish_log.STATE_RECORD)
        steps = []
        while thread.is_alive() or not steps or steps[-1] < n - 1:
            steps += reader.read()["step"].tolist()
            assert len(list(tmp_path.iterdir())) <= 2
            time.sleep(0.01)
        assert steps == list(range(n))
        assert not publish_log.segment_path(tmp_path / "log.bin", 3).exists()  # read and deleted: only the last is left
    finally:
        thread.join(timeout=60)
        node.destroy_node()
