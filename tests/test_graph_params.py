"""Value conversion and name handling of colpitts_graph.params (no other node involved)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import get_parameter_value

from colpitts_graph.params import (
    absolute_node_name,
    parameter_client_node,
    parameter_value_to_python,
    parse_parameter_value,
    set_parameters_atomically,
)

T = ParameterType


@pytest.mark.parametrize(
    ("text", "expected_type", "expected"),
    [
        ("2", T.PARAMETER_INTEGER, 2),
        ("-7", T.PARAMETER_INTEGER, -7),
        ("2.0", T.PARAMETER_DOUBLE, 2.0),
        ("2.4982", T.PARAMETER_DOUBLE, 2.4982),
        ("1.4077e-07", T.PARAMETER_DOUBLE, 1.4077e-07),
        ("true", T.PARAMETER_BOOL, True),
        ("False", T.PARAMETER_BOOL, False),
        ("abc", T.PARAMETER_STRING, "abc"),
        ("'2.0'", T.PARAMETER_STRING, "2.0"),
        # YAML 1.1 (PyYAML, as ros2cli): an exponent without a dot is not a float.
        ("1e3", T.PARAMETER_STRING, "1e3"),
        ("[1.0, 2.5]", T.PARAMETER_DOUBLE_ARRAY, [1.0, 2.5]),
        ("[1, 2]", T.PARAMETER_INTEGER_ARRAY, [1, 2]),
        ("[true, false]", T.PARAMETER_BOOL_ARRAY, [True, False]),
        ("[a, b]", T.PARAMETER_STRING_ARRAY, ["a", "b"]),
        ("[1, a]", T.PARAMETER_STRING, "[1, a]"),
        ("{a: 1}", T.PARAMETER_STRING, "{a: 1}"),
        ("2024-01-31", T.PARAMETER_STRING, "2024-01-31"),
        ("null", T.PARAMETER_STRING, "null"),
    ],
)
def test_parse_follows_yaml_typing(text: str, expected_type: int, expected: object) -> None:
    value = parse_parameter_value(text)
    assert value.type == expected_type
    converted = parameter_value_to_python(value)
    assert converted == expected
    assert type(converted) is type(expected)


def test_nan_is_a_double() -> None:
    value = parse_parameter_value(".nan")
    assert value.type == T.PARAMETER_DOUBLE
    assert math.isnan(parameter_value_to_python(value))


@pytest.mark.parametrize("text", ["a: b: c", "`x", "@x"])
def test_text_yaml_cannot_scan_is_a_string(text: str) -> None:
    # rclpy's own conversion raises on these; the command line treats them as strings instead.
    with pytest.raises(yaml.YAMLError):
        get_parameter_value(text)
    value = parse_parameter_value(text)
    assert (value.type, value.string_value) == (T.PARAMETER_STRING, text)


@pytest.mark.parametrize("text", ["9223372036854775808", "-9223372036854775809", "[1, 99999999999999999999]"])
def test_integer_beyond_int64_is_a_value_error(text: str) -> None:
    with pytest.raises(ValueError, match="int64"):
        parse_parameter_value(text)


def test_int64_limits_are_accepted() -> None:
    assert parameter_value_to_python(parse_parameter_value("9223372036854775807")) == 2**63 - 1
    assert parameter_value_to_python(parse_parameter_value("-9223372036854775808")) == -(2**63)


@pytest.mark.parametrize(
    ("target", "expected"),
    [
        ("backstepping_controller", "/backstepping_controller"),
        ("/backstepping_controller", "/backstepping_controller"),
        ("/ns/node", "/ns/node"),
        ("ns/node", "/ns/node"),
    ],
)
def test_absolute_node_name(target: str, expected: str) -> None:
    assert absolute_node_name(target) == expected


@pytest.mark.parametrize("target", ["", "/", "a b", "1node", "/ns//node", "node/"])
def test_invalid_node_name_is_one_line_value_error(target: str) -> None:
    with pytest.raises(ValueError, match="invalid node name") as error:
        absolute_node_name(target)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("value", [np.int64(3), [1, "a"], {"a": 1}, 2**63])
def test_python_value_without_ros_type_is_rejected_before_sending(value: object) -> None:
    with parameter_client_node() as node, pytest.raises(ValueError, match="parameter k3"):
        set_parameters_atomically(node, target="nobody_here", values={"k3": value}, timeout_s=0.1)
