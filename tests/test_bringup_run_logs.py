"""The publish logs consumed as they grow, in this process: the nodes' writers (``PublishLog``), their
``~/publish_log`` services and the launcher's consumer (``RunLogs`` over ``LogTransfer``s, real DDS): bounded disk
for a run of any length, a transfer cut short or corrupted a failure, and a summary equal to the one of the whole
logs, whatever the chunks the bytes come in, its timing from the master's clock alone."""

from __future__ import annotations

import time

import numpy as np
import pytest
from in_process import spin_until
from rclpy.node import Node
from rclpy.parameter import Parameter

from colpitts_bringup.log_transfer import LogTransfer
from colpitts_bringup.run_logs import LOG_RECORDS, IncompleteLogError, RunLogs, expected_records
from colpitts_bringup.summary import StatesFile
from colpitts_core.run_record import RunRecord, enable_timeline, gains_timeline, tss_after_enable
from colpitts_graph import publish_log
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import CONTROLLER_NODE, MASTER_NODE, SLAVE_NODE
from colpitts_msgs.srv import PublishLogChunk

RING = (MASTER_NODE, SLAVE_NODE, CONTROLLER_NODE)
DT, DELAY = 1e-3, 2
SLAVE_CLOCK = -7.5e5  # where the slave's host's monotonic clock stands when the master's reads 0


def _run(n: int, *, seed: int) -> dict[str, np.ndarray]:
    """The three logs' records of a run of n steps at 1 kHz real time, as the nodes would write them: the
    controller on from step 300 with a delay of 2 steps, k3 changed at step 900, a few late steps; the slave on
    another host (its publish times on a clock of its own)."""
    rng = np.random.default_rng(seed)
    k = np.arange(n + 1)
    t0 = 1000.0
    master = np.zeros(n + 1, publish_log.MASTER_RECORD)
    master["published"], master["deadline"], master["step"] = t0 + (k - 10) * DT, t0 + (k + 1) * DT, k
    # S_{k+1} arrived at the master: 0.4 ms before the deadline, or late now and then; none after M_N.
    arrived = t0 + (k + 1) * DT - 4e-4 + (rng.random(n + 1) < 0.01) * rng.exponential(2e-3, n + 1)
    master["finished"] = np.where(k < n, arrived, np.nan)
    slave = np.zeros(n + 1, publish_log.STATE_RECORD)
    slave["published"] = SLAVE_CLOCK + t0 + k * DT + rng.normal(scale=1e-3, size=n + 1)
    slave["deadline"], slave["step"] = np.nan, k
    for name in ("x", "y", "z"):
        master[name] = rng.normal(size=n + 1)
        slave[name] = master[name] + rng.normal(size=n + 1) * np.exp(-k / 500)
    control = np.zeros(n, publish_log.CONTROL_RECORD)
    control["published"], control["step"] = SLAVE_CLOCK + t0 + k[:-1] * DT, k[:-1]
    control["measured"] = np.where(k[:-1] >= DELAY, k[:-1] - DELAY, -1)
    control["enabled"] = k[:-1] >= 300 + DELAY
    control["u"] = rng.normal(size=n) * control["enabled"]
    control["k1"], control["k3"] = 1e-7, np.where(k[:-1] >= 900, 3.0, 2.5)
    return {MASTER_NODE: master, SLAVE_NODE: slave, CONTROLLER_NODE: control}


def _whole(run: dict[str, np.ndarray]) -> tuple[RunRecord, np.ndarray, np.ndarray, np.ndarray]:
    """The run's record and its steps' release, deadline and finish times (the master's clock), from the whole
    logs."""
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
    return record, master["published"][:-1], master["deadline"][:-1], master["finished"][:-1]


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

    def problem(self) -> None:
        return None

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


class _LogNode(Node):
    """A ring node's publish log and its service, as ``RingNode`` makes them (in a directory of its own)."""

    def __init__(self, name: str, segment: int) -> None:
        super().__init__(f"{name}_log", parameter_overrides=[Parameter("publish_log_segment", value=segment)])
        self.log = publish_log.PublishLog(self, LOG_RECORDS[name])
        self.create_service(PublishLogChunk, "~/publish_log", self.log.serve)

    def destroy_node(self) -> None:
        self.log.close()
        super().destroy_node()


def _served(n: int, segment: int) -> tuple[list[Node], dict[str, _LogNode], RunLogs, Spinner]:
    """Three nodes' served logs of a run of ``n`` steps, and the launcher's node pulling them (``RunLogs``)."""
    writers = {name: _LogNode(name, segment) for name in RING}
    launcher = Node("launcher_log_test")
    records = expected_records(n)
    transfers = {name: LogTransfer(launcher, f"{name}_log", records=records[name]) for name in RING}
    logs = RunLogs(transfers, n_steps=n, dt=DT, delay_steps=DELAY, rtf=1.0)
    nodes = [*writers.values(), launcher]
    return nodes, writers, logs, Spinner(nodes)


def _pull(logs: RunLogs, spinner: Spinner) -> None:
    """The launcher's look of a second: a request to each node (``consume``), each answer taken at its next poll."""
    logs.consume()
    spin_until(spinner, lambda: all(t.wants_reading() for t in logs.sources.values()), poll_s=0.01)
    logs.tick()


