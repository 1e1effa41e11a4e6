"""TSS of a whole population of gains in one call: the compiled batch evaluator.

The master does not depend on the gains, so its trajectory is computed once
per scenario; each candidate's slave is then advanced with the same
``control_input`` (as ``control_input_given``, its coefficients computed once per
candidate) and ``rk4_step`` as the reference path (compiled by numba), so the
batch and reference paths are the same arithmetic. The TSS is
accumulated on the fly in the order of ``cost.tss`` (trapezoid, eq. 14).

The scenario's conditions (``colpitts_core.conditions``) are those of the
reference path: the measurement noise, which does not depend on the gains
either, is drawn once per scenario; the delayed inputs wait in a ring of
d + 1 rows per candidate. ``ConditionsEvaluator`` evaluates a population under
several scenarios (e.g. a robust objective's conditions) in one call, the
(condition, block of candidates) pairs split over the cores with ``numba.prange``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numba
import numpy as np
from numba.extending import register_jitable

from colpitts_core.adaptive import adaptive_input, feedforward_coefficients, identifier_update
from colpitts_core.checks import integer
from colpitts_core.conditions import measurement_noise
from colpitts_core.control import control_input_given, law_coefficients
from colpitts_core.gains import InvalidGainsError, k1_admissible, k3_admissible
from colpitts_core.kernel_cache import stamp_with_the_package
from colpitts_core.scenario import InvalidScenarioError, Scenario
from colpitts_core.stepper import rk4_step

# The kernels compile model, control and stepper code into themselves: their cache is stamped with every module of
# the core, not this file's alone (colpitts_core.kernel_cache).
stamp_with_the_package()


@numba.njit(cache=True)
def _master_trajectory(x0, n_steps, h, params):
    out = np.empty((n_steps + 1, 3))
    x, y, z = x0[0], x0[1], x0[2]
    out[0, 0], out[0, 1], out[0, 2] = x, y, z
    for k in range(n_steps):
        x, y, z = rk4_step(x, y, z, 0.0, h, params)
        out[k + 1, 0], out[k + 1, 1], out[k + 1, 2] = x, y, z
    return out


@register_jitable
def _step_candidate(j, u, xn, yn, zn, xs, ys, zs, q_prev, h, slave):
    # Advance candidate j's slave by one step with the input u; return the step's trapezoid term |e_k|^2 +
    # |e_{k+1}|^2 against the master's next state (xn, yn, zn).
    x, y, z = rk4_step(xs[j], ys[j], zs[j], u, h, slave)
    xs[j], ys[j], zs[j] = x, y, z
    e1, e2, e3 = xn - x, yn - y, zn - z
    q = e1 * e1 + e2 * e2 + e3 * e3
    term = q_prev[j] + q
    q_prev[j] = q
    return term


@numba.njit(parallel=True, cache=True)
def _tss_kernel(
    k1,
    k3,
    masters,
    master_of,
    noises,
    noise_of,
    slave_x0,
    slave_params,
    law_params,
    delays,
    adaptation_gains,
    enable_step,
    final_step,
    h,
    n_blocks,
):
    # TSS (S, C) of candidates (k1, k3) under C conditions, and the part of it from final_step on (S, C);
    # condition c has the master trajectory masters[master_of[c]], the noise noises[noise_of[c]] of steps
    # enable_step.. (none if noise_of[c] < 0), the slave's initial state and parameters, the law's parameters
    # (a, b, c, d, e), its delay in steps and its law: the paper's if adaptation_gains[c] < 0, else the adaptive law
    # with that gain (which updates its estimates from the input applied over the last step, ring[computed] before
    # it is overwritten, and so always goes through the ring).
    # Candidates are the inner loops (structure of arrays), so that LLVM vectorises them; (condition, block of
    # candidates) tasks run on the cores. What would keep LLVM from vectorising stays out of those loops: the noise
    # branch is taken once per step (the final window's is the same for every candidate of a step), and the inputs
    # go through the delay ring in two passes, the row of this step written by one loop, the row applied now read by
    # the next, so that no loop reads a row it may also write (without delay the two rows are one: in one loop, that
    # failed LLVM's overlap check at run time and ran the scalar loop, 4x slower). Without delay and noise there is
    # no ring: one loop computes each input and applies it.
    n_candidates = k1.shape[0]
    n_conditions = delays.shape[0]
    n_steps = masters.shape[1] - 1
    out = np.empty((n_candidates, n_conditions))
    out_final = np.empty((n_candidates, n_conditions))
    for task in numba.prange(n_conditions * n_blocks):
        cond = task // n_blocks
        block = task % n_blocks
        lo = block * n_candidates // n_blocks
        hi = (block + 1) * n_candidates // n_blocks
        m = hi - lo
        master = masters[master_of[cond]]
        noisy = noise_of[cond] >= 0
        law = (law_params[cond, 0], law_params[cond, 1], law_params[cond, 2], law_params[cond, 3], law_params[cond, 4])
        slave = (
            slave_params[cond, 0],
            slave_params[cond, 1],
            slave_params[cond, 2],
            slave_params[cond, 3],
            slave_params[cond, 4],
        )
        ring_size = delays[cond] + 1
        gain1 = k1[lo:hi].copy()
        gain3 = k3[lo:hi].copy()
        # The law's coefficients depend on k1 alone: once per candidate, not at every step.
        c_w2 = np.empty(m)
        c_e3 = np.empty(m)
        for j in range(m):
            c_w2[j], c_e3[j] = law_coefficients(gain1[j], law[1], law[3])
        # Until the enable step U = 0, so every candidate's slave runs the same free trajectory: run it once.
        x, y, z = slave_x0[cond, 0], slave_x0[cond, 1], slave_x0[cond, 2]
        for _ in range(enable_step):
            x, y, z = rk4_step(x, y, z, 0.0, h, slave)
        xs = np.full(m, x)
        ys = np.full(m, y)
        zs = np.full(m, z)
        # |e|^2 at the first controlled step starts the trapezoid sum.
        e1, e2, e3 = master[enable_step, 0] - x, master[enable_step, 1] - y, master[enable_step, 2] - z
        q_prev = np.full(m, e1 * e1 + e2 * e2 + e3 * e3)
        # Row i % ring_size holds the inputs computed i steps after the enable step, applied delay steps later.
        # Zeros at first: the rows read before the first input arrives (k < enable_step + delay) give U = 0.
        ring = np.zeros((ring_size, m))
        total = np.zeros(m)
        # Summed on its own, not as a difference of totals: a converged error's tail is far below total's ulp.
        final = np.zeros(m)
        gamma = adaptation_gains[cond]
        adaptive = gamma >= 0.0
        # The adaptive law's state: its estimates (a, b, c, d) and the last measured slave state; and its weights.
        n_adaptive = m if adaptive else 0
        a_hat = np.full(n_adaptive, law[0])
        b_hat = np.full(n_adaptive, law[1])
        c_hat = np.full(n_adaptive, law[2])
        d_hat = np.full(n_adaptive, law[3])
        x_prev = np.empty(n_adaptive)
        y_prev = np.empty(n_adaptive)
        z_prev = np.empty(n_adaptive)
        g2 = np.empty(n_adaptive)
        g3 = np.empty(n_adaptive)
        for j in range(n_adaptive):
            g2[j], g3[j] = feedforward_coefficients(gain1[j], gain3[j], (c_w2[j], c_e3[j]), law[1], law[3])
        # Without delay and noise (the tuner's loop) the input is applied as it is computed: one loop, no ring.
        direct = ring_size == 1 and not noisy and not adaptive
        for k in range(enable_step, n_steps):
            i = k - enable_step
            xm, ym, zm = master[k, 0], master[k, 1], master[k, 2]
            xn, yn, zn = master[k + 1, 0], master[k + 1, 1], master[k + 1, 2]
            in_final = k >= final_step
            computed = i % ring_size
            applied = (i + 1) % ring_size  # computed at step k - delay (the same row without delay)
            if adaptive:
                nx, ny, nz = 0.0, 0.0, 0.0
                if noisy:
                    noise = noises[noise_of[cond], i]
                    xm, ym, zm = xm + noise[0], ym + noise[1], zm + noise[2]
                    nx, ny, nz = noise[3], noise[4], noise[5]
                for j in range(m):
                    sx, sy, sz = xs[j] + nx, ys[j] + ny, zs[j] + nz
                    estimates = (a_hat[j], b_hat[j], c_hat[j], d_hat[j])
                    if i > 0:
                        estimates = identifier_update(
                            x_prev[j], y_prev[j], z_prev[j], ring[computed, j], sx, sy, sz, estimates, gamma, h, law[4]
                        )
                        a_hat[j], b_hat[j], c_hat[j], d_hat[j] = estimates
                    x_prev[j], y_prev[j], z_prev[j] = sx, sy, sz
                    ring[computed, j] = adaptive_input(
                        xm,
                        ym,
                        zm,
                        sx,
                        sy,
                        sz,
                        gain1[j],
                        gain3[j],
                        (c_w2[j], c_e3[j]),
                        (g2[j], g3[j]),
                        estimates,
                        law,
                        h,
                    )
                for j in range(m):
                    term = _step_candidate(j, ring[applied, j], xn, yn, zn, xs, ys, zs, q_prev, h, slave)
                    total[j] += term
                    if in_final:
                        final[j] += term
                continue
            if direct:
                for j in range(m):
                    u = control_input_given(
                        xm, ym, zm, xs[j], ys[j], zs[j], gain1[j], gain3[j], (c_w2[j], c_e3[j]), law
                    )
                    term = _step_candidate(j, u, xn, yn, zn, xs, ys, zs, q_prev, h, slave)
                    total[j] += term
                    if in_final:
                        final[j] += term
                continue
            if noisy:
                noise = noises[noise_of[cond], i]
                xm, ym, zm = xm + noise[0], ym + noise[1], zm + noise[2]
                nx, ny, nz = noise[3], noise[4], noise[5]
                for j in range(m):
                    ring[computed, j] = control_input_given(
                        xm, ym, zm, xs[j] + nx, ys[j] + ny, zs[j] + nz, gain1[j], gain3[j], (c_w2[j], c_e3[j]), law
                    )
            else:
                for j in range(m):
                    ring[computed, j] = control_input_given(
                        xm, ym, zm, xs[j], ys[j], zs[j], gain1[j], gain3[j], (c_w2[j], c_e3[j]), law
                    )
            for j in range(m):
                term = _step_candidate(j, ring[applied, j], xn, yn, zn, xs, ys, zs, q_prev, h, slave)
                total[j] += term
                if in_final:
                    final[j] += term
        for j in range(m):
            out[lo + j, cond] = 0.5 * h * total[j]
            out_final[lo + j, cond] = 0.5 * h * final[j]
    return out, out_final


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
    bad = ~k1_admissible(array[:, 0], b)
    if bad.any():
        i = int(np.argmax(bad))
        raise InvalidGainsError(f"k1 = {array[i, 0]!r} of candidate {i} is outside 0 <= k1 < b = {b!r}")
    bad = ~k3_admissible(array[:, 1])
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


def check_memory(scenario: Scenario, *, masters: int = 1, noises: int = 0) -> None:
    """InsufficientMemoryError if the arrays of a scenario's length that an evaluator keeps would not fit in memory.

    ``masters`` master trajectories of shape (N+1, 3) and ``noises`` measurement noises of shape (N - k_on, 6), floats.
    """
    needed = 8 * (masters * (scenario.n_steps + 1) * 3 + noises * (scenario.n_steps - scenario.enable_step) * 6)
    available = available_memory_bytes()
    if needed > available:
        what = "master trajectory needs"
        if (masters, noises) != (1, 0):
            what = f"{masters} master trajectories and {noises} noise arrays need"
        raise InsufficientMemoryError(
            f"dt = {scenario.dt!r} s over t_final = {scenario.t_final!r} s is {scenario.n_steps:.3g} steps, whose "
            f"{what} {needed / 2**30:,.1f} GiB; this machine has {available / 2**30:,.1f} GiB "
            "available: use a larger dt or a shorter t_final"
        )


def _noise_key(scenario: Scenario) -> tuple[int, float] | None:
    """What a scenario's measurement noise depends on, (seed, sigma); None without noise."""
    conditions = scenario.conditions
    return (conditions.noise_seed, conditions.noise_std) if conditions.noise_std > 0.0 else None


