"""The robust objective: mean/worst of separate evaluations, one batch call per objective call, robust vs nominal
tuning, determinism, the condition set and bad input."""

import dataclasses
import json

import numpy as np
import pytest

from colpitts_core.batch import BatchEvaluator, ConditionsEvaluator
from colpitts_core.conditions import with_mismatch
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.optimize import PSOConfig, SSOConfig, gain_bounds, particle_swarm, shark_smell
from colpitts_core.robust import ConditionSet, RobustObjective, unit_deviations
from colpitts_core.scenario import InvalidScenarioError, Scenario
from sso_tuner.tuning import TuningSetup, result_record, tune

BASE = Scenario(dt=2e-3, t_final=3.0)
SET = ConditionSet(delays=(0, 1), mismatch=0.05, samples=2, seed=1)
# The third candidate is finite without delay and diverges with a delay of one step.
GAINS = np.array([[0.0, 2.5], [0.4, 7.0], [0.0, 900.0]])
BOUNDS = gain_bounds(b=PAPER_PARAMS.b)


def test_the_set_is_every_delay_with_every_slave_sample():
    scenarios = SET.scenarios(BASE)
    deviations = 0.05 * unit_deviations(samples=2, seed=1)
    slaves = [with_mismatch(PAPER_PARAMS, tuple(row)) for row in deviations]
    assert [(s.conditions.delay_steps, s.conditions.slave_params) for s in scenarios] == [
        (d, slave) for d in (0, 1) for slave in slaves
    ]
    assert SET.size == len(scenarios) == 4 and np.all(np.abs(deviations) <= 0.05)
    assert all(dataclasses.replace(s, conditions=BASE.conditions) == BASE for s in scenarios)
    # One axis alone keeps the base scenario's other condition.
    mismatched = dataclasses.replace(BASE, conditions=dataclasses.replace(BASE.conditions, slave_params=slaves[0]))
    delays_only = ConditionSet(delays=(2, 5)).scenarios(mismatched)
    assert [(s.conditions.delay_steps, s.conditions.slave_params) for s in delays_only] == [(2, slaves[0])] * 1 + [
        (5, slaves[0])
    ]
    assert SET.record() == {
        "delays_steps": [0, 1],
        "mismatch_tolerance": 0.05,
        "mismatch_samples": 2,
        "mismatch_seed": 1,
        "count": 4,
    }


@pytest.mark.parametrize("reduce", ["mean", "worst"])
def test_robust_objective_is_the_mean_or_worst_of_separate_evaluations(reduce):
    scenarios = SET.scenarios(BASE)
    objective = RobustObjective(scenarios, reduce=reduce)
    separate = np.column_stack([BatchEvaluator(s)(GAINS) for s in scenarios])
    values = objective(GAINS)
    assert values.shape == (3,) and objective.nfev == 3 and objective.evaluator.nfev == 3 * 4
    expected = separate[:2].mean(axis=1) if reduce == "mean" else separate[:2].max(axis=1)
    np.testing.assert_allclose(values[:2], expected, rtol=1e-15, atol=0.0)
    assert values[0] != values[1] and np.all(separate[:2] > 0.0)
    # Diverging under one condition is infeasible for the whole set.
    assert np.isfinite(separate[2, 0]) and not np.all(np.isfinite(separate[2])) and values[2] == np.inf
    np.testing.assert_array_equal(objective.per_condition(GAINS[:2]), separate[:2])


@pytest.mark.parametrize(
    ("solver", "config", "calls"),
    [(shark_smell, SSOConfig(population=6, iterations=3), 1 + 2 * 3), (particle_swarm, PSOConfig(6, 3), 1 + 3)],
)
def test_one_batch_call_per_objective_call_whatever_the_number_of_conditions(monkeypatch, solver, config, calls):
    counted = []
    original = ConditionsEvaluator.__call__

    def counting(self, gains):
        counted.append(gains.shape[0])
        return original(self, gains)

    monkeypatch.setattr(ConditionsEvaluator, "__call__", counting)
    objective = RobustObjective(SET.scenarios(BASE))
    result = solver(objective, BOUNDS, config=config, rng=3)
    # SSO: the initial sharks, then per stage one call for all gradient probes and one for all moves.
    assert len(counted) == calls and sum(counted) == result.nfev == objective.nfev
    assert objective.evaluator.nfev == result.nfev * SET.size


