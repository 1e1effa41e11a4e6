"""Batch evaluator throughput against the pinned reference kernel and per-candidate paths (issues 2, 18).

Rows, measured in this run:
- the batch evaluator (numba, candidates vectorised, blocks over the cores) for
  populations of 50 and 400 candidates over the full 70-s horizon at h = 1 ms,
  timed interleaved with the kernel of commit 5a95b48 (bench/reference_kernel_5a95b48.py)
  on the same population, with the ratio and a check that both give the same TSS bit
  for bit; below KERNEL_FLOOR x the reference the bench fails;
- ``rk4_step`` on builtin floats, as the master and slave nodes call it (CPU time per call), timed interleaved
  with the pinned step of commit 7a7b264 (bench/reference_rk4_step_7a7b264.py, F as ``v * (v > 0) + 0.0``) and
  that of 5a95b48 (F as ``np.maximum``), with the ratio and a check that all three give the same state bit for bit;
- the per-candidate reference path (colpitts_core.simulate, plain Python);
- the per-candidate ``solve_ivp`` path (bench/baselines.py) at the tolerance whose
  TSS error matches the batch path's (both against a tight solve_ivp solution);
- the batch evaluator under a transport delay and measurement noise against the
  ideal loop (issue 10: at most 1.5x the cost per candidate-step), and one call
  over 8 conditions against 8 separate calls, timed interleaved.
Candidate-steps/s = candidates x steps / wall time; "s / 1000 evals" is the
time for 1,000 full 70-s evaluations at that throughput.
"""

from __future__ import annotations

import statistics
import struct
import time

import numba
import numpy as np
import reference_kernel_5a95b48 as reference
import reference_rk4_step_7a7b264 as reference_step
from baselines import matched_rtol, solve_ivp_tss

from colpitts_core.batch import BatchEvaluator, ConditionsEvaluator
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.gains import Gains
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate
from colpitts_core.stepper import rk4_step

FULL_STEPS = Scenario().n_steps
KERNEL_FLOOR = 0.9  # the kernel's throughput must stay at least this fraction of the reference kernel's
RK4_STEP_TARGET_US = 2.0


