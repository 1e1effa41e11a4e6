"""The admissible gains 0 <= k1 < b, k2 = 0, k3 >= 0, finite: clear errors otherwise."""

import math

import pytest

from colpitts_core.gains import PAPER_GAINS, Gains, InvalidGainsError, check_gains


@pytest.mark.parametrize(("k1", "k3"), [(0.0, 0.0), (0.7999999, 10.0), (1e-7, 2.4982), (0, 3)])
def test_admissible_gains_are_accepted_as_floats(k1, k3):
    gains = Gains(k1=k1, k3=k3)
    assert (gains.k1, gains.k2, gains.k3) == (float(k1), 0.0, float(k3))
    assert all(isinstance(v, float) for v in (gains.k1, gains.k2, gains.k3))


def test_the_paper_gains_are_table_1_experiment_2():
    # The one place the tests write the paper's figures; every other test takes PAPER_GAINS.
    assert (PAPER_GAINS.k1, PAPER_GAINS.k2, PAPER_GAINS.k3, PAPER_GAINS.b) == (1.4077e-07, 0.0, 2.4982, 0.8)


@pytest.mark.parametrize(
    ("k1", "k2", "k3", "words"),
    [
        (0.8, 0.0, 1.0, ["k1", "0.8", "b = 0.8"]),
        (-1e-9, 0.0, 1.0, ["k1", "-1e-09", "0 <= k1"]),
        (0.1, 0.5, 1.0, ["k2", "0.5", "k2 = 0"]),
        (0.1, 0.0, -0.1, ["k3", "-0.1", "k3 >= 0"]),
        (math.nan, 0.0, 1.0, ["k1", "nan", "finite"]),
        (0.1, 0.0, math.inf, ["k3", "inf", "finite"]),
        (True, 0.0, 1.0, ["k1", "True", "real number"]),
        (0.1, 0.0, "2", ["k3", "'2'", "real number"]),
    ],
)
def test_inadmissible_gains_name_the_gain_the_value_and_the_bound(k1, k2, k3, words):
    with pytest.raises(InvalidGainsError) as error:
        check_gains(k1, k2, k3, b=0.8)
    for word in words:
        assert word in str(error.value)


def test_the_bound_on_k1_follows_b():
    assert Gains(k1=0.9, k3=1.0, b=1.0).k1 == 0.9
    with pytest.raises(InvalidGainsError, match=r"b = 0\.5"):
        Gains(k1=0.6, k3=1.0, b=0.5)
