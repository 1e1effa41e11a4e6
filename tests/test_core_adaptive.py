"""The adaptive law (issue 20): one kernel with the paper's law, zero gain is the paper's law, the targets that hold.

The targets of the issue are checked on held-out slaves (seed 100 of ``unit_deviations``; the default gain was chosen
on seed 1), over the 70-s run of the issue with t_on = 0, k1 = 0, k3 = 2.5188. The issue's target of a final RMS
<= 1e-6 under a..d mismatch cannot be met by any input on dx/dt (docs/adaptive-law.md): the test of
``rms_error_floor`` shows by how much, and the exact synchronisation is checked where it is possible (a alone).
"""

import dataclasses

import numpy as np
import pytest

from colpitts_core.adaptive import (
    DEFAULT_ADAPTATION_GAIN,
    PAPER_LAW,
    InvalidLawError,
    Law,
    adaptive_law,
    rms_error_floor,
)
from colpitts_core.batch import ConditionsEvaluator
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.gains import Gains
from colpitts_core.model import MASTER_X0, PAPER_PARAMS
from colpitts_core.robust import unit_deviations
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate
from colpitts_core.stepper import rk4_step

GAINS = Gains(k1=0.0, k3=2.5188)
MISMATCH = with_mismatch(PAPER_PARAMS, (0.05, -0.03, 0.02, 0.1, -0.04))
CONDITIONS = {
    "ideal": Conditions(),
    "mismatch": Conditions(slave_params=MISMATCH),
    "delay 3 + mismatch": Conditions(delay_steps=3, slave_params=MISMATCH),
    "all": Conditions(delay_steps=2, slave_params=MISMATCH, noise_std=0.02, noise_seed=5),
}
WINDOW = 1000  # steps: the last second at h = 1 ms


def held_out_slaves(samples: int = 4, tolerance: float = 0.1):
    deviations = tolerance * unit_deviations(samples=samples, seed=100)
    deviations[:, 4] = 0.0  # e's threshold enters F nonlinearly: not handled (docs/adaptive-law.md)
    return [with_mismatch(PAPER_PARAMS, tuple(row)) for row in deviations]


def final_rms_and_tss(law: Law, slaves) -> tuple[np.ndarray, np.ndarray]:
    scenarios = [Scenario(conditions=Conditions(slave_params=s), law=law) for s in slaves]
    tss, rms = ConditionsEvaluator(scenarios).tss_and_final_rms(np.array([[GAINS.k1, GAINS.k3]]), window_steps=WINDOW)
    return tss[0], rms[0]


@pytest.mark.parametrize("enable_at", [0.0, 0.5])
def test_batch_and_reference_path_agree_for_the_adaptive_law(enable_at):
    scenarios = [
        Scenario(dt=2e-3, t_final=3.0, enable_at=enable_at, conditions=c, law=adaptive_law())
        for c in CONDITIONS.values()
    ]
    gains = np.array([[0.0, 2.5188], [0.3, 1.0]])
    batch = ConditionsEvaluator(scenarios)(gains)
    reference = np.array([[simulate(s, Gains(k1=k1, k3=k3)).tss for s in scenarios] for k1, k3 in gains])
    np.testing.assert_allclose(batch, reference, rtol=1e-13, atol=0.0)


