"""The backstepping law of section 3, step 3, and the error dynamics it produces."""

import numpy as np
import pytest

from colpitts_core.closed_form import error_dynamics_matrix
from colpitts_core.control import control_input
from colpitts_core.gains import Gains
from colpitts_core.model import PAPER_PARAMS, nonlinearity, vector_field

A, B, C, D, E = PAPER_PARAMS.as_tuple()


def test_law_with_k1_zero_is_cancellation_plus_k3_e1():
    master, slave = (10.45, 0.718, 8.89), (8.0, 2.0, 3.0)
    u = control_input(*master, *slave, 0.0, 2.5, PAPER_PARAMS.as_tuple())
    expected = -A * nonlinearity(8.89, E) + A * nonlinearity(3.0, E) + 2.5 * (10.45 - 8.0)
    assert u == pytest.approx(expected, rel=1e-15)


def test_law_matches_the_printed_formula_term_by_term():
    rng = np.random.default_rng(1)
    master, slave = rng.normal(0, 5, 3), rng.normal(0, 5, 3)
    k1, k3 = 0.37, 1.9
    e1, e2, e3 = master - slave
    w2, w3 = e2 + k1 * e3, e1
    printed = (
        -A * nonlinearity(master[2], E)
        + A * nonlinearity(master[2] - e3, E)
        + k3 * w3
        + (k1**2 - B * k1 + D * k1) * w2
        + (D * k1 - k1 + B * k1**2 - k1**3 - 2 * D * k1**2 - D**2 * k1) * e3
    )
    assert control_input(*master, *slave, k1, k3, PAPER_PARAMS.as_tuple()) == pytest.approx(printed, rel=1e-12)


@pytest.mark.parametrize(("k1", "k3"), [(0.0, 2.5), (0.3, 1.0), (0.79, 7.0)])
def test_closed_loop_error_derivative_is_linear(k1, k3):
    # In continuous time the law cancels F exactly: d/dt (master - slave) = A e for any states.
    rng = np.random.default_rng(2)
    matrix = error_dynamics_matrix(Gains(k1=k1, k3=k3), PAPER_PARAMS)
    for _ in range(20):
        master, slave = rng.normal(5, 6, 3), rng.normal(5, 6, 3)
        u = control_input(*master, *slave, k1, k3, PAPER_PARAMS.as_tuple())
        de = vector_field(0.0, master, (PAPER_PARAMS, 0.0)) - vector_field(0.0, slave, (PAPER_PARAMS, u))
        np.testing.assert_allclose(de, matrix @ (master - slave), rtol=1e-10, atol=1e-10)


def test_law_is_elementwise_on_arrays():
    master = np.array([[10.0, 1.0, 8.0], [1.0, 2.0, 12.0]])
    slave = np.array([[8.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    together = control_input(*master.T, *slave.T, 0.2, 3.0, PAPER_PARAMS.as_tuple())
    apart = [control_input(*m, *s, 0.2, 3.0, PAPER_PARAMS.as_tuple()) for m, s in zip(master, slave)]
    np.testing.assert_allclose(together, apart, rtol=1e-15)
