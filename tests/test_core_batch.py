"""The batch evaluator agrees with the per-candidate reference path (and with solve_ivp)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from colpitts_core.batch import BatchEvaluator, evaluate_tss
from colpitts_core.gains import Gains, InvalidGainsError
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from baselines import solve_ivp_tss

GAINS = np.array([[0.0, 2.4982], [1.4077e-07, 2.4982], [0.25, 0.0], [0.79, 10.0], [0.5, 4.0]])


@pytest.mark.parametrize("enable_at", [0.0, 20.0])
def test_batch_matches_reference_path_to_1e_12(enable_at):
    scenario = Scenario(t_final=70.0 if enable_at else 30.0, enable_at=enable_at)
    batch = BatchEvaluator(scenario)(GAINS)
    assert batch.shape == (len(GAINS),)
    for row, value in zip(GAINS, batch):
        reference = simulate(scenario, Gains(k1=row[0], k3=row[1])).tss
        assert value == pytest.approx(reference, rel=1e-12)


def test_batch_result_does_not_depend_on_population_order_or_size():
    scenario = Scenario(t_final=10.0)
    evaluator = BatchEvaluator(scenario)
    rng = np.random.default_rng(4)
    population = np.column_stack([rng.uniform(0, 0.79, 37), rng.uniform(0, 10, 37)])
    whole = evaluator(population)
    order = rng.permutation(37)
    np.testing.assert_array_equal(evaluator(population[order]), whole[order])
    np.testing.assert_array_equal(evaluator(population[5:6]), whole[5:6])
    assert evaluator.nfev == 37 + 37 + 1


def test_batch_agrees_with_solve_ivp_per_candidate_path():
    scenario = Scenario(t_final=1.0)
    batch = evaluate_tss(GAINS[[0, 3]], scenario)
    for row, value in zip(GAINS[[0, 3]], batch):
        assert value == pytest.approx(solve_ivp_tss(row[0], row[1], scenario), rel=1e-7)


@pytest.mark.parametrize(
    ("population", "words"),
    [
        (np.array([[0.8, 1.0]]), ["k1", "0.8", "candidate 0"]),
        (np.array([[0.1, 1.0], [0.1, -1.0]]), ["k3", "-1.0", "candidate 1"]),
        (np.array([[np.nan, 1.0]]), ["k1", "finite"]),
        (np.array([0.1, 1.0]), ["shape (S, 2)"]),
    ],
)
def test_bad_populations_are_rejected_with_the_candidate_named(population, words):
    with pytest.raises(InvalidGainsError) as error:
        evaluate_tss(population, Scenario(t_final=1.0))
    for word in words:
        assert word in str(error.value)
