"""What a run produced, as the nodes published it (their publish logs), and its summary.

Everything here is pure: arrays in, plain values out. The TSS is the core's
``colpitts_core.cost.tss`` over the published states, so it equals the offline
simulator's for the same schedule when the run is the same scheme.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from colpitts_core.cost import divergence_step, tss


@dataclass(frozen=True)
class RunRecord:
    """States and inputs published during a run of ``n_steps`` steps of ``dt``.

    master, slave : (N+1, 3) states at t_k = k dt; u : (N,); enabled : (N,) bool (U_k is the law's); gains :
    (N, 3) (k1, k2, k3); delay_steps : the transport delay d (U_k was computed from the states of step k - d).
    """

    dt: float
    delay_steps: int
    master: np.ndarray
    slave: np.ndarray
    u: np.ndarray
    enabled: np.ndarray
    gains: np.ndarray

    @property
    def n_steps(self) -> int:
        return len(self.u)

    @property
    def t(self) -> np.ndarray:
        """(N+1,) the step times."""
        return np.arange(self.n_steps + 1) * self.dt


def changes(values: np.ndarray) -> np.ndarray:
    """Indices k where ``values[k]`` differs from ``values[k-1]``, and 0; ``values`` of shape (N, ...)."""
    if len(values) == 0:
        return np.zeros(0, dtype=int)
    flat = values.reshape(len(values), -1)
    return np.concatenate(([0], 1 + np.flatnonzero(np.any(flat[1:] != flat[:-1], axis=1))))


def enable_step(record: RunRecord) -> int | None:
    """The step k_on whose states gave the first input computed with the controller enabled (that input is applied
    d steps later), or None."""
    on = np.flatnonzero(record.enabled)
    return int(on[0]) - record.delay_steps if on.size else None


def gains_timeline(record: RunRecord) -> list[dict]:
    """The gains in force from each step where they changed: [{step, t, k1, k2, k3}, ...]."""
    return [
        {"step": int(k), "t": float(k * record.dt), **dict(zip(("k1", "k2", "k3"), map(float, record.gains[k])))}
        for k in changes(record.gains)
    ]


def enable_timeline(record: RunRecord) -> list[dict]:
    """The controller state from each step where it changed: [{step, t, enabled}, ...]."""
    return [
        {"step": int(k), "t": float(k * record.dt), "enabled": bool(record.enabled[k])} for k in changes(record.enabled)
    ]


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
    k_on = enable_step(record)
    diverged = divergence_step(record.master, record.slave)
    error = record.master[-1] - record.slave[-1]
    return {
        "layout": layout,
        "steps": record.n_steps,
        "dt": record.dt,
        "enable_step": k_on,
        "diverged_at_step": diverged,  # then the figures of the error are null: JSON has no inf or NaN
        "tss_after_enable": None
        if k_on is None or diverged is not None
        else tss(record.master, record.slave, dt=record.dt, start_step=k_on),
        "final_error_norm": None if diverged is not None else float(np.linalg.norm(error)),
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
    """Write the published arrays to ``path`` (.npz): t, master, slave, u, enabled, gains, dt."""
    np.savez(
        path,
        t=record.t,
        master=record.master,
        slave=record.slave,
        u=record.u,
        enabled=record.enabled,
        gains=record.gains,
        dt=record.dt,
    )