class ConditionsEvaluator:
    """TSS of populations of gains under several scenarios in one call, e.g. one scenario under C conditions.

    Parameters
    ----------
    scenarios : sequence of Scenario, length C >= 1
        They must share ``dt``, ``n_steps`` and ``enable_step``; they may differ in anything else (initial states,
        parameters, conditions). Each distinct master trajectory and each distinct measurement noise is computed
        once, here.

    Notes
    -----
    ``evaluator(gains)`` maps gains of shape (S, 2), columns (k1, k3) with k2 = 0, to TSS values of shape (S, C):
    entry (s, c) is the TSS of candidate s under ``scenarios[c]``, the same arithmetic as
    ``simulate(scenarios[c], gains).tss``. A candidate whose loop diverges gets a non-finite TSS, as in one
    scenario. ``nfev`` counts simulated runs, candidates times scenarios.
    """

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        self.scenarios = tuple(scenarios)
        if not self.scenarios:
            raise ValueError("at least one scenario is needed")
        first = self.scenarios[0]
        for c, scenario in enumerate(self.scenarios):
            shared = (scenario.dt, scenario.n_steps, scenario.enable_step)
            if shared != (first.dt, first.n_steps, first.enable_step):
                raise InvalidScenarioError(
                    f"scenario {c} has (dt, n_steps, enable_step) = {shared}, scenario 0 has "
                    f"{(first.dt, first.n_steps, first.enable_step)}: one call needs them shared"
                )
        # What the candidates share is computed once per distinct key: it does not depend on the gains.
        master_keys = [(s.params, s.master_x0) for s in self.scenarios]
        noise_keys = [_noise_key(s) for s in self.scenarios]
        distinct_masters = list(dict.fromkeys(master_keys))
        distinct_noises = list(dict.fromkeys(key for key in noise_keys if key is not None))
        check_memory(first, masters=len(distinct_masters), noises=len(distinct_noises))
        n, k_on = first.n_steps, first.enable_step
        self._masters = np.stack(
            [_master_trajectory(np.asarray(x0, dtype=float), n, first.dt, p.as_tuple()) for p, x0 in distinct_masters]
        )
        self._noises = np.empty((len(distinct_noises), n - k_on, 6))
        for i, (seed, std) in enumerate(distinct_noises):
            self._noises[i] = measurement_noise(seed=seed, std=std, first_step=k_on, n_steps=n - k_on)
        self._master_of = np.array([distinct_masters.index(key) for key in master_keys])
        self._noise_of = np.array([-1 if key is None else distinct_noises.index(key) for key in noise_keys])
        self._slave_x0 = np.array([s.slave_x0 for s in self.scenarios], dtype=float)
        self._slave_params = np.array([s.slave_params.as_tuple() for s in self.scenarios])
        self._law_params = np.array([s.params.as_tuple() for s in self.scenarios])
        self._delays = np.array([s.conditions.delay_steps for s in self.scenarios])
        # The kernel's code of the law: -1 for the paper's, the adaptation gain (>= 0) for the adaptive law.
        self._adaptation_gains = np.array(
            [s.law.adaptation_gain if s.law.is_adaptive else -1.0 for s in self.scenarios], dtype=float
        )
        self.nfev = 0

    def __call__(self, gains: np.ndarray) -> np.ndarray:
        """TSS (S, C) of each candidate of ``gains`` (S, 2) under each scenario."""
        return self._run(gains, final_step=self.scenarios[0].n_steps)[0]

    def tss_and_final_rms(self, gains: np.ndarray, *, window_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """TSS (S, C) and the RMS error over the run's last ``window_steps`` steps (S, C), in one call.

        The RMS error is sqrt(TSS over [t_N - w h, t_N] / (w h)) for w = ``window_steps``, 1 <= w <= N - k_on: how
        well the run ends synchronised.
        """
        n, k_on = self.scenarios[0].n_steps, self.scenarios[0].enable_step
        window_steps = integer("window_steps", window_steps, minimum=1, maximum=n - k_on)
        tss, final = self._run(gains, final_step=n - window_steps)
        return tss, np.sqrt(final / (window_steps * self.scenarios[0].dt))

    def _run(self, gains: np.ndarray, *, final_step: int) -> tuple[np.ndarray, np.ndarray]:
        # k1 < b for the smallest nominal b is k1 < b for every scenario.
        population = check_population(gains, b=min(s.params.b for s in self.scenarios))
        n_candidates, n_conditions = population.shape[0], len(self.scenarios)
        self.nfev += n_candidates * n_conditions
        # Enough (condition, block) tasks for every core, blocks as large as that allows (vectorised candidates).
        n_blocks = max(1, min(n_candidates, -(-numba.get_num_threads() // n_conditions)))
        return _tss_kernel(
            population[:, 0].copy(),
            population[:, 1].copy(),
            self._masters,
            self._master_of,
            self._noises,
            self._noise_of,
            self._slave_x0,
            self._slave_params,
            self._law_params,
            self._delays,
            self._adaptation_gains,
            self.scenarios[0].enable_step,
            final_step,
            self.scenarios[0].dt,
            n_blocks,
        )


class BatchEvaluator:
    """TSS of populations of gains under one scenario.

    Parameters
    ----------
    scenario : Scenario
        The sampled-data scenario, with its conditions; its master trajectory is computed once here.

    Notes
    -----
    ``evaluator(gains)`` maps gains of shape (S, 2), columns (k1, k3) with
    k2 = 0, to TSS values of shape (S,). ``nfev`` counts candidates evaluated.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self._evaluator = ConditionsEvaluator([scenario])

    @property
    def nfev(self) -> int:
        return self._evaluator.nfev

    def __call__(self, gains: np.ndarray) -> np.ndarray:
        return self._evaluator(gains)[:, 0]


def evaluate_tss(gains: np.ndarray, scenario: Scenario | None = None) -> np.ndarray:
    """TSS (S,) of each row (k1, k3) of ``gains`` (S, 2) under ``scenario`` (default: the paper's, t_on = 0)."""
    return BatchEvaluator(scenario or Scenario())(gains)


def evaluate_conditions(gains: np.ndarray, scenarios: Sequence[Scenario]) -> np.ndarray:
    """TSS (S, C) of each row (k1, k3) of ``gains`` (S, 2) under each of the C ``scenarios``, in one call."""
    return ConditionsEvaluator(scenarios)(gains)
