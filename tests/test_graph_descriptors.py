"""colpitts_graph.descriptors in this process: one way to declare a described parameter."""

from __future__ import annotations

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from colpitts_graph.descriptors import declare_described, range_descriptor

pytestmark = pytest.mark.ros


def test_the_range_follows_the_default_type_and_a_set_outside_it_is_refused(context):
    node = Node("descriptors_under_test", parameter_overrides=[Parameter("steps", value=7)])
    try:
        assert declare_described(node, "steps", 0, "Steps.", value_range=(0, 10)) == 7  # the override wins
        assert declare_described(node, "gain", 0.5, "A gain.", value_range=(0.0, 1.0), read_only=False) == 0.5
        assert declare_described(node, "label", "x", "A label.") == "x"
        steps, gain, label = node.describe_parameters(["steps", "gain", "label"])
        assert (steps.type, steps.read_only, steps.description) == (ParameterType.PARAMETER_INTEGER, True, "Steps.")
        assert [(r.from_value, r.to_value) for r in steps.integer_range] == [(0, 10)]
        assert not steps.floating_point_range
        assert (gain.type, gain.read_only) == (ParameterType.PARAMETER_DOUBLE, False)
        assert [(r.from_value, r.to_value) for r in gain.floating_point_range] == [(0.0, 1.0)]
        assert not label.integer_range and not label.floating_point_range and label.read_only
        assert not node.set_parameters([Parameter("gain", value=1.5)])[0].successful
        assert node.set_parameters([Parameter("gain", value=0.25)])[0].successful
        assert not node.set_parameters([Parameter("steps", value=3)])[0].successful  # read-only
    finally:
        node.destroy_node()


def test_a_range_needs_a_numeric_default():
    with pytest.raises(TypeError, match="a range needs an int or float default"):
        range_descriptor(True, (0, 1))
    with pytest.raises(TypeError, match="a range needs an int or float default"):
        range_descriptor("x", (0, 1))
    assert range_descriptor("x", None) == {}
