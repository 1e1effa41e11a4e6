"""The summary of a run as the nodes published it, from what its publish logs held, a chunk at a time.

The run's facts (enable step, timelines, the TSS after enabling, divergence)
come from ``colpitts_core.run_record.StreamingRunFacts``, equal to those of the
run's ``RunRecord``, as in the analysis of a bag; the TSS equals the offline
simulator's for the same schedule when the run is the same scheme. The timing
figures come from ``StreamingTiming``; the states the user asked to keep
(``--save-states``) from ``StatesFile``. Each takes chunks and keeps bounded
memory (``StatesFile`` keeps the states on disk).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from numpy.lib.format import open_memmap

from colpitts_bringup.latency import LatencyHistogram
from colpitts_core.run_record import RunFacts
from colpitts_graph.realtime import Observed


class StreamingTiming:
    """Rate, lateness and latency of a run of N steps from the nodes' publish times (one monotonic clock), given
    a chunk of steps at a time, in order.

    Step k is released when M_k is published (the master's log), due at its deadline t0 + (k + 1) h / rtf (the
    master's log; NaN as fast as possible), finished when S_{k+1} is published (the slave's log). Its latency is
    finished - released; it is late (an overrun) if finished > deadline. The latency percentiles are
    ``LatencyHistogram``'s (to 0.5 µs below 65 ms); every other figure is exact.

    Parameters
    ----------
    rtf : float
        Real-time factor, 0 = as fast as possible (no deadlines: the lateness figures are None).
    """

    def __init__(self, *, rtf: float) -> None:
        self.rtf = rtf
        self.steps = 0
        self.overruns = 0  # so far: the status line's count
        self._first_released: float | None = None
        self._last_finished = 0.0
        self._latency = LatencyHistogram()
        self._latency_max = -math.inf
        self._episodes = 0
        self._last_late = False
        self._worst = np.float64(-np.inf)  # the largest finished - deadline (s)

    def add(self, *, released: np.ndarray, deadline: np.ndarray, finished: np.ndarray) -> None:
        """The next steps' release times, deadlines and finish times, shape (m,) each."""
        if not len(finished):
            return
        if self._first_released is None:
            self._first_released = float(released[0])
        self._last_finished = float(finished[-1])
        latency_ms = 1e3 * (finished - released)
        self._latency.add(latency_ms)
        self._latency_max = max(self._latency_max, float(latency_ms.max()))
        if self.rtf > 0:
            late = finished > deadline
            self.overruns += int(np.count_nonzero(late))
            self._episodes += int(np.count_nonzero(late & ~np.concatenate(([self._last_late], late[:-1]))))
            self._last_late = bool(late[-1])
            self._worst = np.maximum(self._worst, np.max(finished - deadline))
        self.steps += len(finished)

    def stats(self) -> dict:
        """The figures of the steps so far (``TIMING_KEYS``)."""
        n = self.steps
        wall = self._last_finished - self._first_released if n else 0.0
        stats = {
            "achieved_rate_hz": n / wall if wall > 0 else None,
            "wall_time_s": wall,
            "rtf": self.rtf,
            "overruns": None,
            "late_episodes": None,
            "lateness_ms_max": None,
            "caught_up": None,
            "latency_ms_p50": self._latency.percentile(50),
            "latency_ms_p99": self._latency.percentile(99),
            "latency_ms_max": self._latency_max if n else None,
        }
        if self.rtf > 0 and n:
            stats["overruns"] = self.overruns
            stats["late_episodes"] = self._episodes
            stats["lateness_ms_max"] = float(1e3 * self._worst)  # < 0: every step early
            stats["caught_up"] = not self._last_late  # back on schedule after the last late episode
        return stats


TIMING_KEYS = (
    "achieved_rate_hz",
    "wall_time_s",
    "rtf",
    "overruns",
    "late_episodes",
    "lateness_ms_max",
    "caught_up",
    "latency_ms_p50",
    "latency_ms_p99",
    "latency_ms_max",
)


def summarize(facts: RunFacts, *, stats: dict, layout: str, bag: str | None) -> dict:
    """The run summary: the scheme's figures from ``facts``, the timing ones from ``StreamingTiming.stats``."""
    diverged = facts.diverged_at_step
    return {
        "layout": layout,
        "steps": facts.n_steps,
        "dt": facts.dt,
        "enable_step": facts.enable_step,
        "diverged_at_step": diverged,  # then the figures of the error are null: JSON has no inf or NaN
        "tss_after_enable": None if diverged is not None else facts.tss_after_enable,
        "final_error_norm": None if diverged is not None else facts.final_error_norm,
        **{key: stats.get(key) for key in TIMING_KEYS},
        "bag": bag,
        "gains": facts.gains,
        "enable": facts.enable,
    }


def _number(value: object, fmt: str) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, fmt)


def describe_setup(setup: dict) -> str:
    """A process's ``realtime`` entry in words: ``SCHED_FIFO 20, memory locked (148 MiB), CPU 1``."""
    return Observed(setup["fifo_priority"], tuple(setup["cpus"]), setup["locked_kib"]).describe()