def _median_time(call, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _interleaved_times(calls: dict, repeats: int) -> dict[str, list[float]]:
    """Wall times of each call, the calls taken in turn so that a slower spell of the machine hits them alike."""
    times = {name: [] for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            start = time.perf_counter()
            call()
            times[name].append(time.perf_counter() - start)
    return times


def _interleaved_medians(calls: dict, repeats: int) -> dict[str, float]:
    """Median wall time of each call, timed interleaved (``_interleaved_times``)."""
    return {name: statistics.median(values) for name, values in _interleaved_times(calls, repeats).items()}


def _row(name: str, candidates: int, steps: int, seconds: float, note: str = "") -> float:
    rate = candidates * steps / seconds
    per_1000 = 1000 * FULL_STEPS / rate
    print(f"| {name:<44} | {rate:>14.4g} | {per_1000:>14.4g} | {note}")
    return rate


def main() -> list[str]:
    rng = np.random.default_rng(0)
    print("| path | candidate-steps/s | s / 1000 evals | note")
    print("|---|---|---|---")
    rates, failures = _kernel_rows(rng)
    _conditions_rows(rng)

    short = Scenario(t_final=2.0)
    gains = Gains(k1=0.0, k3=2.5)
    seconds = _median_time(lambda: simulate(short, gains), 3)
    _row("reference path (Python loop), 2 s", 1, short.n_steps, seconds, "median of 3")

    # Accuracy matching: error of each path against a tight solve_ivp solution of the same scheme.
    batch_tss = BatchEvaluator(short)(np.array([[0.0, 2.5]]))[0]
    rtol, ivp_error, batch_error = matched_rtol(0.0, 2.5, short, batch_tss=batch_tss)
    seconds = _median_time(lambda: solve_ivp_tss(0.0, 2.5, short, rtol=rtol, atol=rtol * 1e-2), 3)
    ivp_rate = _row(
        f"solve_ivp per candidate (RK45, rtol {rtol:g}), 2 s",
        1,
        short.n_steps,
        seconds,
        f"TSS error {ivp_error:.1e} vs batch {batch_error:.1e}",
    )
    print(f"\nbatch (S = 400) / solve_ivp throughput ratio: {rates[400] / ivp_rate:.3g}x")
    _rk4_step_row()
    return failures


def _kernel_rows(rng: np.random.Generator) -> tuple[dict[int, float], list[str]]:
    """The kernel against the reference kernel of 5a95b48, timed interleaved on the same populations."""
    scenario = Scenario()
    evaluator = BatchEvaluator(scenario)
    params = scenario.params.as_tuple()
    master = reference._master_trajectory(np.asarray(scenario.master_x0, dtype=float), FULL_STEPS, scenario.dt, *params)
    slave_x0 = np.asarray(scenario.slave_x0, dtype=float)
    rates, failures = {}, []
    for size, repeats in ((50, 15), (400, 9)):
        population = np.column_stack([rng.uniform(0, 0.79, size), rng.uniform(0, 10, size)])
        k1, k3 = population[:, 0].copy(), population[:, 1].copy()
        blocks = min(numba.get_num_threads(), size)  # as 5a95b48's BatchEvaluator split them

        def pinned(k1=k1, k3=k3, blocks=blocks):
            return reference._tss_kernel(k1, k3, master, slave_x0, 0, scenario.dt, *params, blocks)

        # The first calls compile (or load the cache) outside the timing.
        same = np.array_equal(evaluator(population), pinned())
        times = _interleaved_times({"kernel": lambda p=population: evaluator(p), "reference": pinned}, repeats)
        seconds = {name: statistics.median(values) for name, values in times.items()}
        # The median of the ratios of neighbouring runs: a busier spell of the machine slows both of a pair.
        ratio = statistics.median(r / k for r, k in zip(times["reference"], times["kernel"]))
        note = f"median of {repeats}, interleaved"
        rates[size] = _row(f"batch evaluator, S = {size}, 70 s", size, FULL_STEPS, seconds["kernel"], note)
        _row(f"reference kernel of 5a95b48, S = {size}, 70 s", size, FULL_STEPS, seconds["reference"], note)
        verdict = "ok" if ratio >= KERNEL_FLOOR else f"FAILS the floor of {KERNEL_FLOOR}x"
        print(f"| kernel / reference, S = {size} | {ratio:.2f}x | | {verdict}; TSS bit for bit the same: {same}")
        if ratio < KERNEL_FLOOR:
            failures.append(
                f"batch kernel at {ratio:.2f}x the reference kernel of 5a95b48 (S = {size}), below {KERNEL_FLOOR}x"
            )
        if not same:
            failures.append(f"batch kernel and the reference kernel of 5a95b48 disagree on the TSS (S = {size})")
    return rates, failures


def _rk4_step_row() -> None:
    """``rk4_step`` on builtin floats, as a node steps, beside the pinned steps of 7a7b264 and 5a95b48: CPU time per
    call, the best of 9 runs of 20,000 calls each, the three taken in turn (a busier spell hits them alike)."""
    params = PAPER_PARAMS.as_tuple()
    a, b, c, d, e = params
    x, y, z, u, h = 8.0, 2.0, 3.0, 0.5, 1e-3
    calls = range(20_000)

    def current():
        for _ in calls:
            rk4_step(x, y, z, u, h, params)

    def pinned_7a7b264():
        for _ in calls:
            reference_step.rk4_step(x, y, z, u, h, a, b, c, d, e)

    def pinned_5a95b48():
        for _ in calls:
            reference.rk4_step(x, y, z, u, h, a, b, c, d, e)

    results = (
        rk4_step(x, y, z, u, h, params),
        reference_step.rk4_step(x, y, z, u, h, a, b, c, d, e),
        reference.rk4_step(x, y, z, u, h, a, b, c, d, e),
    )
    same = len({struct.pack("<3d", *map(float, result)) for result in results}) == 1
    loops = {"current": current, "7a7b264": pinned_7a7b264, "5a95b48": pinned_5a95b48}
    best = dict.fromkeys(loops, float("inf"))
    for _ in range(9):
        for name, loop in loops.items():
            start = time.thread_time()
            loop()
            best[name] = min(best[name], (time.thread_time() - start) / len(calls))
    verdict = "meets" if best["current"] * 1e6 <= RK4_STEP_TARGET_US else "MISSES"
    print(
        f"rk4_step on builtin floats: {best['current'] * 1e6:.2f} us per call (CPU time): "
        f"{verdict} the target of {RK4_STEP_TARGET_US:g} us; pinned 7a7b264 step {best['7a7b264'] * 1e6:.2f} us "
        f"({best['7a7b264'] / best['current']:.2f}x the current's time), 5a95b48 step (np.maximum) "
        f"{best['5a95b48'] * 1e6:.2f} us; same state bit for bit: {same}"
    )


def _conditions_rows(rng: np.random.Generator) -> None:
    noisy = Scenario(conditions=Conditions(delay_steps=5, noise_std=1e-3, noise_seed=1))
    ideal, conditioned = BatchEvaluator(Scenario()), BatchEvaluator(noisy)
    for size in (50, 400):
        population = np.column_stack([rng.uniform(0, 0.79, size), rng.uniform(0, 10, size)])
        ideal(population[:1]), conditioned(population[:1])  # compiled (or the cache loaded) outside the timing
        seconds = _interleaved_medians(
            {"ideal": lambda p=population: ideal(p), "conditioned": lambda p=population: conditioned(p)}, 7
        )
        _row(f"batch, ideal loop, S = {size}, 70 s", size, FULL_STEPS, seconds["ideal"], "median of 7, interleaved")
        _row(
            f"batch, delay 5 steps + noise, S = {size}, 70 s",
            size,
            FULL_STEPS,
            seconds["conditioned"],
            f"{seconds['conditioned'] / seconds['ideal']:.2f}x the ideal loop's cost per candidate-step (target 1.5x)",
        )
    # A robust objective's 8 conditions: delays 0-6 ms, one with a 5 % slave mismatch, all with noise.
    conditions = [Conditions(delay_steps=d, noise_std=1e-3, noise_seed=d) for d in range(0, 7)]
    conditions.append(Conditions(slave_params=with_mismatch(PAPER_PARAMS, (0.05,) * 5), noise_std=1e-3))
    scenarios = [Scenario(conditions=c) for c in conditions]
    together = ConditionsEvaluator(scenarios)
    separate = [BatchEvaluator(scenario) for scenario in scenarios]
    population = np.column_stack([rng.uniform(0, 0.79, 50), rng.uniform(0, 10, 50)])
    together(population[:1])
    seconds = _interleaved_medians(
        {
            "together": lambda: together(population),
            "separate": lambda: [evaluator(population) for evaluator in separate],
        },
        5,
    )
    runs = 50 * len(scenarios)
    _row("batch, S = 50 x 8 conditions, one call", runs, FULL_STEPS, seconds["together"], "median of 5, interleaved")
    _row(
        "batch, S = 50 x 8 conditions, 8 calls",
        runs,
        FULL_STEPS,
        seconds["separate"],
        f"one call is {seconds['separate'] / seconds['together']:.2f}x faster",
    )


if __name__ == "__main__":
    main()
