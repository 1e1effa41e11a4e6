"""The Colpitts model of eqs. (1)-(3) and its parameters."""

import numba
import numpy as np
import pytest

from colpitts_core.model import PAPER_PARAMS, ColpittsParams, derivatives, nonlinearity, vector_field


def test_paper_parameters():
    assert PAPER_PARAMS.as_tuple() == (30.0, 0.8, 20.0, 0.08, 10.0)


@pytest.mark.parametrize(
    ("z", "expected"),
    [(0.0, 9.0), (5.5, 3.5), (-2.0, 11.0), (9.0, 0.0), (9.0 + 1e-12, 0.0), (12.0, 0.0)],
)
def test_nonlinearity_is_e_minus_one_minus_z_below_the_knee(z, expected):
    assert nonlinearity(z, 10.0) == pytest.approx(expected, abs=1e-15)


def test_nonlinearity_elementwise_on_arrays():
    z = np.array([[0.0, 9.5], [8.0, 20.0]])
    np.testing.assert_array_equal(nonlinearity(z, 10.0), [[9.0, 0.0], [1.0, 0.0]])


def test_derivatives_match_equation_two_by_hand():
    # x, y, z = 1, 2, 3 is below the knee: F = 10 - 1 - 3 = 6.
    dx, dy, dz = derivatives(1.0, 2.0, 3.0, 0.5, *PAPER_PARAMS.as_tuple())
    assert dx == pytest.approx(2.0 - 30.0 * 6.0 + 0.5)
    assert dy == pytest.approx(20.0 - 1.0 - 0.8 * 2.0 - 3.0)
    assert dz == pytest.approx(2.0 - 0.08 * 3.0)


def test_vector_field_broadcasts_and_adds_u_to_dx_only():
    states = np.array([[10.45, 0.718, 8.89], [8.0, 2.0, 3.0]])
    free = vector_field(0.0, states, (PAPER_PARAMS, 0.0))
    forced = vector_field(0.0, states, (PAPER_PARAMS, np.array([1.0, -2.0])))
    assert free.shape == (2, 3)
    np.testing.assert_allclose(forced - free, [[1.0, 0.0, 0.0], [-2.0, 0.0, 0.0]], atol=1e-13)


@pytest.mark.parametrize("kwargs", [{"a": float("nan")}, {"b": 0.0}, {"c": "20"}, {"d": True}])
def test_invalid_parameters_are_rejected(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        ColpittsParams(**kwargs)


@numba.njit
def _compiled_nonlinearity(z, e, out):
    # A compiled caller as the batch kernel is one: a loop over an array that LLVM vectorises.
    for j in range(z.shape[0]):
        out[j] = nonlinearity(z[j], e)


@numba.njit
def _compiled_scalar_nonlinearity(z, e):
    return nonlinearity(z, e)


@pytest.mark.parametrize("e", [10.0, 1.0, 0.5, -3.0])
def test_nonlinearity_is_one_rule_bit_for_bit_on_floats_arrays_and_compiled(e):
    # F = max(e - 1 - z, 0) as np.maximum computes it, on every kind of caller: builtin floats (the nodes), arrays
    # (vector_field) and compiled code (the batch kernel), for the signed zeros, the infinities, NaN of both signs
    # and the knee z = e - 1 with its neighbours.
    knee = e - 1.0
    z = np.array(
        [
            0.0,
            -0.0,
            knee,
            np.nextafter(knee, -np.inf),
            np.nextafter(knee, np.inf),
            3.0,
            -2.0,
            12.0,
            1e308,
            -1e308,
            5e-324,
            -5e-324,
            np.inf,
            -np.inf,
            np.nan,
            -np.nan,
        ]
    )
    expected = np.maximum(e - 1.0 - z, 0.0).view(np.uint64)
    floats = np.array([nonlinearity(float(value), e) for value in z])
    compiled = np.empty_like(z)
    _compiled_nonlinearity(z, e, compiled)
    scalar_compiled = np.array([_compiled_scalar_nonlinearity(float(value), e) for value in z])
    for name, values in [
        ("floats", floats),
        ("array", nonlinearity(z, e)),
        ("compiled loop", compiled),
        ("compiled scalar", scalar_compiled),
    ]:
        assert values.dtype == np.float64, name
        np.testing.assert_array_equal(values.view(np.uint64), expected, err_msg=f"{name}: {values} for z = {z}")
    assert all(type(nonlinearity(float(value), e)) is float for value in z)