@pytest.mark.parametrize("name", CONDITIONS)
def test_zero_adaptation_gain_is_the_papers_law_bit_for_bit(name):
    scenario = Scenario(dt=2e-3, t_final=3.0, enable_at=0.4, conditions=CONDITIONS[name])
    paper = simulate(scenario, GAINS)
    adaptive = simulate(dataclasses.replace(scenario, law=adaptive_law(0.0)), GAINS)
    assert paper.u.tobytes() == adaptive.u.tobytes()
    assert paper.slave.tobytes() == adaptive.slave.tobytes()
    np.testing.assert_array_equal(adaptive.estimates, np.tile(PAPER_PARAMS.as_tuple()[:4], (scenario.n_steps, 1)))
    gains = np.array([[0.0, 2.5188], [0.3, 1.0], [0.79, 10.0]])
    kernel_paper = ConditionsEvaluator([scenario]).tss_and_final_rms(gains, window_steps=100)
    kernel_zero = ConditionsEvaluator([dataclasses.replace(scenario, law=adaptive_law(0.0))]).tss_and_final_rms(
        gains, window_steps=100
    )
    for a, b in zip(kernel_paper, kernel_zero):
        assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize(
    "value",
    [-1.0, float("nan"), float("inf"), "5", True, None],
    ids=["negative", "nan", "inf", "string", "bool", "none"],
)
def test_bad_adaptation_gains_are_rejected_in_one_line(value):
    with pytest.raises(InvalidLawError, match="adaptation gain must be a finite number >= 0") as error:
        adaptive_law(value)
    assert "\n" not in str(error.value)


def test_bad_law_names_and_a_gain_on_the_papers_law_are_rejected():
    with pytest.raises(InvalidLawError, match="law must be one of paper, adaptive"):
        Law(name="robust")
    with pytest.raises(InvalidLawError, match="adapts nothing"):
        Law(name="paper", adaptation_gain=1.0)
    assert Law() == PAPER_LAW and adaptive_law().adaptation_gain == DEFAULT_ADAPTATION_GAIN


def test_a_mismatch_in_a_alone_is_synchronised_exactly_and_the_estimates_converge():
    # a enters the e1 equation, which U reaches: the law cancels it once a^ = a'.
    slaves = [with_mismatch(PAPER_PARAMS, (r, 0.0, 0.0, 0.0, 0.0)) for r in (-0.1, -0.03, 0.07, 0.1)]
    _, paper_rms = final_rms_and_tss(PAPER_LAW, slaves)
    _, adaptive_rms = final_rms_and_tss(adaptive_law(), slaves)
    assert np.all(adaptive_rms <= 1e-6)
    assert np.all(adaptive_rms * 1000.0 <= paper_rms)
    run = simulate(Scenario(t_final=5.0, conditions=Conditions(slave_params=slaves[-1]), law=adaptive_law()), GAINS)
    assert run.estimates[-1, 0] == pytest.approx(slaves[-1].a, rel=1e-6)


def test_the_adaptive_law_lowers_the_tss_for_every_held_out_slave_and_keeps_the_ideal_one():
    slaves = held_out_slaves()
    paper_tss, paper_rms = final_rms_and_tss(PAPER_LAW, [*slaves, PAPER_PARAMS])
    adaptive_tss, adaptive_rms = final_rms_and_tss(adaptive_law(), [*slaves, PAPER_PARAMS])
    assert np.all(adaptive_tss[:-1] < paper_tss[:-1])
    assert np.all(adaptive_rms[:-1] < paper_rms[:-1])
    assert adaptive_tss[-1] == pytest.approx(41.04, rel=0.05)
    assert adaptive_tss[-1] == pytest.approx(paper_tss[-1], rel=0.05)


def test_no_input_reaches_the_issues_floor_target_under_b_c_d_mismatch():
    # The bound holds for any input: both laws stay above it, and it is far above 1e-6 for every held-out slave.
    slaves = held_out_slaves()
    state, master = MASTER_X0, []
    for _ in range(Scenario().n_steps + 1):
        master.append(state)
        state = rk4_step(*state, 0.0, 1e-3, PAPER_PARAMS.as_tuple())
    master = np.array(master[-WINDOW - 1 :])
    floors = np.array([rms_error_floor(master, s, PAPER_PARAMS, dt=1e-3) for s in slaves])
    _, paper_rms = final_rms_and_tss(PAPER_LAW, slaves)
    _, adaptive_rms = final_rms_and_tss(adaptive_law(), slaves)
    assert np.all(floors > 1e-3)
    assert np.all(adaptive_rms >= floors) and np.all(paper_rms >= floors)
    assert rms_error_floor(master, with_mismatch(PAPER_PARAMS, (0.1, 0, 0, 0, 0.05)), PAPER_PARAMS, dt=1e-3) == 0.0
