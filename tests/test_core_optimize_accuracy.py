"""The accuracy bar: under the paper's protocol every one of 10 seeded SSO runs is within 1e-5 of the true minimum.

The protocol: population 50, 30 iterations, h = 1 ms, t_f = 70 s, controller on from t = 0, default search box.
The true minimum is established here independently of SSO: a tightly converged bounded Brent search over k3 on
the wall k1 = 0, a positive one-sided slope dTSS/dk1 there (so the wall is where the minimum is), and a grid over
the whole box with no point below it.
"""

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from colpitts_core.batch import BatchEvaluator
from colpitts_core.optimize import SSOConfig, gain_bounds, shark_smell
from colpitts_core.scenario import Scenario

RELATIVE_TOLERANCE = 1e-5


@pytest.fixture(scope="module")
def evaluator():
    return BatchEvaluator(Scenario(dt=1e-3, t_final=70.0, enable_at=0.0))


@pytest.fixture(scope="module")
def true_minimum(evaluator):
    def on_wall(k3):
        return float(evaluator(np.array([[0.0, k3]]))[0])

    found = minimize_scalar(on_wall, bounds=(0.5, 5.0), method="bounded", options={"xatol": 1e-9})
    assert found.success
    k3, tss = float(found.x), float(found.fun)
    # The wall k1 = 0 holds the minimum: TSS rises into the box (one-sided slope, two step sizes).
    for h in (1e-6, 1e-4):
        slope = (evaluator(np.array([[h, k3]]))[0] - tss) / h
        assert slope > 0.5
    # And no point of a grid over the whole box is lower.
    bounds = gain_bounds(b=0.8)
    k1_grid, k3_grid = np.meshgrid(
        np.linspace(bounds.lower[0], bounds.upper[0], 25), np.linspace(bounds.lower[1], bounds.upper[1], 41)
    )
    grid = np.column_stack([k1_grid.ravel(), k3_grid.ravel()])
    assert evaluator(grid).min() > tss
    return k3, tss


@pytest.mark.timeout(1800)  # 10 x 12,050 candidate runs of 70 s: ~70 s on a quiet machine, over 300 s at load 14
def test_ten_seeded_sso_runs_reach_the_true_minimum(evaluator, true_minimum):
    k3_true, tss_true = true_minimum
    bounds = gain_bounds(b=0.8)
    config = SSOConfig(population=50, iterations=30)
    for seed in range(10):
        result = shark_smell(evaluator, bounds, config=config, rng=seed)
        relative = (result.fun - tss_true) / tss_true
        assert relative <= RELATIVE_TOLERANCE, f"seed {seed}: TSS {result.fun!r} vs {tss_true!r}"
        # SSO cannot beat the reference by more than the reference's own convergence error.
        assert relative > -1e-10, f"seed {seed}: below the reference minimum, the reference is wrong"
        assert result.x[0] == pytest.approx(0.0, abs=1e-4) and result.x[1] == pytest.approx(k3_true, abs=0.02)
        assert result.nfev == config.evaluations(2)