def _collect(logs: RunLogs, spinner: Spinner) -> None:
    """Pull until every log is whole or failed, as the launcher's driver does after the last step."""
    for transfer in logs.sources.values():
        transfer.finishing = True

    def collected() -> bool:
        logs.consume()
        return all(t.whole or t.error is not None for t in logs.sources.values())

    spin_until(spinner, collected, timeout_s=60.0, poll_s=0.01)


def test_a_long_runs_logs_are_pulled_over_the_services_in_at_most_two_segments_of_disk(context):
    n, segment = 12_000, publish_log.BLOCK_RECORDS  # 12 segments of each log
    run = _run(n, seed=3)
    nodes, writers, logs, spinner = _served(n, segment)
    directories = {name: writer.log.directory for name, writer in writers.items()}
    # Two segments and a block of each log, and a block more (appended since the last pull).
    bound = sum(publish_log.log_bytes(LOG_RECORDS[name], segment_records=segment) for name in RING)
    bound += publish_log.BLOCK_RECORDS * sum(record.itemsize for record in LOG_RECORDS.values())
    largest, segments = 0, set()
    try:
        spin_until(spinner, lambda: all(t._client.service_is_ready() for t in logs.sources.values()))
        for k in range(n + 1):  # in the ring's order: U_k, S_{k+1}, M_k (logged once S_{k+1} came)
            if k < n:
                writers[CONTROLLER_NODE].log.append(*run[CONTROLLER_NODE][k].tolist())
            writers[SLAVE_NODE].log.append(*run[SLAVE_NODE][k].tolist())
            writers[MASTER_NODE].log.append(*run[MASTER_NODE][k].tolist())
            if k % 500 == 0:  # the launcher's pull once a second (of 500 steps here)
                largest = max(largest, sum(_disk(path) for path in directories.values()))
                segments |= {(name, p.name) for name, path in directories.items() for p in path.iterdir()}
                _pull(logs, spinner)
        _collect(logs, spinner)
    finally:
        spinner.close()
        for node in nodes:
            node.destroy_node()
    assert largest <= bound
    assert len(segments) > 3 * 10  # the logs went through their segments, and the nodes deleted those pulled
    assert not any(path.exists() for path in directories.values())  # each node's own directory, gone with it
    _check_against_the_whole_logs(logs, run)


def _disk(log_dir) -> int:
    return sum(path.stat().st_size for path in log_dir.iterdir())


def _half_served(n: int) -> tuple[list[Node], dict[str, _LogNode], RunLogs, Spinner]:
    """The logs of an n-step run served whole, the launcher's transfers ready."""
    run = _run(n, seed=4)
    nodes, writers, logs, spinner = _served(n, publish_log.BLOCK_RECORDS)
    for name, writer in writers.items():
        for record in run[name]:
            writer.log.append(*record.tolist())
    spin_until(spinner, lambda: all(t._client.service_is_ready() for t in logs.sources.values()))
    return nodes, writers, logs, spinner


def test_a_transfer_of_a_corrupted_log_is_a_failed_run_not_another_one(context):
    nodes, writers, logs, spinner = _half_served(3000)
    try:
        writers[SLAVE_NODE].log.flush()
        first = publish_log.segment_path(writers[SLAVE_NODE].log.directory / "publish_log.bin", 0)
        with first.open("r+b") as file:  # a byte of S_3's x changed on the way
            file.seek(3 * publish_log.STATE_RECORD.itemsize + 24)
            file.write(b"\x7f")
        _collect(logs, spinner)
    finally:
        spinner.close()
        for node in nodes:
            node.destroy_node()
    with pytest.raises(IncompleteLogError, match="node colpitts_slave_log's publish log came corrupted"):
        logs.finish()


def test_a_transfer_cut_short_or_never_answered_is_a_failed_run_not_a_shorter_one(context):
    n = 3000
    nodes, writers, logs, spinner = _half_served(n)
    try:
        transfer = logs.sources[CONTROLLER_NODE]
        transfer.finishing = True
        spin_until(spinner, lambda: (logs.consume(), transfer.received > 0)[1], poll_s=0.01)
        spinner.close()
        writers[CONTROLLER_NODE].destroy_node()  # gone after its first chunk
        nodes.remove(writers[CONTROLLER_NODE])
        spinner = Spinner(nodes)
        end = time.monotonic() + 1.0
        spin_until(spinner, lambda: (logs.consume(), time.monotonic() > end)[1], poll_s=0.01)
    finally:
        spinner.close()
        for node in nodes:
            node.destroy_node()
    with pytest.raises(
        IncompleteLogError,
        match=r"node backstepping_controller_log's publish log did not come whole: "
        rf"\d+ bytes of {n * publish_log.CONTROL_RECORD.itemsize}$",
    ):
        logs.finish()
    launcher = Node("launcher_without_nodes")
    transfers = {name: LogTransfer(launcher, f"{name}_absent", records=1) for name in RING}
    absent = RunLogs(transfers, n_steps=1, dt=DT, delay_steps=0, rtf=1.0)
    absent.consume()
    with pytest.raises(
        IncompleteLogError,
        match="colpitts_master_absent's publish log did not come whole: 0 bytes "
        r"\(the node never answered\)",
    ):
        absent.finish()
    launcher.destroy_node()
