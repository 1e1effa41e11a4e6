"""Finite-difference gradients: exact for quadratics, one-sided at the walls, probes never leave the box."""

import numpy as np

from colpitts_core.optimize import Bounds
from colpitts_core.optimize.gradient import gradient_from_probes, probe_points

BOUNDS = Bounds(lower=(0.0, 0.0), upper=(1.0, 10.0))
STEP = 1e-3


def quadratic(p):
    x, y = p[:, 0], p[:, 1]
    return 3.0 * x**2 + 2.0 * x * y - 0.5 * y**2 + x - 4.0 * y


def quadratic_gradient(p):
    x, y = p[:, 0], p[:, 1]
    return np.column_stack([6.0 * x + 2.0 * y + 1.0, 2.0 * x - y - 4.0])


def test_all_stencils_are_exact_for_a_quadratic_and_probes_stay_inside():
    # Interior, on the lower walls, within h of the upper walls, and in corners.
    x = np.array([[0.5, 5.0], [0.0, 5.0], [0.5, 0.0], [1.0, 9.9995], [0.0, 10.0], [0.9996, 0.0004]])
    probes, stencils = probe_points(x, bounds=BOUNDS, step=STEP)
    assert probes.shape == (x.shape[0] * 2 * 2, 2)
    assert BOUNDS.contains(probes)
    grad = gradient_from_probes(quadratic(x), quadratic(probes), stencils, step=STEP)
    np.testing.assert_allclose(grad, quadratic_gradient(x), rtol=1e-9, atol=1e-8)
    # Central inside, forward at the lower walls, backward at the upper walls.
    assert stencils[0].tolist() == [0, 0]
    assert stencils[1].tolist() == [1, 0] and stencils[2].tolist() == [0, 1]
    assert stencils[3].tolist() == [2, 2] and stencils[4].tolist() == [1, 2]


def test_probes_move_one_coordinate_at_a_time():
    x = np.array([[0.3, 4.0]])
    probes, _ = probe_points(x, bounds=BOUNDS, step=STEP)
    moved = probes != x
    assert moved.sum(axis=1).tolist() == [1, 1, 1, 1]
    assert moved[:, 0].tolist() == [True, True, False, False]


def test_gradient_of_a_non_polynomial_is_second_order_accurate():
    f = lambda p: np.exp(p[:, 0]) * np.sin(p[:, 1])  # noqa: E731
    x = np.array([[0.0, 1.0], [0.4, 2.0]])
    exact = np.column_stack([np.exp(x[:, 0]) * np.sin(x[:, 1]), np.exp(x[:, 0]) * np.cos(x[:, 1])])
    errors = []
    for step in (1e-2, 5e-3):
        probes, stencils = probe_points(x, bounds=BOUNDS, step=step)
        errors.append(np.max(np.abs(gradient_from_probes(f(x), f(probes), stencils, step=step) - exact)))
    # Halving h quarters the error.
    assert 3.0 < errors[0] / errors[1] < 5.0