def test_robust_tuning_beats_nominal_tuning_on_the_robust_objective_and_not_the_other_way_round():
    nominal = TuningSetup(seed=4, population=6, iterations=3, scenario=BASE)
    robust = dataclasses.replace(nominal, conditions=ConditionSet(mismatch=0.05, samples=2, seed=1))
    gains = {name: tune(setup).x for name, setup in (("nominal", nominal), ("robust", robust))}
    population = np.array([gains["nominal"], gains["robust"]])
    on_robust = robust.objective()(population)
    on_nominal = nominal.objective()(population)
    assert on_robust[1] < 0.8 * on_robust[0], on_robust  # robust gains clearly better over the set
    assert on_nominal[0] < on_nominal[1], on_nominal  # and not better in the ideal loop the nominal run tuned for


def test_robust_tuning_is_deterministic_from_its_seed_and_its_record_states_the_objective():
    setup = TuningSetup(seed=2, population=5, iterations=2, scenario=BASE, conditions=SET, reduce="worst")
    first, second = (result_record(setup, tune(setup)) for _ in range(2))
    first.pop("wall_s"), second.pop("wall_s")
    assert first == second
    assert first["objective"] == "worst tss" and first["robust"]["reduce"] == "worst"
    per_condition = first["robust"]["tss_per_condition"]
    assert len(per_condition) == 4 and first["tss"] == max(per_condition)
    assert [c["delay_steps"] for c in first["robust"]["conditions"]] == [0, 0, 1, 1]
    assert first["conditions"]["slave_params"] is None  # the base scenario's own conditions
    other = result_record(dataclasses.replace(setup, seed=3), tune(dataclasses.replace(setup, seed=3)))
    assert other["history"] != first["history"]  # another seed, other sharks (the optimum is a corner for both)


def test_tune_refuses_an_evaluator_of_another_objective():
    setup = TuningSetup(population=4, iterations=1, scenario=BASE, conditions=SET)
    with pytest.raises(ValueError, match="another objective"):
        tune(setup, evaluator=BatchEvaluator(BASE))
    with pytest.raises(ValueError, match="another objective"):
        tune(setup, evaluator=RobustObjective(SET.scenarios(BASE), reduce="worst"))
    assert tune(setup, evaluator=RobustObjective(SET.scenarios(BASE))).nfev == 4 * (1 + 8)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"delays": (-1,)}, ["delay", ">= 0"]),
        ({"delays": (1, 1)}, ["distinct"]),
        ({"delays": (0.5,)}, ["integer"]),
        ({"mismatch": 0.05}, ["samples >= 1"]),
        ({"samples": 3, "delays": (0,)}, ["tolerance > 0"]),
        ({"mismatch": 1.0, "samples": 2}, ["[0, 1)"]),
        ({"mismatch": float("nan"), "samples": 2}, ["finite"]),
        ({}, ["needs delays"]),
        ({"delays": (0,), "seed": -1}, ["seed", ">= 0"]),
    ],
)
def test_bad_condition_sets_are_refused_naming_the_setting(kwargs, words):
    with pytest.raises(ValueError) as error:
        ConditionSet(**kwargs)
    assert all(word in str(error.value) for word in words), str(error.value)


def test_bad_objectives_and_setups_are_refused():
    with pytest.raises(ValueError, match="reduce must be one of mean, worst"):
        RobustObjective(SET.scenarios(BASE), reduce="median")
    with pytest.raises(ValueError, match="at least one scenario"):
        RobustObjective(())
    with pytest.raises(ValueError, match="needs a set of conditions"):
        TuningSetup(scenario=BASE, reduce="worst")
    with pytest.raises(InvalidScenarioError, match="longer than the run"):
        TuningSetup(scenario=BASE, conditions=ConditionSet(delays=(0, 1500)))


def test_numpy_integer_settings_are_kept_as_python_ints_so_the_record_is_json():
    setup = TuningSetup(seed=np.int64(4), population=np.int32(4), iterations=np.uint8(1), scenario=BASE)
    assert type(setup.seed) is int and type(setup.config.population) is int and type(setup.config.iterations) is int
    json.dumps(result_record(setup, tune(setup)))  # np.int64 would not serialise
