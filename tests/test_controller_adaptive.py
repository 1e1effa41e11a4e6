"""The controller node under the adaptive law, in this process: fed the states of an offline run step by step, it
publishes that run's inputs and estimates bit for bit (a transport delay, a mismatched slave and measurement noise
included); with a zero adaptation gain it is the paper's law bit for bit; its live adaptation gain takes effect
at the next step and a bad one is refused in one line, as a bad k1 or k3 is."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from in_process import spin_until
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import SetBool

from backstepping_controller.controller_node import ControllerNode
from colpitts_core.adaptive import PAPER_LAW, adaptive_law
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.gains import PAPER_GAINS
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import Trajectory, simulate
from colpitts_graph.cdr import CONTROL_INPUT, OSCILLATOR_STATE, PARAMETER_ESTIMATES
from colpitts_graph.node_support import stamp
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import CONTROL_TOPIC, ESTIMATES_TOPIC, RING_QOS
from colpitts_msgs.msg import ControlInput, ParameterEstimates

pytestmark = pytest.mark.ros

CONDITIONS = Conditions(
    delay_steps=2, slave_params=with_mismatch(PAPER_PARAMS, (0.1, 0.02, -0.03, 0.05, 0.0)), noise_std=0.01, noise_seed=3
)
ENCODE_MASTER, ENCODE_SLAVE = OSCILLATOR_STATE.encoder("master"), OSCILLATOR_STATE.encoder("slave")


def _scenario(law, conditions=CONDITIONS) -> Scenario:
    return Scenario(dt=0.01, t_final=3.0, enable_at=0.5, conditions=conditions, law=law)


def _parameters(scenario: Scenario, law_name: str, gain: float | None) -> list[str]:
    values = {
        "rate_hz": 1.0 / scenario.dt,
        "enable_step": scenario.enable_step,
        "delay_steps": scenario.conditions.delay_steps,
        "noise_std": scenario.conditions.noise_std,
        "noise_seed": scenario.conditions.noise_seed,
        "law": law_name,
        "estimates_min_subscribers": 1 if law_name == "adaptive" else 0,
    }
    if gain is not None:
        values["adaptation_gain"] = gain
    return ["--ros-args", *(a for name, value in values.items() for a in ("-p", f"{name}:={value}"))]


def _run_controller(
    trajectory: Trajectory, law_name: str, gain: float | None = None, *, change_gain: tuple[int, float] | None = None
) -> tuple[np.ndarray, dict[int, tuple]]:
    """The controller node fed ``trajectory``'s states, as the ring gives them (M_j, S_j once U_{j-1} is out):
    the U_k it published in step order, and its estimates messages by step. ``change_gain`` (j, gamma): the
    adaptation gain set to gamma through the parameter interface before step j is measured."""
    scenario = trajectory.scenario
    n, d = scenario.n_steps, scenario.conditions.delay_steps
    rclpy.init(args=_parameters(scenario, law_name, gain))
    controller, reader = ControllerNode(), Node("adaptive_test_reader")
    inputs: dict[int, float] = {}
    estimates: dict[int, tuple] = {}

    def on_input(data: bytes) -> None:
        step, _, u, *_ = CONTROL_INPUT.decode_fields(data)
        inputs[step] = u

    def on_estimates(data: bytes) -> None:
        step, _, *values = PARAMETER_ESTIMATES.decode_fields(data)
        estimates[step] = tuple(values)

    reader.create_subscription(ControlInput, CONTROL_TOPIC, on_input, RING_QOS, raw=True)
    reader.create_subscription(ParameterEstimates, ESTIMATES_TOPIC, on_estimates, RING_QOS, raw=True)
    spinner = Spinner([controller, reader])
    try:
        assert controller.on_enable(SetBool.Request(data=True), SetBool.Response()).success
        for j in range(n - d):
            if change_gain is not None and j == change_gain[0]:
                [result] = controller.set_parameters([Parameter("adaptation_gain", value=change_gain[1])])
                assert result.successful, result.reason
            t = j * scenario.dt
            controller.on_master_state(ENCODE_MASTER(*stamp(t), j, t, *trajectory.master[j]))
            controller.on_slave_state(ENCODE_SLAVE(*stamp(t), j, t, *trajectory.slave[j]))
            if j == 0:  # U_0 .. U_d wait for the reader's subscriptions to match: the controller retries
                spin_until(spinner, lambda: d in inputs)
        spin_until(spinner, lambda: len(inputs) == n and (law_name == "paper" or len(estimates) == n))
    finally:
        spinner.close()
        controller.destroy_node()
        reader.destroy_node()
        rclpy.try_shutdown()
    return np.array([inputs[k] for k in range(n)]), estimates


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return np.asarray(a, dtype=np.float64).tobytes() == np.asarray(b, dtype=np.float64).tobytes()


def test_the_node_publishes_the_offline_inputs_and_estimates_bit_for_bit():
    offline = simulate(_scenario(adaptive_law(5.0)), PAPER_GAINS)
    u, estimates = _run_controller(offline, "adaptive", 5.0)
    assert _same_bits(u, offline.u)
    published = np.array([estimates[k][:4] for k in range(offline.scenario.n_steps)])
    assert _same_bits(published, offline.estimates)
    assert {estimates[k][4] for k in estimates} == {5.0}
    assert not np.array_equal(published[-1], PAPER_PARAMS.as_tuple()[:4])  # they moved


def test_zero_adaptation_gain_is_the_papers_law_bit_for_bit():
    offline = simulate(_scenario(PAPER_LAW), PAPER_GAINS)
    paper, _ = _run_controller(offline, "paper")
    adaptive, estimates = _run_controller(offline, "adaptive", 0.0)
    assert _same_bits(paper, offline.u) and _same_bits(adaptive, offline.u)
    assert {estimates[k][:4] for k in estimates} == {PAPER_PARAMS.as_tuple()[:4]}


def test_a_live_adaptation_gain_takes_effect_at_the_next_step():
    offline = simulate(_scenario(adaptive_law(5.0), Conditions()), PAPER_GAINS)
    _, estimates = _run_controller(offline, "adaptive", 5.0, change_gain=(120, 2.0))
    # Set before step 120 was measured: U_120 (d = 0) and after were computed with it.
    assert [estimates[k][4] for k in (119, 120, 299)] == [5.0, 2.0, 2.0]


@pytest.mark.parametrize(
    ("law", "value", "reason"),
    [
        ("adaptive", -1.0, "Parameter adaptation_gain out of range"),
        ("adaptive", math.nan, "Parameter adaptation_gain out of range"),
        ("adaptive", math.inf, "Parameter adaptation_gain out of range"),
        ("adaptive", "abc", "Wrong parameter type"),
        ("paper", 2.0, "the paper's law adapts nothing: adaptation gain must be 0, got 2.0"),
    ],
)
def test_a_bad_adaptation_gain_is_refused_in_one_line_and_the_law_keeps_its_own(law, value, reason):
    rclpy.init(args=["--ros-args", "-p", f"law:={law}"])
    try:
        controller = ControllerNode()
        try:
            [result] = controller.set_parameters([Parameter("adaptation_gain", value=value)])
            assert not result.successful and reason in result.reason and "\n" not in result.reason
            expected = 5.0 if law == "adaptive" else 0.0
            assert controller.get_parameter("adaptation_gain").value == expected
            [result] = controller.set_parameters([Parameter("law", value="paper")])
            assert not result.successful and result.reason == "Trying to set a read-only parameter: law."
        finally:
            controller.destroy_node()
    finally:
        rclpy.try_shutdown()