def _law_text(law: dict | None) -> str:
    """A summary's ``law`` entry (``Law.record``) in words."""
    if law is None or law["name"] == "paper":
        return "paper (section 3, step 3)"
    return f"{law['name']}, adaptation gain {law['adaptation_gain']:g}"


def format_text(summary: dict) -> str:
    """The summary as a few human-readable lines."""
    if summary.get("role") == "member":  # colpitts_bringup.member: the run's summary is its driver's
        ran = f"member: ran {', '.join(summary['nodes'])} here; the run's summary is its driver's ({summary['driver']})"
        return "\n".join([ran, *_realtime_lines(summary)])
    lines = [
        f"layout             {summary['layout']}",
        f"steps              {summary['steps']} (h = {summary['dt']} s)",
        f"enable_step        {_number(summary['enable_step'], 'd')}",
        f"law                {_law_text(summary.get('law'))}",
        f"diverged_at_step   {_number(summary['diverged_at_step'], 'd')}",
        f"tss_after_enable   {_number(summary['tss_after_enable'], '.6g')}",
        f"final_error_norm   {_number(summary['final_error_norm'], '.3e')}",
        f"achieved_rate_hz   {_number(summary['achieved_rate_hz'], '.1f')} (rtf {summary['rtf']})",
        f"overruns           {_number(summary['overruns'], 'd')} in {_number(summary['late_episodes'], 'd')} "
        f"episodes, worst {_number(summary['lateness_ms_max'], '.3f')} ms late, "
        f"caught up {'-' if summary['caught_up'] is None else ('yes' if summary['caught_up'] else 'no')}",
        f"latency_ms         p50 {_number(summary['latency_ms_p50'], '.3f')}, "
        f"p99 {_number(summary['latency_ms_p99'], '.3f')}, max {_number(summary['latency_ms_max'], '.3f')}",
        f"bag                {summary['bag'] or '-'}",
    ]
    lines += _realtime_lines(summary)
    if summary.get("nodes"):
        lines.append("nodes              " + ", ".join(f"{node} on {host}" for node, host in summary["nodes"].items()))
    if summary.get("note"):
        lines.append(f"note               {summary['note']}")
    lines += [
        f"gains from step {g['step']:<8} k1 = {g['k1']:.6g}, k2 = {g['k2']:.6g}, k3 = {g['k3']:.6g}"
        for g in summary["gains"]
    ]
    lines += [
        f"controller from step {e['step']:<3} {'enabled' if e['enabled'] else 'disabled'}" for e in summary["enable"]
    ]
    return "\n".join(lines)


def _realtime_lines(summary: dict) -> list[str]:
    """One ``real-time setup`` line per process of this host (as the kernel has it), one per refusal."""
    realtime = summary.get("realtime", {"processes": {}, "not_applied": []})
    lines = [f"ring priority      {realtime['asked']}"] if realtime.get("asked") else []
    lines += [f"real-time setup    {label}: {describe_setup(setup)}" for label, setup in realtime["processes"].items()]
    return lines + [f"not applied        {why}" for why in realtime["not_applied"]]


class StatesFile:
    """The published arrays that ``--save-states`` writes, filled a chunk at a time into memory-mapped .npy files
    in ``directory`` (the run's temporary directory: disk, not memory, proportional to the run, reserved as they
    are made), then written to the user's .npz by ``save``: t, master, slave, u, enabled, gains, dt, as a
    ``RunRecord`` of the run has them."""

    def __init__(self, directory: Path, *, n_steps: int, dt: float) -> None:
        self.dt = dt
        shapes = {
            "t": ((n_steps + 1,), np.float64),
            "master": ((n_steps + 1, 3), np.float64),
            "slave": ((n_steps + 1, 3), np.float64),
            "u": ((n_steps,), np.float64),
            "enabled": ((n_steps,), np.bool_),
            "gains": ((n_steps, 3), np.float64),
        }
        self._arrays = {}
        for name, (shape, dtype) in shapes.items():
            path = directory / f"saved_{name}.npy"
            self._arrays[name] = open_memmap(path, mode="w+", dtype=dtype, shape=shape)
            # Its disk reserved now: a full disk is an OSError here (ENOSPC), not a SIGBUS when a page is written.
            with path.open("r+b") as file:
                os.posix_fallocate(file.fileno(), 0, path.stat().st_size)

    def add_states(self, first: int, master: np.ndarray, slave: np.ndarray) -> None:
        """The states of steps ``first``, ``first + 1``, ..., shape (m, 3) each."""
        end = first + len(master)
        self._arrays["t"][first:end] = np.arange(first, end) * self.dt
        self._arrays["master"][first:end] = master
        self._arrays["slave"][first:end] = slave

    def add_inputs(self, first: int, u: np.ndarray, enabled: np.ndarray, gains: np.ndarray) -> None:
        """The inputs of steps ``first``, ``first + 1``, ...: u (m,), enabled (m,), gains (m, 3)."""
        end = first + len(u)
        self._arrays["u"][first:end] = u
        self._arrays["enabled"][first:end] = enabled
        self._arrays["gains"][first:end] = gains

    def save(self, path: str) -> None:
        """Write the .npz (numpy copies each array to it in blocks: memory stays bounded)."""
        np.savez(path, **self._arrays, dt=self.dt)
