"""Tuner benchmark: one full SSO run and one PSO run under the paper's protocol, scipy's differential evolution
with SSO's evaluation budget on the same objective, and the batch path against the per-candidate solve_ivp one.

The protocol: population 50, 30 iterations, h = 1 ms, t_f = 70 s, controller on from t = 0, seed 0. The
reference minimum is a tightly converged bounded Brent search over k3 on the wall k1 = 0 (where the minimum is,
tests/test_core_optimize_accuracy.py). Target: one full SSO run in at most 10 s on the 2-core machine.
"""

from __future__ import annotations

import time

import numpy as np
from baselines import solve_ivp_tss
from scipy.optimize import differential_evolution, minimize_scalar

from colpitts_core.batch import BatchEvaluator
from colpitts_core.optimize import PSOConfig, SSOConfig, gain_bounds, particle_swarm, shark_smell
from colpitts_core.scenario import Scenario

SSO_TARGET_S = 10.0
SOLVE_IVP_T_FINAL = 0.5  # s of sim time for the per-candidate reference (500 steps): it is slow


def _row(name: str, nfev: int, seconds: float, tss: float, reference: float, steps: int) -> str:
    rate = nfev * steps / seconds
    return f"| {name} | {nfev} | {seconds:.2f} | {tss:.9f} | {(tss - reference) / reference:.1e} | {rate / 1e6:.1f}M |"


def main() -> None:
    scenario = Scenario()
    start = time.perf_counter()
    evaluator = BatchEvaluator(scenario)
    build_s = time.perf_counter() - start
    steps = scenario.n_steps - scenario.enable_step
    bounds = gain_bounds(b=scenario.params.b)
    reference = minimize_scalar(
        lambda k3: evaluator(np.array([[0.0, k3]]))[0], bounds=(0.5, 5.0), method="bounded", options={"xatol": 1e-9}
    ).fun

    sso = shark_smell(evaluator, bounds, config=SSOConfig(), rng=0)
    pso = particle_swarm(evaluator, bounds, config=PSOConfig(), rng=0)

    budget = SSOConfig().evaluations(2)
    members = 50
    before = evaluator.nfev
    start = time.perf_counter()
    de = differential_evolution(
        lambda x: evaluator(x.T),
        list(zip(bounds.lower, bounds.upper, strict=True)),
        popsize=members // 2,
        maxiter=budget // members - 1,
        tol=0.0,
        atol=0.0,
        polish=False,
        vectorized=True,
        updating="deferred",
        rng=0,
    )
    de_s = time.perf_counter() - start
    de_nfev = evaluator.nfev - before

    print(
        f"objective: TSS over {scenario.n_steps} steps (h = {scenario.dt} s, t_f = {scenario.t_final} s); "
        f"evaluator build {build_s:.2f} s; reference minimum {reference:.9f}"
    )
    print("| run | evaluations | seconds | best TSS | rel. error | candidate-steps/s |")
    print("|---|---|---|---|---|---|")
    print(_row("SSO (50 x 30, seed 0)", sso.nfev, sso.wall_s, sso.fun, reference, steps))
    print(_row("PSO (50 x 30, seed 0)", pso.nfev, pso.wall_s, pso.fun, reference, steps))
    print(
        _row(
            f"scipy differential_evolution ({members} x {budget // members - 1}, SSO's budget)",
            de_nfev,
            de_s,
            float(de.fun),
            reference,
            steps,
        )
    )
    print(f"differential_evolution stopped after {de.nit} generations: {de.message}")
    verdict = "meets" if sso.wall_s <= SSO_TARGET_S else "MISSES"
    print(f"SSO run {sso.wall_s:.2f} s: {verdict} the target of {SSO_TARGET_S:g} s")

    short = Scenario(t_final=SOLVE_IVP_T_FINAL)
    start = time.perf_counter()
    solve_ivp_tss(0.0, 2.5, short)
    ivp_rate = short.n_steps / (time.perf_counter() - start)
    population = np.column_stack([np.zeros(400), np.linspace(0.5, 5.0, 400)])
    start = time.perf_counter()
    evaluator(population)
    batch_rate = population.shape[0] * steps / (time.perf_counter() - start)
    print()
    print("| path | candidate-steps/s | speed-up |")
    print("|---|---|---|")
    print(f"| solve_ivp per candidate (RK45 per held step, {short.n_steps} steps) | {ivp_rate:.3g} | 1 |")
    print(f"| batch evaluator (400 candidates x {steps} steps) | {batch_rate:.3g} | {batch_rate / ivp_rate:.3g} |")
    print(
        f"| batch evaluator inside the SSO run | {sso.nfev * steps / sso.wall_s:.3g} | "
        f"{sso.nfev * steps / sso.wall_s / ivp_rate:.3g} |"
    )


if __name__ == "__main__":
    main()
