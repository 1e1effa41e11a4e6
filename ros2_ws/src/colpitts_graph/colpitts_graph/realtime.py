"""The real-time setup of a run's processes, as real-time ROS 2 setups make it: each step tried, none required.

- Memory locked (``mlockall(MCL_CURRENT | MCL_FUTURE)``, through libc: Python's
  ``os`` has no ``mlockall``), so that no page of the ring is faulted in or
  swapped out mid-run. A ring process locks its own memory when its
  environment has ``COLPITTS_LOCK_MEMORY=1`` (the launcher sets it).
- CPUs pinned (``sched_setaffinity``): the ring's processes on one CPU alone,
  the launcher, the recorder and the live view on the others (``split_cpus``).
- SCHED_FIFO (``sched_setscheduler``): the ring preempts every ordinary process.

Each may be refused (no right to lock memory or to real-time priority, one CPU
only): the functions then return why, the run goes on, and the summary says
what was applied (``observe``, read back from /proc, not assumed).
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

LOCK_MEMORY_ENV = "COLPITTS_LOCK_MEMORY"
MCL_CURRENT = 1
MCL_FUTURE = 2


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(None, use_errno=True)


def fifo_below(priority: int, steps: int) -> int:
    """The SCHED_FIFO priority ``steps`` below the ring's ``priority`` (at least 1; 0 if the ring has none): the
    launcher one below, the recorder and the live view two below, so that none of them, at the ring's own
    priority and never preempted by it, can hold a CPU while the ring waits (both CPUs taken by FIFO threads
    of the ring's priority gave the ring 20-70 ms run-queue delays), and all of them still before ordinary load."""
    return max(priority - steps, 1) if priority > 0 else 0


def lock_memory() -> str | None:
    """Lock every page of this process, now and to come, in RAM: None when done, else why not."""
    if _libc().mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        return f"mlockall refused: {os.strerror(ctypes.get_errno())}"
    return None


def unlock_memory() -> None:
    """Undo ``lock_memory``."""
    _libc().munlockall()


def lock_memory_if_asked() -> str | None:
    """``lock_memory()`` when ``COLPITTS_LOCK_MEMORY=1`` is in the environment; None when not asked or done."""
    return lock_memory() if os.environ.get(LOCK_MEMORY_ENV) == "1" else None


def set_fifo(pid: int, priority: int) -> str | None:
    """Run ``pid`` (0: this thread) under SCHED_FIFO at ``priority``: None when done, else why not. Threads it
    makes afterwards inherit the policy."""
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as error:
        return f"SCHED_FIFO {priority} refused: {error.strerror}"
    return None


def pin(pid: int, cpus: frozenset[int]) -> str | None:
    """Let ``pid`` (0: this thread) run on ``cpus`` only: None when done, else why not. Threads it makes afterwards
    inherit the mask."""
    try:
        os.sched_setaffinity(pid, cpus)
    except OSError as error:
        return f"CPU affinity {sorted(cpus)} refused: {error.strerror}"
    return None


def split_cpus(cpus: frozenset[int]) -> tuple[frozenset[int], frozenset[int]] | None:
    """(the ring's CPUs, everyone else's) out of ``cpus``: the last CPU for the ring alone, the rest for the others;
    None with fewer than two CPUs (nothing to keep apart)."""
    if len(cpus) < 2:
        return None
    ring = max(cpus)
    return frozenset({ring}), cpus - {ring}


@dataclass(frozen=True)
class Observed:
    """A process's real-time setup as the kernel reports it."""

    fifo_priority: int  # 0: not SCHED_FIFO
    cpus: tuple[int, ...]
    locked_kib: int  # VmLck: its memory locked in RAM

    def describe(self) -> str:
        """``SCHED_FIFO 20, memory locked (148 MiB), CPU 1``; ``SCHED_OTHER, memory not locked, CPUs 0-1``."""
        policy = f"SCHED_FIFO {self.fifo_priority}" if self.fifo_priority else "SCHED_OTHER"
        memory = f"memory locked ({self.locked_kib // 1024} MiB)" if self.locked_kib else "memory not locked"
        cpus = f"CPU {self.cpus[0]}" if len(self.cpus) == 1 else f"CPUs {','.join(map(str, self.cpus))}"
        return f"{policy}, {memory}, {cpus}"


def observe(pid: int) -> Observed:
    """The scheduling policy and priority, CPU mask and locked memory of process ``pid`` (its main thread)."""
    fifo = os.sched_getparam(pid).sched_priority if os.sched_getscheduler(pid) == os.SCHED_FIFO else 0
    locked = 0
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith("VmLck:"):
                locked = int(line.split()[1])
    return Observed(fifo, tuple(sorted(os.sched_getaffinity(pid))), locked)


@contextmanager
def this_thread(*, fifo_priority: int, cpus: frozenset[int]) -> Iterator[list[str]]:
    """This thread (and the threads it makes meanwhile) under SCHED_FIFO at ``fifo_priority`` (0: unchanged) and on
    ``cpus`` (empty: unchanged) for the ``with`` block; yields what was refused; its policy and CPU mask restored at
    the end (a launcher run in-process, as in the tests, leaves its caller as it found it)."""
    policy, param, mask = os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0)
    refused = [
        why
        for why in (set_fifo(0, fifo_priority) if fifo_priority > 0 else None, pin(0, cpus) if cpus else None)
        if why is not None
    ]
    try:
        yield refused
    finally:
        os.sched_setscheduler(0, policy, param)
        os.sched_setaffinity(0, mask)
