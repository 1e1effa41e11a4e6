"""SSO specifics: the velocity limit of eq. (10) and its zero-velocity rule, the settings, the cost per stage."""

import math

import numpy as np
import pytest

from colpitts_core.optimize import SSOConfig, shark_smell
from colpitts_core.optimize.sso import limit_velocity


def test_velocity_limit_takes_the_smaller_magnitude_with_the_sign_of_the_new_velocity():
    raw = np.array([[3.0, -3.0], [0.5, -0.5]])
    previous = np.array([[0.5, 0.5], [-1.0, 1.0]])
    np.testing.assert_array_equal(limit_velocity(raw, previous, gamma=2.0), [[1.0, -1.0], [0.5, -0.5]])


def test_zero_previous_velocity_leaves_the_new_one_unlimited():
    raw = np.array([[3.0, -7.0]])
    np.testing.assert_array_equal(limit_velocity(raw, np.array([[0.0, 1.0]]), gamma=4.0), [[3.0, -4.0]])


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mu", 0.0),
        ("mu", math.nan),
        ("alpha", 1.0),
        ("alpha", 0.0),
        ("gamma", -1.0),
        ("local_points", 0),
        ("gradient_step", 0.0),
    ],
)
def test_bad_settings_are_rejected_naming_the_setting(field, value):
    with pytest.raises(ValueError, match=field):
        SSOConfig(**{field: value})


def test_evaluations_per_stage_are_probes_plus_forward_point_plus_local_points():
    config = SSOConfig(population=7, iterations=5, local_points=4)
    # 7 initial + 5 stages x 7 sharks x (4 probes + 1 + 4).
    assert config.evaluations(2) == 7 + 5 * 7 * 9
    result = shark_smell(lambda p: np.sum(p**2, axis=1), [(0.0, 1.0), (0.0, 1.0)], config=config, rng=0)
    assert result.nfev == config.evaluations(2)


def test_gradient_step_must_fit_in_the_box():
    with pytest.raises(ValueError, match="gradient_step"):
        shark_smell(lambda p: p[:, 0], [(0.0, 1e-5)], config=SSOConfig(gradient_step=1e-5))


def test_the_gradient_drives_the_sharks_downhill():
    # A tilted plane: the minimum is the corner the gradient points away from, reached through eq. (9) alone
    # (the local search Z = (1 + R3) Y of a point near the origin stays near it).
    result = shark_smell(
        lambda p: 2.0 * p[:, 0] + p[:, 1], [(0.0, 1.0), (0.0, 1.0)], config=SSOConfig(population=4, iterations=5), rng=0
    )
    np.testing.assert_array_equal(result.x, [0.0, 0.0])
