"""Loop conditions (delay, slave mismatch, measurement noise): semantics, reference = batch, noise, delay margin."""

import dataclasses

import numpy as np
import pytest

from colpitts_core.batch import BatchEvaluator, ConditionsEvaluator, evaluate_conditions
from colpitts_core.conditions import (
    IDEAL,
    NOISE_BLOCK,
    Conditions,
    InvalidConditionsError,
    measurement_noise,
    with_mismatch,
)
from colpitts_core.control import control_input
from colpitts_core.cost import tss
from colpitts_core.gains import Gains
from colpitts_core.margin import delay_margin
from colpitts_core.model import PAPER_PARAMS, ColpittsParams
from colpitts_core.scenario import InvalidScenarioError, Scenario
from colpitts_core.simulate import simulate
from colpitts_core.stepper import rk4_step

GAINS = np.array([[0.0, 2.4982], [0.25, 0.5], [0.6, 7.0]])
MISMATCH = with_mismatch(PAPER_PARAMS, (0.05, -0.03, 0.02, 0.1, -0.04))
CONDITIONS = {
    "delay 1": Conditions(delay_steps=1),
    "delay 2": Conditions(delay_steps=2),
    "delay 5": Conditions(delay_steps=5),
    "mismatch": Conditions(slave_params=MISMATCH),
    "noise": Conditions(noise_std=0.02, noise_seed=11),
    "all": Conditions(delay_steps=3, slave_params=MISMATCH, noise_std=0.02, noise_seed=5),
}


def short(conditions: Conditions = IDEAL, **kwargs) -> Scenario:
    # 1,250 steps, which cross a noise block boundary; with enable_at > 0 the controller starts mid-block.
    return Scenario(dt=2e-3, t_final=2.5, conditions=conditions, **kwargs)


@pytest.mark.parametrize("enable_at", [0.0, 0.5])
@pytest.mark.parametrize("name", list(CONDITIONS))
def test_batch_matches_reference_path_under_each_condition(name, enable_at):
    scenario = short(CONDITIONS[name], enable_at=enable_at)
    batch = BatchEvaluator(scenario)(GAINS)
    reference = np.array([simulate(scenario, Gains(k1=k1, k3=k3)).tss for k1, k3 in GAINS])
    np.testing.assert_allclose(batch, reference, rtol=1e-12, atol=0.0)
    ideal = BatchEvaluator(short(enable_at=enable_at))(GAINS)
    assert np.all(batch != ideal)  # the condition is felt


def test_neutral_conditions_are_the_ideal_arithmetic_bit_for_bit():
    # Not ``is_ideal`` (an explicit slave parameter set, a seed without noise), yet the same loop as the ideal one.
    neutral = Conditions(slave_params=ColpittsParams(), noise_seed=9)
    assert not neutral.is_ideal and Conditions().is_ideal
    for enable_at in (0.0, 0.5):
        ideal, same = short(enable_at=enable_at), short(neutral, enable_at=enable_at)
        np.testing.assert_array_equal(BatchEvaluator(same)(GAINS), BatchEvaluator(ideal)(GAINS))
        one, two = simulate(ideal, Gains(k1=0.1, k3=2.0)), simulate(same, Gains(k1=0.1, k3=2.0))
        np.testing.assert_array_equal(one.slave, two.slave)
        np.testing.assert_array_equal(one.u, two.u)


def test_delay_mismatch_and_noise_semantics_by_hand():
    d, k_on, k1, k3 = 3, 10, 0.1, 2.0
    conditions = Conditions(delay_steps=d, slave_params=MISMATCH, noise_std=0.05, noise_seed=4)
    scenario = Scenario(dt=0.01, t_final=0.5, enable_at=0.1, conditions=conditions)
    run = simulate(scenario, Gains(k1=k1, k3=k3))
    noise = measurement_noise(seed=4, std=0.05, first_step=0, n_steps=50)
    params = PAPER_PARAMS.as_tuple()
    assert np.all(run.u[: k_on + d] == 0.0) and run.u[k_on + d] != 0.0
    for k in range(50):
        j = k - d  # the step whose measurements reach the slave at step k
        measured = (*(run.master[j] + noise[j, :3]), *(run.slave[j] + noise[j, 3:]))
        expected = control_input(*measured, k1, k3, params) if j >= k_on else 0.0
        assert run.u[k] == expected, k
        np.testing.assert_array_equal(run.slave[k + 1], rk4_step(*run.slave[k], expected, 0.01, MISMATCH.as_tuple()))
        np.testing.assert_array_equal(run.master[k + 1], rk4_step(*run.master[k], 0.0, 0.01, params))
    # TSS from k_on, on the true states; the batch path agrees.
    assert run.tss == tss(run.master, run.slave, dt=0.01, start_step=k_on)
    assert BatchEvaluator(scenario)(np.array([[k1, k3]]))[0] == pytest.approx(run.tss, rel=1e-12)


def test_noise_is_deterministic_from_its_seed():
    gains = Gains(k1=0.0, k3=2.5)
    scenario = short(Conditions(noise_std=0.01, noise_seed=3))
    reseeded = short(Conditions(noise_std=0.01, noise_seed=4))
    np.testing.assert_array_equal(BatchEvaluator(scenario)(GAINS), BatchEvaluator(scenario)(GAINS))
    np.testing.assert_array_equal(simulate(scenario, gains).slave, simulate(scenario, gains).slave)
    assert np.all(BatchEvaluator(scenario)(GAINS) != BatchEvaluator(reseeded)(GAINS))


