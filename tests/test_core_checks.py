"""The integer rule of colpitts_core.checks, and the settings that use it."""

import numpy as np
import pytest

from colpitts_core.batch import ConditionsEvaluator
from colpitts_core.checks import integer
from colpitts_core.conditions import Conditions
from colpitts_core.gains import Gains
from colpitts_core.margin import delay_margin
from colpitts_core.optimize import PSOConfig
from colpitts_core.scenario import Scenario

SHORT = Scenario(dt=0.01, t_final=0.5)


@pytest.mark.parametrize("value", [7, np.int64(7), np.int32(7), np.uint8(7)])
def test_python_and_numpy_integers_pass_as_a_python_int(value):
    number = integer("n", value, minimum=0)
    assert type(number) is int and number == 7


@pytest.mark.parametrize("value", [True, False, np.bool_(True), 2.0, np.float64(2.0), "2", None])
def test_bools_floats_and_others_are_refused_naming_the_value_and_its_type(value):
    with pytest.raises(ValueError) as error:
        integer("n", value, minimum=0)
    assert str(error.value) == f"n must be an integer, got {value!r} ({type(value).__name__})"


def test_bounds_are_inclusive_and_named():
    assert integer("n", 0, minimum=0) == 0
    assert integer("n", 4, minimum=1, maximum=4) == 4
    with pytest.raises(ValueError, match=r"^n must be >= 0, got -1$"):
        integer("n", np.int64(-1), minimum=0)
    with pytest.raises(ValueError, match=r"^n must lie in \[1, 4\], got 5$"):
        integer("n", 5, minimum=1, maximum=4)
    with pytest.raises(ValueError, match=r"^n must lie in \[1, 4\], got 0$"):
        integer("n", 0, minimum=1, maximum=4)


def test_the_error_type_is_the_callers():
    class SettingError(ValueError):
        pass

    with pytest.raises(SettingError):
        integer("n", 1.5, SettingError, minimum=0)


SETTINGS = {
    "Conditions.delay_steps": lambda value: Conditions(delay_steps=value),
    "PSOConfig.population": lambda value: PSOConfig(population=value),
    "delay_margin max_delay_steps": lambda value: delay_margin(Gains(k1=0.1, k3=2.0), SHORT, max_delay_steps=value),
    "tss_and_final_rms window_steps": lambda value: ConditionsEvaluator([SHORT]).tss_and_final_rms(
        np.array([[0.1, 2.0]]), window_steps=value
    ),
}


@pytest.mark.parametrize("setting", SETTINGS)
def test_every_integer_setting_follows_the_one_rule(setting):
    SETTINGS[setting](np.int64(3))
    for value in (True, 3.0):
        with pytest.raises(ValueError, match="must be an integer"):
            SETTINGS[setting](value)


def test_settings_keep_a_numpy_integer_as_a_python_int():
    assert type(Conditions(delay_steps=np.int64(3)).delay_steps) is int
    assert type(PSOConfig(population=np.int64(3)).population) is int
