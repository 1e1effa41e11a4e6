"""Where a slow turn of the spin loop went: time-stamped evidence, off unless ``COLPITTS_STALL_TRACE`` names a dir.

With ``COLPITTS_STALL_TRACE=DIR`` in the environment (the launcher passes its
environment on to every node process), each ``Spinner`` writes one line to
``DIR/<program>-<pid>.tsv`` for every turn of its loop that woke late or worked
long (``STALL_S`` or more), with what happened meanwhile, so that a late step
in the run summary (publish times on CLOCK_MONOTONIC, as ``perf_counter``
here) can be matched with its cause:

- the turn's phases: how late the wait returned past its deadline, and how long
  the paced publish, the takes, the timers and the fallback executor took;
- the spin thread's run-queue delay in the turn (``/proc/thread-self/schedstat``:
  runnable but not running, i.e. preempted by another thread or process), and its
  involuntary / voluntary context switches and page faults (``getrusage``);
- the garbage collections (generation and duration) that ran in the turn;
- the timer callbacks that ran (the heartbeat, the publisher guard's graph query).

A turn costs ~30 us more with the trace on; nothing without it.
"""

from __future__ import annotations

import gc
import itertools
import os
import resource
import sys
import time
from pathlib import Path

TRACE_ENV = "COLPITTS_STALL_TRACE"
STALL_S = 0.002
GC_SHOWN_S = 0.0002  # collections at least this long are listed one by one; the others only counted
FIELDS = (
    "t",  # perf_counter at the turn's start
    "wake_late_ms",  # the wait returned this long after the deadline it was given (0: woke by a message)
    "wait_ms",
    "paced_ms",
    "take_ms",
    "timers_ms",
    "other_ms",
    "runq_ms",  # run-queue delay of the spin thread in the turn
    "nivcsw",
    "nvcsw",
    "minflt",
    "majflt",
    "gc",  # how many collections ran in the turn, then gen:duration_ms of each long one
    "callbacks",
)


class StallTrace:
    """The trace of one spin loop, written to ``path``; ``turn`` records one turn, writing it when it was slow."""

    def __init__(self, path: Path) -> None:
        self._file = open(path, "w", buffering=1)  # noqa: SIM115 - as long as the spinner
        self._file.write("\t".join(FIELDS) + "\n")
        self._schedstat = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
        self._gc: list[tuple[int, float, float]] = []  # (generation, start, stop) of the turn's collections
        self._gc_start = 0.0
        gc.callbacks.append(self._on_gc)
        self._last = self._counters()

    @classmethod
    def from_env(cls) -> StallTrace | None:
        """The trace ``COLPITTS_STALL_TRACE`` asks for, or None."""
        directory = os.environ.get(TRACE_ENV)
        if not directory:
            return None
        Path(directory).mkdir(parents=True, exist_ok=True)
        program = Path(sys.argv[0]).stem if sys.argv and sys.argv[0] else "python"
        return cls(Path(directory) / f"{program}-{os.getpid()}.tsv")

    def _on_gc(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._gc_start = time.perf_counter()
        else:
            self._gc.append((info["generation"], self._gc_start, time.perf_counter()))

    def _counters(self) -> tuple[int, int, int, int, int]:
        usage = resource.getrusage(resource.RUSAGE_THREAD)
        runq_ns = int(os.pread(self._schedstat, 128, 0).split()[1])
        return runq_ns, usage.ru_nivcsw, usage.ru_nvcsw, usage.ru_minflt, usage.ru_majflt

    def turn(self, marks: list[float], wake_late_s: float, callbacks: list[str]) -> None:
        """One turn: ``marks`` = perf_counter at its start, after the wait, the paced publish, the takes, the
        timers, and its end; ``wake_late_s``: past the wait's own deadline (0 when a message woke it)."""
        counters = self._counters()
        phases = [b - a for a, b in itertools.pairwise(marks)]
        work = marks[-1] - marks[1]
        if wake_late_s >= STALL_S or work >= STALL_S:
            runq, nivcsw, nvcsw, minflt, majflt = (now - last for now, last in zip(counters, self._last, strict=True))
            long = [f"{gen}:{1e3 * (stop - start):.2f}" for gen, start, stop in self._gc if stop - start >= GC_SHOWN_S]
            collections = f"{len(self._gc)} {','.join(long)}".strip() if self._gc else ""
            cells = [f"{marks[0]:.6f}", f"{1e3 * wake_late_s:.2f}", *(f"{1e3 * p:.2f}" for p in phases)]
            cells += [f"{runq / 1e6:.2f}", str(nivcsw), str(nvcsw), str(minflt), str(majflt)]
            cells += [collections or "-", ",".join(callbacks) or "-"]
            self._file.write("\t".join(cells) + "\n")
        self._gc.clear()
        self._last = counters

    def close(self) -> None:
        gc.callbacks.remove(self._on_gc)
        os.close(self._schedstat)
        self._file.close()
