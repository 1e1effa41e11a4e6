"""TSS of a whole population of gains in one call: the compiled batch evaluator.

The master does not depend on the gains, so its trajectory is computed once
per scenario; each candidate's slave is then advanced with the same
``control_input`` and ``rk4_step`` as the reference path (compiled by numba),
so the batch and reference paths are the same arithmetic. The TSS is
accumulated on the fly in the order of ``cost.tss`` (trapezoid, eq. 14).
Candidates are split over the cores with ``numba.prange``.
"""

from __future__ import annotations

import os

import numba
import numpy as np

from colpitts_core.control import control_input
from colpitts_core.gains import InvalidGainsError
from colpitts_core.scenario import Scenario
from colpitts_core.stepper import rk4_step


@numba.njit(cache=True)
def _master_trajectory(x0, n_steps, h, a, b, c, d, e):
    out = np.empty((n_steps + 1, 3))
    x, y, z = x0[0], x0[1], x0[2]
    out[0, 0], out[0, 1], out[0, 2] = x, y, z
    for k in range(n_steps):
        x, y, z = rk4_step(x, y, z, 0.0, h, a, b, c, d, e)
        out[k + 1, 0], out[k + 1, 1], out[k + 1, 2] = x, y, z
    return out


@numba.njit(parallel=True, cache=True)
def _tss_kernel(k1, k3, master, slave_x0, enable_step, h, a, b, c, d, e, n_blocks):
    # Candidates are the inner loop (structure of arrays), so that LLVM
    # vectorises the step over candidates; blocks of candidates run on the cores.
    n_candidates = k1.shape[0]
    n_steps = master.shape[0] - 1
    out = np.empty(n_candidates)
    for block in numba.prange(n_blocks):
        lo = block * n_candidates // n_blocks
        hi = (block + 1) * n_candidates // n_blocks
        m = hi - lo
        gain1 = k1[lo:hi].copy()
        gain3 = k3[lo:hi].copy()
        xs = np.full(m, slave_x0[0])
        ys = np.full(m, slave_x0[1])
        zs = np.full(m, slave_x0[2])
        q_prev = np.empty(m)
        total = np.zeros(m)
        for _ in range(enable_step):
            for j in range(m):
                xs[j], ys[j], zs[j] = rk4_step(xs[j], ys[j], zs[j], 0.0, h, a, b, c, d, e)
        # |e|^2 at the first controlled step starts the trapezoid sum.
        for j in range(m):
            e1, e2, e3 = master[enable_step, 0] - xs[j], master[enable_step, 1] - ys[j], master[enable_step, 2] - zs[j]
            q_prev[j] = e1 * e1 + e2 * e2 + e3 * e3
        for k in range(enable_step, n_steps):
            xm, ym, zm = master[k, 0], master[k, 1], master[k, 2]
            xn, yn, zn = master[k + 1, 0], master[k + 1, 1], master[k + 1, 2]
            for j in range(m):
                u = control_input(xm, ym, zm, xs[j], ys[j], zs[j], gain1[j], gain3[j], a, b, d, e)
                x, y, z = rk4_step(xs[j], ys[j], zs[j], u, h, a, b, c, d, e)
                xs[j], ys[j], zs[j] = x, y, z
                e1, e2, e3 = xn - x, yn - y, zn - z
                q = e1 * e1 + e2 * e2 + e3 * e3
                total[j] += q_prev[j] + q
                q_prev[j] = q
        for j in range(m):
            out[lo + j] = 0.5 * h * total[j]
    return out


def check_population(gains: np.ndarray, *, b: float) -> np.ndarray:
    """Return ``gains`` as a float array of shape (S, 2), or raise naming the first bad entry."""
    array = np.asarray(gains, dtype=float)
    if array.ndim != 2 or array.shape[1] != 2:
        raise InvalidGainsError(f"a population of gains must have shape (S, 2) for (k1, k3), got {array.shape}")
    for column, name in ((0, "k1"), (1, "k3")):
        bad = ~np.isfinite(array[:, column])
        if bad.any():
            i = int(np.argmax(bad))
            raise InvalidGainsError(f"{name} of candidate {i} must be finite, got {array[i, column]!r}")
    bad = ~((array[:, 0] >= 0.0) & (array[:, 0] < b))
    if bad.any():
        i = int(np.argmax(bad))
        raise InvalidGainsError(f"k1 = {array[i, 0]!r} of candidate {i} is outside 0 <= k1 < b = {b!r}")
    bad = array[:, 1] < 0.0
    if bad.any():
        i = int(np.argmax(bad))
        raise InvalidGainsError(f"k3 = {array[i, 1]!r} of candidate {i} is outside k3 >= 0")
    return np.ascontiguousarray(array)


class InsufficientMemoryError(ValueError):
    """A scenario needs more memory than the machine has; the message gives both numbers."""


def available_memory_bytes() -> int:
    """What the machine can still give this process (MemAvailable), in bytes."""
    with open("/proc/meminfo") as meminfo:
        for line in meminfo:
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def check_memory_for_master(scenario: Scenario) -> None:
    """InsufficientMemoryError if the master trajectory, (N+1, 3) floats, would not fit in memory."""
    needed = (scenario.n_steps + 1) * 3 * 8
    available = available_memory_bytes()
    if needed > available:
        raise InsufficientMemoryError(
            f"dt = {scenario.dt!r} s over t_final = {scenario.t_final!r} s is {scenario.n_steps:.3g} steps, whose "
            f"master trajectory needs {needed / 2**30:,.1f} GiB; this machine has {available / 2**30:,.1f} GiB "
            "available: use a larger dt or a shorter t_final"
        )


class BatchEvaluator:
    """TSS of populations of gains under one scenario.

    Parameters
    ----------
    scenario : Scenario
        The sampled-data scenario; its master trajectory is computed once here.

    Notes
    -----
    ``evaluator(gains)`` maps gains of shape (S, 2), columns (k1, k3) with
    k2 = 0, to TSS values of shape (S,). ``nfev`` counts candidates evaluated.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self._params = scenario.params.as_tuple()
        check_memory_for_master(scenario)
        self.master = _master_trajectory(
            np.asarray(scenario.master_x0, dtype=float), scenario.n_steps, scenario.dt, *self._params
        )
        self.master.setflags(write=False)
        self._slave_x0 = np.asarray(scenario.slave_x0, dtype=float)
        self.nfev = 0

    def __call__(self, gains: np.ndarray) -> np.ndarray:
        population = check_population(gains, b=self.scenario.params.b)
        self.nfev += population.shape[0]
        return _tss_kernel(
            population[:, 0].copy(),
            population[:, 1].copy(),
            self.master,
            self._slave_x0,
            self.scenario.enable_step,
            self.scenario.dt,
            *self._params,
            min(numba.get_num_threads(), population.shape[0]),
        )


def evaluate_tss(gains: np.ndarray, scenario: Scenario | None = None) -> np.ndarray:
    """TSS (S,) of each row (k1, k3) of ``gains`` (S, 2) under ``scenario`` (default: the paper's, t_on = 0)."""
    return BatchEvaluator(scenario or Scenario())(gains)
