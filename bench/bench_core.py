"""Batch evaluator throughput against per-candidate paths (issue 2).

Rows, measured in this run:
- the batch evaluator (numba, candidates vectorised, blocks over the cores) for
  populations of 50 and 400 candidates over the full 70-s horizon at h = 1 ms;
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
import time

import numpy as np
from baselines import solve_ivp_tss

from colpitts_core.batch import BatchEvaluator, ConditionsEvaluator
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.gains import Gains
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate

FULL_STEPS = Scenario().n_steps


def _median_time(call, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _interleaved_medians(calls: dict, repeats: int) -> dict:
    """Median wall time of each call, the calls taken in turn so that a slower spell of the machine hits them alike."""
    times = {name: [] for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            start = time.perf_counter()
            call()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(values) for name, values in times.items()}


def _row(name: str, candidates: int, steps: int, seconds: float, note: str = "") -> float:
    rate = candidates * steps / seconds
    per_1000 = 1000 * FULL_STEPS / rate
    print(f"| {name:<44} | {rate:>14.4g} | {per_1000:>14.4g} | {note}")
    return rate


def main() -> None:
    rng = np.random.default_rng(0)
    scenario = Scenario()
    evaluator = BatchEvaluator(scenario)
    evaluator(np.array([[0.0, 2.5]]))  # JIT compile (or load the cache) outside the timing
    print("| path | candidate-steps/s | s / 1000 evals | note")
    print("|---|---|---|---")
    rates = {}
    for size in (50, 400):
        population = np.column_stack([rng.uniform(0, 0.79, size), rng.uniform(0, 10, size)])
        seconds = _median_time(lambda population=population: evaluator(population), 5)
        rates[size] = _row(f"batch evaluator, S = {size}, 70 s", size, FULL_STEPS, seconds, "median of 5")

    _conditions_rows(rng)

    short = Scenario(t_final=2.0)
    gains = Gains(k1=0.0, k3=2.5)
    seconds = _median_time(lambda: simulate(short, gains), 3)
    _row("reference path (Python loop), 2 s", 1, short.n_steps, seconds, "median of 3")

    # Accuracy matching: error of each path against a tight solve_ivp solution of the same scheme.
    tight = solve_ivp_tss(0.0, 2.5, short, rtol=1e-12, atol=1e-14)
    batch_error = abs(BatchEvaluator(short)(np.array([[0.0, 2.5]]))[0] - tight) / tight
    chosen = None
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9):
        error = abs(solve_ivp_tss(0.0, 2.5, short, rtol=rtol, atol=rtol * 1e-2) - tight) / tight
        if error <= batch_error:
            chosen = (rtol, error)
            break
    rtol, ivp_error = chosen or (1e-9, float("nan"))
    seconds = _median_time(lambda: solve_ivp_tss(0.0, 2.5, short, rtol=rtol, atol=rtol * 1e-2), 3)
    ivp_rate = _row(
        f"solve_ivp per candidate (RK45, rtol {rtol:g}), 2 s",
        1,
        short.n_steps,
        seconds,
        f"TSS error {ivp_error:.1e} vs batch {batch_error:.1e}",
    )
    print(f"\nbatch (S = 400) / solve_ivp throughput ratio: {rates[400] / ivp_rate:.3g}x")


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
