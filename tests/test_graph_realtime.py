"""The real-time setup (colpitts_graph.realtime) and the spin loop's stall trace, in this process: what is applied
is read back from the kernel, what is refused is said, and what a run changes in its caller is restored."""

from __future__ import annotations

import csv
import gc
import os
import time

import pytest
from in_process import spin_until
from rclpy.node import Node

from colpitts_bringup.config import DEFAULT_PRIORITY, RunConfig
from colpitts_bringup.node_arguments import node_specs
from colpitts_bringup.processes import NodeProcess, NodeSpec, stop
from colpitts_graph import realtime
from colpitts_graph.realtime import (
    LOCK_MEMORY_ENV,
    Observed,
    fifo_below,
    lock_memory,
    lock_memory_if_asked,
    observe,
    split_cpus,
    this_thread,
    unlock_memory,
)
from colpitts_graph.spinner import Spinner
from colpitts_graph.stall_trace import TRACE_ENV


def test_locked_memory_is_read_back_from_the_kernel_and_unlocked_again():
    assert observe(os.getpid()).locked_kib == 0
    try:
        assert lock_memory() is None
        assert observe(os.getpid()).locked_kib > 0
    finally:
        unlock_memory()
    assert observe(os.getpid()).locked_kib == 0


def test_lock_memory_only_when_the_environment_asks(monkeypatch):
    monkeypatch.delenv(LOCK_MEMORY_ENV, raising=False)
    assert lock_memory_if_asked() is None
    assert observe(os.getpid()).locked_kib == 0


def test_a_refused_lock_says_why(monkeypatch):
    class RefusingLibc:
        def mlockall(self, flags):
            return -1

    monkeypatch.setattr(realtime, "_libc", RefusingLibc)
    assert lock_memory().startswith("mlockall refused")


def test_this_thread_applies_fifo_and_affinity_and_restores_both():
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0))
    one_cpu = frozenset({min(before[2])})
    with this_thread(fifo_priority=3, cpus=one_cpu) as refused:
        if not refused:  # as root, or with CAP_SYS_NICE
            assert observe(os.getpid()) == Observed(3, tuple(one_cpu), 0)
        else:
            assert any("SCHED_FIFO 3 refused" in why for why in refused)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0)) == before


def test_refusals_are_returned_not_raised(monkeypatch):
    def refuse(*args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    assert realtime.set_fifo(0, 20) == "SCHED_FIFO 20 refused: Operation not permitted"
    assert realtime.pin(0, frozenset({10_000})).startswith("CPU affinity [10000] refused")


def test_a_process_the_kernel_refuses_fifo_runs_anyway_and_says_so(monkeypatch):
    monkeypatch.setattr(realtime.os, "sched_setscheduler", lambda *a: (_ for _ in ()).throw(PermissionError(1, "no")))
    process = NodeProcess(NodeSpec("sleeper", "colpitts_graph.container", ("--help",), fifo_priority=20))
    try:
        assert process.refused == ["SCHED_FIFO 20 refused: no"]
    finally:
        stop([process])


def test_cpus_split_into_the_ring_s_and_the_others():
    assert split_cpus(frozenset({0, 1})) == (frozenset({1}), frozenset({0}))
    assert split_cpus(frozenset({0, 2, 5})) == (frozenset({5}), frozenset({0, 2}))
    assert split_cpus(frozenset({3})) is None


def test_priorities_below_the_ring():
    assert (fifo_below(20, 1), fifo_below(20, 2), fifo_below(1, 2), fifo_below(0, 1)) == (19, 18, 1, 0)


def test_fifo_by_default_in_real_time_only():
    assert RunConfig().fifo_priority == DEFAULT_PRIORITY
    assert RunConfig(layout="separate").fifo_priority == 0  # three ring processes above the recorder starved it
    assert RunConfig(layout="separate", priority=20).fifo_priority == 20
    assert RunConfig(rtf=0.0).fifo_priority == 0
    assert RunConfig(priority=0).fifo_priority == 0
    with pytest.raises(ValueError, match="--priority needs"):
        RunConfig(rtf=0.0, priority=5)
    # The summary says which, and why (a member's as its driver's).
    assert RunConfig().fifo_choice == "SCHED_FIFO 20 (the composed layout's default in real time)"
    assert RunConfig(layout="separate").fifo_choice.startswith("none (the separate layout's default")
    assert RunConfig(layout="separate", priority=20).fifo_choice == "SCHED_FIFO 20 (--priority)"
    assert RunConfig(rtf=0.0).fifo_choice.startswith("none as fast as possible")
    assert RunConfig(priority=0).fifo_choice == "none (--priority 0)"


def test_node_specs_ring_at_the_priority_others_below_pinned_apart(tmp_path):
    config = RunConfig(record_dir=str(tmp_path / "bag"), foxglove_port=0, lock_memory=True, priority=30)
    cpus = (frozenset({1}), frozenset({0}))
    specs = {spec.name: spec for spec in node_specs(config, params_files=[], cpus=cpus)}
    ring = specs["colpitts_container"]
    assert (ring.fifo_priority, ring.cpus, ring.lock_memory) == (30, frozenset({1}), True)
    for other in (specs["colpitts_recorder"], specs["colpitts_foxglove"]):
        assert (other.fifo_priority, other.cpus, other.lock_memory) == (28, frozenset({0}), False)
    unpinned = node_specs(RunConfig(rtf=0.0, lock_memory=True), params_files=[])
    assert [(s.fifo_priority, s.cpus, s.lock_memory) for s in unpinned] == [(0, frozenset(), False)]


@pytest.mark.ros
def test_the_stall_trace_names_a_slow_timer_and_leaves_gc_callbacks_as_they_were(context, tmp_path, monkeypatch):
    monkeypatch.setenv(TRACE_ENV, str(tmp_path))
    node = Node("stall_trace_probe")
    fired = []

    def slow_tick() -> None:
        fired.append(time.perf_counter())
        gc.collect(0)
        time.sleep(0.01)  # a turn of 10 ms: over the trace's threshold

    node.create_timer(0.02, slow_tick)
    callbacks = list(gc.callbacks)
    spinner = Spinner([node])
    try:
        spin_until(spinner, lambda: len(fired) >= 3)
    finally:
        spinner.close()
        node.destroy_node()
    assert gc.callbacks == callbacks
    (trace,) = tmp_path.glob("*.tsv")
    rows = list(csv.DictReader(trace.open(), delimiter="\t"))
    slow = [row for row in rows if "slow_tick" in row["callbacks"]]
    assert len(slow) >= 3
    assert all(float(row["timers_ms"]) >= 10.0 for row in slow)
    assert all(row["gc"].split()[0] != "0" for row in slow)  # the collection it made is counted
