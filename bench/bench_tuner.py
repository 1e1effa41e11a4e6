"""Tuner benchmark: one full SSO run and one PSO run under the paper's protocol, scipy's differential evolution
with SSO's evaluation budget on the same objective, and the SSO tune against per-candidate solve_ivp loops doing its
evaluations.

The protocol: population 50, 30 iterations, h = 1 ms, t_f = 70 s, controller on from t = 0, seed 0. The
reference minimum is a tightly converged bounded Brent search over k3 on the wall k1 = 0 (where the minimum is,
tests/test_core_optimize_accuracy.py). Target: one full SSO run in at most 10 s on the 2-core machine.
"""

from __future__ import annotations

import time

import numpy as np
from baselines import matched_rtol, solve_ivp_tss, solve_ivp_tss_continuous
from scipy.optimize import differential_evolution, minimize_scalar

from colpitts_core.batch import BatchEvaluator
from colpitts_core.optimize import PSOConfig, SSOConfig, gain_bounds, particle_swarm, shark_smell
from colpitts_core.scenario import Scenario

SSO_TARGET_S = 10.0
SOLVE_IVP_T_FINAL = 2.0  # s of sim time per candidate for the per-held-step solve_ivp loop (2,000 steps): it is slow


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

    _sso_against_solve_ivp(scenario, evaluator, sso)


def _sso_against_solve_ivp(scenario: Scenario, evaluator: BatchEvaluator, sso) -> None:
    """The SSO tune (its evaluations of the 70-s TSS through the batch evaluator, the optimiser's own work
    included) against a per-candidate solve_ivp loop doing the same evaluations of the same objective.

    The loop integrates every held step with solve_ivp at the tolerance whose TSS error matches the batch path's
    (both against a tight solve_ivp solution of the same scheme): the same problem, as accurate. One evaluation
    takes it minutes, so its time for the SSO's evaluations is its measured time per candidate-step (the SSO's
    best gains and two others, SOLVE_IVP_T_FINAL s of sim time each) times the SSO's candidate-steps; the cost of
    a held step hardly depends on the candidate or the time. Beside it, the loop a first scipy version would
    write: one solve_ivp call per candidate over the whole 70 s with the law inside the right-hand side (U not
    held, so another problem; its TSS differs from the sampled-data one by the hold's effect, printed), measured
    on one full evaluation.
    """
    steps = scenario.n_steps - scenario.enable_step
    short = Scenario(t_final=SOLVE_IVP_T_FINAL)
    k1, k3 = (float(v) for v in sso.x)
    candidates = [(k1, k3), (0.0, 2.5), (0.4, 8.0)]
    batch_tss = BatchEvaluator(short)(np.array([[k1, k3]]))[0]
    rtol, ivp_error, batch_error = matched_rtol(k1, k3, short, batch_tss=batch_tss)
    start = time.perf_counter()
    for c1, c3 in candidates:
        solve_ivp_tss(c1, c3, short, rtol=rtol, atol=rtol * 1e-2)
    per_step = (time.perf_counter() - start) / (len(candidates) * short.n_steps)
    held_s = sso.nfev * steps * per_step

    start = time.perf_counter()
    continuous = solve_ivp_tss_continuous(k1, k3, scenario, rtol=rtol, atol=rtol * 1e-2)
    continuous_s = (time.perf_counter() - start) * sso.nfev
    sampled = evaluator(np.array([[k1, k3]]))[0]

    print()
    print(f"SSO tune (50 x 30, seed 0): {sso.nfev} evaluations of the {scenario.t_final:g}-s TSS, {sso.wall_s:.2f} s")
    print("| the same evaluations by | seconds | SSO tune's speed-up | note |")
    print("|---|---|---|---|")
    print(
        f"| a per-candidate solve_ivp loop, RK45 per held step, rtol {rtol:g} | {held_s:.3g} | "
        f"{held_s / sso.wall_s:.3g}x | {per_step * 1e6:.0f} us per candidate-step measured on "
        f"{len(candidates)} x {short.n_steps} steps; TSS error {ivp_error:.1e} vs the batch path's {batch_error:.1e} |"
    )
    print(
        f"| one solve_ivp call per candidate over {scenario.t_final:g} s, the law continuous, rtol {rtol:g} | "
        f"{continuous_s:.3g} | {continuous_s / sso.wall_s:.3g}x | one full evaluation measured; another problem: "
        f"TSS {continuous:.9f} vs the sampled-data {sampled:.9f} ({(continuous - sampled) / sampled:+.1e}) |"
    )


if __name__ == "__main__":
    main()
