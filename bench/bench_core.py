"""Batch evaluator throughput against per-candidate paths (issue 2).

Rows, measured in this run:
- the batch evaluator (numba, candidates vectorised, blocks over the cores) for
  populations of 50 and 400 candidates over the full 70-s horizon at h = 1 ms;
- the per-candidate reference path (colpitts_core.simulate, plain Python);
- the per-candidate ``solve_ivp`` path (bench/baselines.py) at the tolerance whose
  TSS error matches the batch path's (both against a tight solve_ivp solution).
Candidate-steps/s = candidates x steps / wall time; "s / 1000 evals" is the
time for 1,000 full 70-s evaluations at that throughput.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from baselines import solve_ivp_tss

from colpitts_core.batch import BatchEvaluator
from colpitts_core.gains import Gains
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


if __name__ == "__main__":
    main()
