"""The sampled-data scheme, the scenario and the TSS definition (eq. 14)."""

import numpy as np
import pytest

from colpitts_core.control import control_input
from colpitts_core.cost import squared_error_norms, tss
from colpitts_core.gains import Gains
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import InvalidScenarioError, Scenario
from colpitts_core.simulate import simulate
from colpitts_core.stepper import rk4_step


def test_paper_scenario_defaults():
    scenario = Scenario()
    assert (scenario.dt, scenario.t_final, scenario.n_steps, scenario.enable_step) == (1e-3, 70.0, 70000, 0)
    assert scenario.master_x0 == (10.45, 0.718, 8.89) and scenario.slave_x0 == (8.0, 2.0, 3.0)
    assert Scenario(enable_at=20.0).enable_step == 20000


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"t_final": -1.0}, "t_final"),
        ({"dt": 0.003, "t_final": 1.0}, "whole number of steps"),
        ({"enable_at": 80.0}, "enable_at"),
        ({"enable_at": 0.0005}, "enable_at"),
        ({"slave_x0": (1.0, 2.0)}, "slave_x0"),
    ],
)
def test_invalid_scenarios_are_rejected_with_the_setting_named(kwargs, word):
    with pytest.raises(InvalidScenarioError, match=word):
        Scenario(**kwargs)


def test_scheme_holds_u_over_the_step_and_is_off_before_the_enable_step():
    scenario = Scenario(dt=0.01, t_final=0.5, enable_at=0.2)
    run = simulate(scenario, Gains(k1=0.1, k3=2.0))
    params = PAPER_PARAMS.as_tuple()
    assert run.master.shape == run.slave.shape == (51, 3) and run.u.shape == (50,)
    assert np.all(run.u[:20] == 0.0) and np.all(run.u[20:] != 0.0)
    for k in (0, 19, 20, 35):
        u = control_input(*run.master[k], *run.slave[k], 0.1, 2.0, params) if k >= 20 else 0.0
        assert run.u[k] == u
        np.testing.assert_array_equal(run.slave[k + 1], rk4_step(*run.slave[k], u, 0.01, params))
        np.testing.assert_array_equal(run.master[k + 1], rk4_step(*run.master[k], 0.0, 0.01, params))


def test_master_does_not_depend_on_the_gains():
    scenario = Scenario(dt=0.01, t_final=2.0)
    one, two = simulate(scenario, Gains(k1=0.0, k3=1.0)), simulate(scenario, Gains(k1=0.5, k3=9.0))
    np.testing.assert_array_equal(one.master, two.master)
    assert not np.array_equal(one.slave, two.slave)


def test_tss_is_the_trapezoid_rule_from_the_first_active_step():
    rng = np.random.default_rng(3)
    master, slave = rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    q = np.sum((master - slave) ** 2, axis=1)
    np.testing.assert_allclose(squared_error_norms(master, slave), q)
    by_hand = sum(0.1 / 2 * (q[k] + q[k + 1]) for k in range(2, 5))
    assert tss(master, slave, dt=0.1, start_step=2) == pytest.approx(by_hand, rel=1e-14)


def test_tss_of_a_constant_error_is_its_norm_squared_times_the_duration():
    master = np.tile([1.0, 2.0, 2.0], (11, 1))
    assert tss(master, np.zeros_like(master), dt=0.5, start_step=4) == pytest.approx(9.0 * 3.0)


def test_controller_synchronises_the_slave():
    run = simulate(Scenario(dt=0.002, t_final=30.0, enable_at=10.0), Gains(k1=0.0, k3=2.5))
    error = np.linalg.norm(run.error, axis=1)
    assert error[4000] > 0.1  # t = 8 s: still unsynchronised
    assert error[-1] < 1e-3