def test_noise_windows_are_slices_of_one_counter_based_sequence():
    whole = measurement_noise(seed=7, std=0.5, first_step=1000, n_steps=3 * NOISE_BLOCK)
    assert whole.shape == (3 * NOISE_BLOCK, 6)
    for first, n in [(1000, 1), (1500, 700), (2047, 2), (2048, NOISE_BLOCK), (1001, 3 * NOISE_BLOCK - 1)]:
        window = measurement_noise(seed=7, std=0.5, first_step=first, n_steps=n)
        np.testing.assert_array_equal(window, whole[first - 1000 : first - 1000 + n])
    block = np.random.default_rng(np.random.SeedSequence([7, 2])).standard_normal((NOISE_BLOCK, 6))
    np.testing.assert_array_equal(whole[2048 - 1000 : 3072 - 1000], 0.5 * block)
    assert measurement_noise(seed=7, std=0.5, first_step=5, n_steps=0).shape == (0, 6)
    other = measurement_noise(seed=8, std=0.5, first_step=1000, n_steps=3 * NOISE_BLOCK)
    assert not np.any(other == whole)
    assert abs(np.std(whole) - 0.5) < 0.02 and abs(np.mean(whole)) < 0.02


def test_one_call_over_several_scenarios_equals_separate_calls():
    # Different conditions, initial states and master parameters (shared and distinct masters and noises).
    scenarios = [short(c, enable_at=0.5) for c in CONDITIONS.values()]
    scenarios += [
        short(CONDITIONS["noise"], enable_at=0.5, slave_x0=(1.0, 2.0, 3.0)),
        short(enable_at=0.5, params=ColpittsParams(a=28.0), master_x0=(9.0, 0.5, 8.0)),
    ]
    evaluator = ConditionsEvaluator(scenarios)
    together = evaluator(GAINS)
    assert together.shape == (len(GAINS), len(scenarios)) and evaluator.nfev == len(GAINS) * len(scenarios)
    for c, scenario in enumerate(scenarios):
        np.testing.assert_array_equal(together[:, c], BatchEvaluator(scenario)(GAINS))
    np.testing.assert_array_equal(evaluate_conditions(GAINS[1:2], scenarios), together[1:2])
    with pytest.raises(InvalidScenarioError, match="scenario 1 has"):
        ConditionsEvaluator([short(), short(enable_at=0.5)])


def test_delay_margin_is_the_last_delay_before_the_first_failure():
    scenario = Scenario(dt=0.005, t_final=20.0)
    gains = Gains(k1=0.0, k3=10.0)
    margin = delay_margin(gains, scenario, max_delay_steps=40)
    assert margin.delay_steps is not None and 0 < margin.delay_steps < 40, margin.synchronised
    assert np.all(margin.synchronised[: margin.delay_steps + 1]) and not margin.synchronised[margin.delay_steps + 1]
    assert margin.delay_ms == margin.delay_steps * 5.0 and not margin.at_search_limit
    # Each delay evaluated on its own gives the same figures.
    for d in (0, margin.delay_steps, margin.delay_steps + 1):
        alone = ConditionsEvaluator([dataclasses.replace(scenario, conditions=Conditions(delay_steps=d))])
        tss_d, rms_d = alone.tss_and_final_rms(np.array([[0.0, 10.0]]), window_steps=200)
        assert (tss_d[0, 0], rms_d[0, 0]) == (margin.tss[d], margin.final_rms[d])
        assert margin.synchronised[d] == (np.isfinite(tss_d[0, 0]) and rms_d[0, 0] <= margin.threshold)
    assert delay_margin(gains, scenario, max_delay_steps=3).at_search_limit
    # A threshold the loop never meets: no margin at all, even without delay.
    assert delay_margin(gains, scenario, max_delay_steps=3, threshold=1e-30).delay_steps is None


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"delay_steps": -1}, ["delay_steps", ">= 0", "-1"]),
        ({"delay_steps": 1.5}, ["delay_steps", "integer", "1.5"]),
        ({"delay_steps": True}, ["delay_steps", "integer"]),
        ({"noise_std": -0.1}, ["noise_std", ">= 0", "-0.1"]),
        ({"noise_std": float("nan")}, ["noise_std", "finite"]),
        ({"noise_seed": -2}, ["noise_seed", ">= 0"]),
        ({"slave_params": ColpittsParams(d=-0.08)}, ["slave parameter d", "> 0", "-0.08"]),
        ({"slave_params": (30.0, 0.8, 20.0, 0.08, 10.0)}, ["slave_params", "ColpittsParams"]),
    ],
)
def test_bad_conditions_are_refused_naming_value_and_bound(kwargs, words):
    with pytest.raises(InvalidConditionsError) as error:
        Conditions(**kwargs)
    assert all(word in str(error.value) for word in words), str(error.value)


def test_a_delay_longer_than_the_run_is_refused_and_from_steps_keeps_conditions():
    with pytest.raises(InvalidScenarioError, match=r"delay_steps = 1000 must be < n_steps = 1000"):
        Scenario(dt=1e-3, t_final=1.0, conditions=Conditions(delay_steps=1000))
    scenario = Scenario.from_steps(dt=1e-3, n_steps=100, enable_step=10, conditions=Conditions(delay_steps=99))
    assert scenario.conditions.delay_steps == 99 and scenario.slave_params == PAPER_PARAMS
    with pytest.raises(InvalidConditionsError, match="5 relative deviations"):
        with_mismatch(PAPER_PARAMS, (0.1,))
    assert with_mismatch(PAPER_PARAMS, (0.1, 0.0, 0.0, 0.0, -0.5)) == ColpittsParams(a=33.0, e=5.0)
