"""Search boxes: validation, the admissible gain box, projection of moves."""

import math

import numpy as np
import pytest

from colpitts_core.optimize import Bounds, InvalidBoundsError, gain_bounds


def test_move_projects_onto_the_box_and_returns_the_travelled_velocity():
    bounds = Bounds(lower=(0.0, 0.0), upper=(1.0, 10.0))
    x = np.array([[0.2, 5.0], [0.9, 1.0]])
    new, travelled = bounds.move(x, np.array([[-0.5, 1.0], [0.05, 20.0]]))
    np.testing.assert_allclose(new, [[0.0, 6.0], [0.95, 10.0]])
    assert new[0, 0] == 0.0 and new[1, 1] == 10.0  # exactly on the walls
    np.testing.assert_allclose(travelled, [[-0.2, 1.0], [0.05, 9.0]])
    assert bounds.contains(new)
    assert not bounds.contains(np.array([[0.0, 10.000001]]))


def test_sample_is_inside_and_reproducible():
    bounds = Bounds(lower=(0.0, -2.0), upper=(0.5, 3.0))
    a = bounds.sample(np.random.default_rng(7), 1000)
    b = bounds.sample(np.random.default_rng(7), 1000)
    assert a.shape == (1000, 2) and bounds.contains(a)
    np.testing.assert_array_equal(a, b)
    # Uniform: both halves of each interval are populated.
    assert 400 < np.sum(a[:, 1] < 0.5) < 600


@pytest.mark.parametrize(
    ("k1", "k3", "name"),
    [
        ((0.0, 0.8), (0.0, 10.0), "k1"),  # k1 must stay strictly below b
        ((-0.1, 0.5), (0.0, 10.0), "k1"),
        ((0.0, 0.5), (-1.0, 10.0), "k3"),
        ((0.0, 0.5), (3.0, 3.0), "k3"),  # empty interval
        ((0.0, math.nan), (0.0, 10.0), "k1"),
        ((0.0, 0.5), (0.0, math.inf), "k3"),
    ],
)
def test_gain_bounds_outside_the_admissible_set_are_rejected_naming_the_gain(k1, k3, name):
    with pytest.raises(InvalidBoundsError, match=name) as caught:
        gain_bounds(k1=k1, k3=k3, b=0.8)
    assert caught.value.name == name


def test_default_gain_bounds_are_admissible():
    bounds = gain_bounds(b=0.8)
    assert bounds.names == ("k1", "k3")
    assert bounds.lower == (0.0, 0.0) and 0.0 < bounds.upper[0] < 0.8 and bounds.upper[1] > 0.0


def test_from_pairs_takes_scipy_style_bounds():
    bounds = Bounds.from_pairs([(0, 1), (2, 3)])
    assert bounds.lower == (0.0, 2.0) and bounds.upper == (1.0, 3.0) and bounds.names == ("x0", "x1")
    with pytest.raises(InvalidBoundsError):
        Bounds.from_pairs([(0, 1, 2)])
