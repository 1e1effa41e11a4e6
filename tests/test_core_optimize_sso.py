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


def test_stages_follow_eqs_11_to_13_in_the_evaluated_points():
    calls = []

    def recorder(p):
        calls.append(np.array(p))
        return np.sum((p - 3.0) ** 2, axis=1)

    n, k, stages = 5, 2, 3
    shark_smell(
        recorder, [(0.5, 10.0), (0.5, 10.0)], config=SSOConfig(population=n, iterations=stages, local_points=k), rng=0
    )
    assert [len(c) for c in calls] == [n] + [4 * n, (1 + k) * n] * stages
    x = calls[0]
    for stage in range(stages):
        probes = calls[1 + 2 * stage].reshape(n, 2, 2, 2)  # shark, coordinate probed, probe, point
        # The probes of one coordinate keep the other at the shark's position X.
        np.testing.assert_array_equal(np.column_stack([probes[:, 1, 0, 0], probes[:, 0, 0, 1]]), x)
        candidates = calls[2 + 2 * stage].reshape(n, 1 + k, 2)
        y, z = candidates[:, 0], candidates[:, 1:]
        # Eq. (12): an unclipped Z = (1 + R3) Y lies on the ray through Y, with 1 + R3 in [0, 2).
        inside = np.all((z > 0.5) & (z < 10.0), axis=2)
        ratio = z[..., 0] / y[:, None, 0]
        np.testing.assert_allclose((z[..., 1] / y[:, None, 1])[inside], ratio[inside], rtol=1e-12)
        assert np.all((ratio[inside] >= 0.0) & (ratio[inside] < 2.0))
        # Eq. (13): the next X is the lowest of Y and its Z points.
        values = np.sum((candidates - 3.0) ** 2, axis=2)
        x = candidates[np.arange(n), np.argmin(values, axis=1)]
