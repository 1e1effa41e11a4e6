"""The ring nodes' faults, in this process: a non-finite value they are sent is blamed on its source."""

from __future__ import annotations

import math
import re
import time

import pytest
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from std_srvs.srv import Trigger

from backstepping_controller.controller_node import ControllerNode
from colpitts_graph.node_support import NonFiniteError, check_overrides_declared
from colpitts_graph.topics import CONTROL_TOPIC, RING_QOS
from colpitts_msgs.msg import ControlInput, OscillatorState
from colpitts_slave.slave_node import SlaveNode

pytestmark = pytest.mark.ros


@pytest.fixture
def context():
    rclpy.init(args=["--ros-args", "-p", "min_subscribers:=0"])
    yield
    rclpy.shutdown()


def _state(step: int, x: float) -> bytes:
    """A state as the ring's subscriptions hand it over: serialized."""
    msg = OscillatorState()
    msg.step, msg.x, msg.y, msg.z = step, x, 0.0, 0.0
    return serialize_message(msg)


def test_a_non_finite_input_to_the_slave_names_the_topic_and_its_publisher(context):
    slave = SlaveNode()
    feeder = Node("u_feeder")
    feeder.create_publisher(ControlInput, CONTROL_TOPIC, RING_QOS)
    try:
        deadline = time.monotonic() + 30
        while not slave.on_start(Trigger.Request(), Trigger.Response()).success:  # once /controller/u matched
            assert time.monotonic() < deadline
            time.sleep(0.05)
        with pytest.raises(NonFiniteError) as raised:
            slave.on_control(serialize_message(ControlInput(step=0, u=math.nan)))
    finally:
        feeder.destroy_node()
        slave.destroy_node()
    assert str(raised.value).startswith(
        "non-finite control input received on /controller/u from /backstepping_controller at step 0"
    )
    assert raised.value.node_name == "colpitts_slave"


@pytest.mark.parametrize(
    ("master_x", "slave_x", "blamed"),
    [
        (math.nan, 1.0, "non-finite master state received on /master/state from /colpitts_master at step 0"),
        (1.0, math.inf, "non-finite slave state received on /slave/state from /colpitts_slave at step 0"),
    ],
)
def test_a_non_finite_state_to_the_controller_names_its_source(context, master_x, slave_x, blamed):
    controller = ControllerNode()
    try:
        controller.on_master_state(_state(0, master_x))
        with pytest.raises(NonFiniteError, match=re.escape(blamed)):
            controller.on_slave_state(_state(0, slave_x))
    finally:
        controller.destroy_node()


def test_a_parameter_the_node_does_not_have_is_named_not_ignored():
    rclpy.init(args=["--ros-args", "-p", "k4:=1.0", "-p", "k3:=2.0"])
    try:
        controller = ControllerNode()
        try:
            with pytest.raises(ValueError, match=r"^/backstepping_controller has no parameter 'k4' \(its parameters: "):
                check_overrides_declared(controller)
        finally:
            controller.destroy_node()
        rclpy.shutdown()
        rclpy.init(args=["--ros-args", "-p", "k3:=2.0"])
        controller = ControllerNode()
        check_overrides_declared(controller)  # every override declared: nothing to say
        controller.destroy_node()
    finally:
        rclpy.try_shutdown()


@pytest.mark.parametrize(
    ("node_class", "override", "reason"),
    [
        (ControllerNode, "noise_std:=-1.0", "Parameter noise_std out of range Min: 0.0"),
        (ControllerNode, "delay_steps:=-2", "Parameter delay_steps out of range. Min: 0"),
        (ControllerNode, "law:=frob", "invalid law: law must be one of paper, adaptive, got 'frob'"),
        (ControllerNode, "adaptation_gain:=-1.0", "Parameter adaptation_gain out of range Min: 0.0"),
        (ControllerNode, "adaptation_gain:=2.0", "invalid law: the paper's law adapts nothing: adaptation gain"),
        (SlaveNode, "c:=0.0", "slave parameter c must be > 0, got 0.0"),
    ],
)
def test_bad_loop_conditions_are_refused_when_the_node_is_made(node_class, override, reason):
    rclpy.init(args=["--ros-args", "-p", override])
    try:
        with pytest.raises((ValueError, ParameterException), match=re.escape(reason)):
            node_class()
    finally:
        rclpy.shutdown()


def test_the_loop_conditions_cannot_change_during_a_run(context):
    controller, slave = ControllerNode(), SlaveNode()
    try:
        for node, name, value in ((controller, "delay_steps", 3), (controller, "noise_std", 0.5), (slave, "c", 21.0)):
            [result] = node.set_parameters([Parameter(name, value=value)])
            assert not result.successful and result.reason == f"Trying to set a read-only parameter: {name}."
        assert controller.get_parameter("delay_steps").value == 0 and slave.get_parameter("c").value == 20.0
    finally:
        controller.destroy_node()
        slave.destroy_node()
