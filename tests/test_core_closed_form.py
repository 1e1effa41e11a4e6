"""Independent check of the simulator: convergence to the closed-form continuous-time TSS.

With the controller on from t = 0, the law cancels F exactly in continuous time and
the error obeys e' = A e, so TSS = e0^T (P - exp(A^T T) P exp(A T)) e0 with
A^T P + P A = -I. The sampled-data scheme holds U over each step: its TSS must
converge to that value at first order in h.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from colpitts_core.batch import BatchEvaluator
from colpitts_core.closed_form import error_dynamics_matrix, tss_closed_form
from colpitts_core.gains import Gains
from colpitts_core.model import PAPER_PARAMS, ColpittsParams
from colpitts_core.scenario import Scenario

GAINS = [(0.0, 2.5), (0.3, 1.0), (0.7, 6.0)]
E0 = np.subtract(Scenario().master_x0, Scenario().slave_x0)


def test_closed_form_equals_a_direct_integration_of_the_linear_system():
    for k1, k3 in GAINS:
        matrix = error_dynamics_matrix(Gains(k1=k1, k3=k3), PAPER_PARAMS)

        def rhs(t, y, matrix=matrix):
            return np.concatenate([matrix @ y[:3], [y[:3] @ y[:3]]])

        sol = solve_ivp(rhs, (0.0, 40.0), np.concatenate([E0, [0.0]]), rtol=1e-11, atol=1e-12)
        assert tss_closed_form(E0, Gains(k1=k1, k3=k3), PAPER_PARAMS, 40.0) == pytest.approx(sol.y[3, -1], rel=1e-8)


def test_simulated_tss_converges_to_the_closed_form_at_first_order():
    steps = [2e-3, 1e-3, 5e-4, 2.5e-4]
    population = np.array(GAINS)
    exact = np.array([tss_closed_form(E0, Gains(k1=k1, k3=k3), PAPER_PARAMS, 40.0) for k1, k3 in GAINS])
    errors = np.array([np.abs(BatchEvaluator(Scenario(dt=h, t_final=40.0))(population) - exact) for h in steps])
    orders = np.log2(errors[:-1] / errors[1:])  # (3 halvings, 3 gains)
    # The observed order approaches 1 from below as h -> 0 (higher-order terms fade).
    assert np.all(np.abs(orders[-1] - 1.0) < 0.05), orders
    assert np.all(np.diff(np.abs(orders - 1.0), axis=0) < 0), orders
    assert np.all(errors[-1] / exact < 1e-3)


def test_unstable_error_dynamics_are_refused():
    with pytest.raises(ValueError, match="not asymptotically stable"):
        tss_closed_form(E0, Gains(k1=0.0, k3=1.0), ColpittsParams(d=-1.0), 10.0)


def test_the_closed_form_is_never_negative_where_the_lyapunov_difference_cancels():
    # P - exp(A^T T) P exp(A T) at T = 2e-16 s: two O(|P|) matrices whose difference is about T I; the Lyapunov
    # form gave -7.8e-13 here. The Gramian by doubling gives T |e0|^2 to first order.
    e0 = np.array([101.51793401602333, 69.38978213156112, 101.83032819076297])
    gains, duration = Gains(k1=0.47542109900784735, k3=0.002859454905352195), 1.9925973477153033e-16
    assert tss_closed_form(e0, gains, PAPER_PARAMS, duration) == pytest.approx(duration * (e0 @ e0), rel=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(40):
        gains = Gains(k1=rng.uniform(0.0, 0.8), k3=10 ** rng.uniform(-6, 6))
        e0, duration = rng.normal(size=3) * 10 ** rng.uniform(-3, 3), 10 ** rng.uniform(-16, 2)
        assert tss_closed_form(e0, gains, PAPER_PARAMS, duration) >= 0.0


def test_error_dynamics_too_stiff_for_double_precision_are_refused():
    with pytest.raises(ValueError, match="too stiff for a closed form in floating point"):
        tss_closed_form(E0, Gains(k1=0.0, k3=1e300), PAPER_PARAMS, 70.0)
