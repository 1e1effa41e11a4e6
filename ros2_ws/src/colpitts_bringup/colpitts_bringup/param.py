"""``python -m colpitts_bringup.param list|get|set|describe|dump|load NODE ...``: the ``ros2 param`` verbs.

The PyPI ROS wheels carry no ``ros2`` command; this one talks to the same standard parameter services (through
``colpitts_graph.params``) and prints what ``ros2 param`` prints, so either works against any ROS 2 node.
Exit status: 0 done, 1 node not found / set rejected / parameter not declared, 2 bad usage.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import yaml
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.node import Node

from colpitts_bringup.params_file import read_params_document
from colpitts_core.cli_support import ArgumentParser, check_ros_domain_id, positive_finite, run_main
from colpitts_graph.params import (
    ParameterRejectedError,
    ParameterServiceError,
    absolute_node_name,
    describe_parameters,
    get_parameter_values,
    get_parameters,
    list_parameters,
    parameter_client_node,
    parameter_value_to_python,
    parse_parameter_value,
    set_parameters,
    set_parameters_atomically,
    wait_for_node_parameters,
)

PROG = "colpitts_bringup.param"
DEFAULT_TIMEOUT_S = 5.0

# Wording of ros2param's get and describe verbs, per ParameterType.
_GET_LABELS = {
    ParameterType.PARAMETER_BOOL: "Boolean value is:",
    ParameterType.PARAMETER_INTEGER: "Integer value is:",
    ParameterType.PARAMETER_DOUBLE: "Double value is:",
    ParameterType.PARAMETER_STRING: "String value is:",
    ParameterType.PARAMETER_BYTE_ARRAY: "Byte values are:",
    ParameterType.PARAMETER_BOOL_ARRAY: "Boolean values are:",
    ParameterType.PARAMETER_INTEGER_ARRAY: "Integer values are:",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "Double values are:",
    ParameterType.PARAMETER_STRING_ARRAY: "String values are:",
}
_TYPE_NAMES = {
    ParameterType.PARAMETER_NOT_SET: "not set",
    ParameterType.PARAMETER_BOOL: "boolean",
    ParameterType.PARAMETER_INTEGER: "integer",
    ParameterType.PARAMETER_DOUBLE: "double",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "boolean array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double array",
    ParameterType.PARAMETER_STRING_ARRAY: "string array",
}


def _parser() -> ArgumentParser:
    common = ArgumentParser(add_help=False)
    common.add_argument("node", metavar="NODE", help="node name, with or without the leading slash")
    common.add_argument(
        "--timeout",
        type=positive_finite,
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help="seconds to wait for the node's parameter services, and then for each answer (default %(default)g)",
    )
    parser = ArgumentParser(prog=PROG, description="List, get, set and describe the parameters of a ROS 2 node.")
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="{list,get,set,describe,dump,load}")
    verbs.add_parser("list", parents=[common], help="names of the node's parameters, one per line")
    get = verbs.add_parser("get", parents=[common], help="the value of one parameter")
    get.add_argument("name", metavar="NAME")
    set_ = verbs.add_parser("set", parents=[common], help="set parameters: NAME VALUE [NAME VALUE ...]")
    set_.add_argument("pairs", nargs="+", metavar="NAME VALUE", help="values in YAML: 2 is an integer, 2.0 a double")
    set_.add_argument("--atomic", action="store_true", help="all values in one transaction: all applied or none")
    describe = verbs.add_parser("describe", parents=[common], help="type, description and constraints")
    describe.add_argument("names", nargs="+", metavar="NAME")
    verbs.add_parser("dump", parents=[common], help="every parameter as a --params-file (YAML) on stdout")
    load = verbs.add_parser("load", parents=[common], help="set the parameters a --params-file (a dump) gives the node")
    load.add_argument("file", metavar="FILE.yaml")
    return parser


def load_values(path: str, target: str) -> dict[str, object]:
    """The parameters ``path`` (a --params-file, e.g. a dump) gives the node ``target``, as ``ros2 param load``
    takes them: the ``/**`` section, then the node's own (by full or plain name); ValueError if it has none."""
    document = read_params_document(path)
    if not isinstance(document, dict):
        raise ValueError(f"{path} is not a --params-file: no node sections")
    keys = [key for key in ("/**", target, target.rpartition("/")[2]) if key in document]
    if not keys:
        raise ValueError(f"{path} has no parameters for {target} (only for: {', '.join(map(str, document))})")
    values: dict[str, object] = {}
    for key in keys:
        section = document[key]
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise ValueError(f"{path}: node {key!r} needs a ros__parameters mapping")
        values |= section["ros__parameters"]
    return values


def _set_values(pairs: Sequence[str]) -> dict[str, object]:
    if len(pairs) % 2:
        raise ValueError(f"set takes NAME VALUE pairs, got {len(pairs)} argument(s)")
    names = pairs[::2]
    if len(set(names)) != len(names):
        raise ValueError(f"a parameter is named twice: {' '.join(names)}")
    return {name: parse_parameter_value(text) for name, text in zip(names, pairs[1::2], strict=True)}


def _list(node: Node, target: str, args: argparse.Namespace) -> int:
    for name in sorted(list_parameters(node, target=target, timeout_s=args.timeout)):
        print(name)
    return 0


def _get(node: Node, target: str, args: argparse.Namespace) -> int:
    value = get_parameter_values(node, target=target, names=[args.name], timeout_s=args.timeout)[args.name]
    if value.type == ParameterType.PARAMETER_NOT_SET:
        print("Parameter not set.")
    elif value.type in _GET_LABELS:
        print(_GET_LABELS[value.type], parameter_value_to_python(value))
    else:
        print(f"Unknown parameter type '{value.type}'", file=sys.stderr)
        return 1
    return 0


def _set(node: Node, target: str, args: argparse.Namespace) -> int:
    values = args.values
    if args.atomic:
        try:
            set_parameters_atomically(node, target=target, values=values, timeout_s=args.timeout)
        except ParameterRejectedError as error:
            print(f"Setting parameters atomically failed: {error.reason}", file=sys.stderr)
            return 1
        print("Set parameters atomically successful")
        return 0
    results = set_parameters(node, target=target, values=values, timeout_s=args.timeout)
    status = 0
    for name, result in zip(values, results, strict=True):
        message = "Set parameter successful" if result.successful else "Setting parameter failed"
        status = max(status, _print_result(f"{name}: {message}" if len(values) > 1 else message, result))
    return status


def _print_result(message: str, result: SetParametersResult) -> int:
    """Print ``message`` and the node's reason, on stdout if the set succeeded, else on stderr; the exit status."""
    print(
        f"{message}: {result.reason}" if result.reason else message,
        file=sys.stdout if result.successful else sys.stderr,
    )
    return 0 if result.successful else 1


def _dump(node: Node, target: str, args: argparse.Namespace) -> int:
    names = sorted(list_parameters(node, target=target, timeout_s=args.timeout))
    values = get_parameters(node, target=target, names=names, timeout_s=args.timeout)
    print(yaml.safe_dump({target: {"ros__parameters": values}}, default_flow_style=False), end="")
    return 0


def _load(node: Node, target: str, args: argparse.Namespace) -> int:
    """All of the file's parameters in one ``set_parameters`` request, one line per result, as ``ros2 param load``."""
    results = set_parameters(node, target=target, values=args.values, timeout_s=args.timeout)
    status = 0
    for name, result in zip(args.values, results, strict=True):
        status = max(
            status, _print_result(f"Set parameter {name} {'successful' if result.successful else 'failed'}", result)
        )
    return status


def _print_descriptor(descriptor: ParameterDescriptor) -> None:
    print("Parameter name:", descriptor.name)
    print("  Type:", _TYPE_NAMES.get(descriptor.type, f"unknown ({descriptor.type})"))
    if descriptor.description:
        print("  Description:", descriptor.description)
    print("  Constraints:")
    if descriptor.read_only:
        print("    Read only: true")
    ranges = list(descriptor.floating_point_range) + list(descriptor.integer_range)
    if ranges:
        print("    Min value:", ranges[0].from_value)
        print("    Max value:", ranges[0].to_value)
        if ranges[0].step:
            print("    Step:", ranges[0].step)
    if descriptor.additional_constraints:
        print("    Additional constraints:", descriptor.additional_constraints)


def _describe(node: Node, target: str, args: argparse.Namespace) -> int:
    for descriptor in describe_parameters(node, target=target, names=args.names, timeout_s=args.timeout):
        _print_descriptor(descriptor)
    return 0


_VERBS = {"list": _list, "get": _get, "set": _set, "describe": _describe, "dump": _dump, "load": _load}


def main(argv: Sequence[str] | None = None) -> int:
    """Run one verb; return the exit status. Bad usage raises (``run_main`` turns it into one line and status 2)."""
    args = _parser().parse_args(argv)
    check_ros_domain_id()
    target = absolute_node_name(args.node)
    # Parse values before touching ROS, so that bad input fails fast with status 2.
    args.values = _set_values(args.pairs) if args.verb == "set" else {}
    if args.verb == "load":
        args.values = load_values(args.file, target)
    with parameter_client_node() as node:
        try:
            wait_for_node_parameters(node, target=target, timeout_s=args.timeout)
            return _VERBS[args.verb](node, target, args)
        except ParameterServiceError as error:
            print(error, file=sys.stderr)
            return 1


if __name__ == "__main__":
    sys.exit(run_main(main, None, prog=PROG))
