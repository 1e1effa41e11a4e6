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
