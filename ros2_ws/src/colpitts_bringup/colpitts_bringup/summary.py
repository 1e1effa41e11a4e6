"""The summary of a run as the nodes published it (a ``colpitts_core.run_record.RunRecord`` from their publish
logs), with its timing figures.

Everything here is pure: arrays in, plain values out. The run's facts (enable
step, timelines, the TSS after enabling, divergence) are the record's, as in
the analysis of a bag; the TSS equals the offline simulator's for the same
schedule when the run is the same scheme.
"""

from __future__ import annotations

import math

import numpy as np

from colpitts_core.run_record import RunRecord, enable_timeline, gains_timeline, tss_after_enable


def late_steps(*, finished: np.ndarray, deadline: np.ndarray) -> np.ndarray:
    """Which steps finished after their deadline: ``finished[k] > deadline[k]``, elementwise (the overruns)."""
    return finished > deadline


def timing_stats(*, released: np.ndarray, deadline: np.ndarray, finished: np.ndarray, rtf: float) -> dict:
    """Rate, lateness and latency of a run of N steps from the nodes' publish times (one monotonic clock).

    Parameters
    ----------
    released : ndarray, shape (N,)
        When M_k was published (the master's log), k = 0..N-1.
    deadline : ndarray, shape (N,)
        When step k had to be finished, t0 + (k + 1) h / rtf (the master's log; NaN as fast as possible).
    finished : ndarray, shape (N,)
        When S_{k+1} was published (the slave's log): step k is finished then. Its latency is
        ``finished - released``; it is late (an overrun) if ``finished > deadline``.
    rtf : float
        Real-time factor, 0 = as fast as possible (no deadlines: the lateness figures are None).
    """
    latency_ms = 1e3 * (finished - released)
    n = len(finished)
    wall = float(finished[-1] - released[0]) if n else 0.0
    stats = {
        "achieved_rate_hz": n / wall if wall > 0 else None,
        "wall_time_s": wall,
        "rtf": rtf,
        "overruns": None,
        "late_episodes": None,
        "lateness_ms_max": None,
        "caught_up": None,
        "latency_ms_p50": float(np.percentile(latency_ms, 50)) if n else None,
        "latency_ms_p99": float(np.percentile(latency_ms, 99)) if n else None,
        "latency_ms_max": float(latency_ms.max()) if n else None,
    }
    if rtf > 0 and n:
        late = late_steps(finished=finished, deadline=deadline)
        stats["overruns"] = int(np.count_nonzero(late))
        stats["late_episodes"] = int(late[0]) + int(np.count_nonzero(late[1:] & ~late[:-1]))
        stats["lateness_ms_max"] = float(1e3 * np.max(finished - deadline))  # < 0: every step early
        stats["caught_up"] = not bool(late[-1])  # back on schedule after the last late episode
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


def summarize(record: RunRecord, *, stats: dict, layout: str, bag: str | None) -> dict:
    """The run summary: the scheme's figures from ``record``, the timing ones from ``timing_stats``."""
    diverged = record.diverged_at_step
    return {
        "layout": layout,
        "steps": record.n_steps,
        "dt": record.dt,
        "enable_step": record.enable_step,
        "diverged_at_step": diverged,  # then the figures of the error are null: JSON has no inf or NaN
        "tss_after_enable": None if diverged is not None else tss_after_enable(record),
        "final_error_norm": None if diverged is not None else float(np.linalg.norm(record.error[-1])),
        **{key: stats.get(key) for key in TIMING_KEYS},
        "bag": bag,
        "gains": gains_timeline(record),
        "enable": enable_timeline(record),
    }


def _number(value: object, fmt: str) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, fmt)


def format_text(summary: dict) -> str:
    """The summary as a few human-readable lines."""
    lines = [
        f"layout             {summary['layout']}",
        f"steps              {summary['steps']} (h = {summary['dt']} s)",
        f"enable_step        {_number(summary['enable_step'], 'd')}",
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
    lines += [
        f"gains from step {g['step']:<8} k1 = {g['k1']:.6g}, k2 = {g['k2']:.6g}, k3 = {g['k3']:.6g}"
        for g in summary["gains"]
    ]
    lines += [
        f"controller from step {e['step']:<3} {'enabled' if e['enabled'] else 'disabled'}" for e in summary["enable"]
    ]
    return "\n".join(lines)


def save_states(path: str, record: RunRecord) -> None:
    """Write the published arrays to ``path`` (.npz), each under its field's name: t, master, slave, u, enabled,
    gains, dt."""
    fields = ("t", "master", "slave", "u", "enabled", "gains", "dt")
    np.savez(path, **{name: getattr(record, name) for name in fields})
