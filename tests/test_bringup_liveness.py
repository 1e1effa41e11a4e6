"""colpitts_bringup.liveness with a fake clock and fake kernel readings: stopped, hung and slow told apart."""

from __future__ import annotations

import os

from colpitts_bringup.liveness import (
    DEFAULT_HANG_TIMEOUT_S,
    STOPPED_AFTER_S,
    LivenessWatch,
    ThreadReading,
    WatchedProcess,
    read_thread,
)

SLAVE = WatchedProcess("node colpitts_slave", 123, ("colpitts_slave",))
CONTAINER = WatchedProcess("container c (a, b)", 77, ("a", "b"))


class FakeKernel:
    """``read`` for the watch: the state and main-thread CPU time the test sets, per pid."""

    def __init__(self) -> None:
        self.readings: dict[int, ThreadReading | None] = {}

    def read(self, pid: int) -> ThreadReading | None:
        return self.readings.get(pid)


def _watch(
    *processes: WatchedProcess, hang_timeout_s: float = DEFAULT_HANG_TIMEOUT_S
) -> tuple[LivenessWatch, FakeKernel]:
    kernel = FakeKernel()
    return LivenessWatch(processes, hang_timeout_s=hang_timeout_s, read=kernel.read), kernel


def test_a_stopped_process_is_named_once_its_node_is_silent_for_half_a_second():
    watch, kernel = _watch(SLAVE)
    kernel.readings[123] = ThreadReading("S", 1000)
    assert watch.check(now=0.0, silent_for={"colpitts_slave": 0.1}) is None
    kernel.readings[123] = ThreadReading("T", 2000)
    assert watch.check(now=0.3, silent_for={"colpitts_slave": 0.3}) is None  # a moment's stop is not a verdict
    verdict = watch.check(now=0.6, silent_for={"colpitts_slave": STOPPED_AFTER_S + 0.1})
    assert verdict == "node colpitts_slave, pid 123 is stopped (SIGSTOP?): no heartbeat from colpitts_slave for 0.6 s"
    kernel.readings[123] = ThreadReading("t", 2000)
    assert "stopped by a debugger" in watch.check(now=0.7, silent_for={"colpitts_slave": 0.7})


def test_a_silent_node_whose_main_thread_does_not_run_is_hung_after_the_timeout():
    watch, kernel = _watch(SLAVE, hang_timeout_s=4.0)
    kernel.readings[123] = ThreadReading("S", 5000)
    for now in (0.0, 1.0, 2.0, 3.9):  # asleep and silent, not yet for the timeout
        assert watch.check(now=now, silent_for={"colpitts_slave": now}) is None
    verdict = watch.check(now=4.0, silent_for={"colpitts_slave": 4.0})
    assert verdict == (
        "node colpitts_slave, pid 123 hung: no heartbeat from colpitts_slave for 4.0 s, "
        "and its main thread has not run since"
    )


def test_a_slow_node_is_never_ended_and_said_once_per_silent_spell():
    watch, kernel = _watch(CONTAINER, hang_timeout_s=1.0)
    for i in range(100):  # 100 s without a heartbeat from b, but the thread runs or waits for a CPU
        kernel.readings[77] = ThreadReading("R" if i % 2 else "S", 1000 * (i // 2))
        assert watch.check(now=float(i), silent_for={"a": 0.1, "b": float(i)}) is None
    assert watch.warnings == [
        "no heartbeat from b for 1.0 s, but container c (a, b), pid 77 runs: a busy machine? (not ended for it)"
    ]
    watch.warnings.clear()
    assert watch.check(now=100.0, silent_for={"a": 0.1, "b": 0.1}) is None  # it beat again: the spell is over
    kernel.readings[77] = ThreadReading("R", 0)
    assert watch.check(now=102.0, silent_for={"a": 2.0, "b": 2.0}) is None
    assert len(watch.warnings) == 1 and "no heartbeat from a, b for 2.0 s" in watch.warnings[0]


def test_a_process_the_kernel_does_not_describe_is_judged_by_its_heartbeats_alone():
    watch, _ = _watch(SLAVE, hang_timeout_s=2.0)  # no reading: gone, or (later) on another host
    assert watch.check(now=1.9, silent_for={"colpitts_slave": 1.9}) is None
    assert "its process is not visible here" in watch.check(now=2.0, silent_for={"colpitts_slave": 2.0})


def test_read_thread_reads_this_process_and_none_for_a_missing_one(tmp_path):
    reading = read_thread(os.getpid())
    assert reading is not None and reading.state == "R" and reading.cpu_ns > 0  # this thread, reading its stat
    assert read_thread(2**22 + 1) is None
    # A command with spaces and parentheses: the state follows the last ")".
    (tmp_path / "9" / "task" / "9").mkdir(parents=True)
    (tmp_path / "9" / "stat").write_text("9 (a) b (c)) T 1 9 9 0 -1\n")
    (tmp_path / "9" / "task" / "9" / "schedstat").write_text("123456 789 10\n")
    assert read_thread(9, proc=tmp_path) == ThreadReading("T", 123456)
