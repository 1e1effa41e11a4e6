"""Robust tuning against nominal tuning (issue 10): one SSO run (50 x 30, seed 0) on the TSS of the ideal loop and
one on the robust objective over 8 conditions (the robustness study's default set: delays 0 and 20 steps x 4 slaves
with a..e within +-5 %), each taken twice, interleaved, so that a slower spell of the machine hits both alike.

Target: a robust run at most 8x the time of a nominal run (one batch call per objective call across the conditions,
so the cost is the kernel's, linear in candidates x conditions). Wall seconds are the optimiser's own (``wall_s``,
the evaluator built before); CPU seconds are this process's, all threads, over the same run: on a machine that other
jobs share, a long run and a short one do not meet the same load, and the CPU time is the steadier comparison.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from colpitts_core.scenario import Scenario
from sso_tuner.robustness import DEFAULT_ROBUST_SET
from sso_tuner.tuning import TuningSetup, tune

RATIO_TARGET = 8.0
REPEATS = 2


def main() -> None:
    nominal = TuningSetup(scenario=Scenario())
    robust = TuningSetup(scenario=Scenario(), conditions=DEFAULT_ROBUST_SET)
    conditions = DEFAULT_ROBUST_SET.size
    steps = nominal.scenario.n_steps
    seconds: dict[str, list[float]] = {"nominal": [], "robust": []}
    cpu: dict[str, list[float]] = {"nominal": [], "robust": []}
    results = {}
    for _ in range(REPEATS):
        for name, setup in (("nominal", nominal), ("robust", robust)):
            start = time.perf_counter()
            evaluator = setup.objective()
            evaluator(np.array([[0.0, 2.5]]))  # compiled (or the cache loaded) outside the timing
            build_s = time.perf_counter() - start
            cpu_start = time.process_time()
            results[name] = tune(setup, evaluator=evaluator)
            cpu[name].append(time.process_time() - cpu_start)
            seconds[name].append(results[name].wall_s)
    print(
        f"objective: h = {nominal.scenario.dt} s, t_f = {nominal.scenario.t_final} s; evaluator build {build_s:.2f} s"
    )
    print("| run | evaluations | simulated runs | wall s (each) | CPU s (each) | candidate-steps/s | k1 | k3 | J |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, runs in (("nominal", 1), ("robust", conditions)):
        result = results[name]
        median = statistics.median(seconds[name])
        label = "SSO 50 x 30, TSS" if name == "nominal" else f"SSO 50 x 30, mean TSS over {conditions} conditions"
        print(
            f"| {label} | {result.nfev} | {result.nfev * runs} | {' / '.join(f'{s:.2f}' for s in seconds[name])} | "
            f"{' / '.join(f'{s:.2f}' for s in cpu[name])} | "
            f"{result.nfev * runs * steps / median:.3g} | {result.x[0]:.4g} | {result.x[1]:.6g} | {result.fun:.6g} |"
        )
    for what, times in (("wall", seconds), ("CPU", cpu)):
        ratios = [r / n for r, n in zip(times["robust"], times["nominal"], strict=True)]
        ratio = statistics.median(times["robust"]) / statistics.median(times["nominal"])
        verdict = "meets" if ratio <= RATIO_TARGET else "MISSES"
        print(
            f"robust / nominal, {what} time: {ratio:.2f}x (pairs {', '.join(f'{r:.2f}x' for r in ratios)}; "
            f"{conditions} conditions): {verdict} the target of {RATIO_TARGET:g}x"
        )


if __name__ == "__main__":
    main()
