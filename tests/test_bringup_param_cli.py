"""The parameter command and API against real nodes in separate processes, over DDS.

Two targets: ``tests/param_target_node.py`` (the controller's parameter surface, fully known to the tests) and the
real controller ``python -m backstepping_controller`` (under the adaptive law, whose adaptation gain is live too).
Every test that changes a value first sets its own baseline through the API, so the tests do not depend on their
order.
"""

from __future__ import annotations

import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import rclpy
from node_processes import parameter_node
from param_target_node import DESCRIPTIONS, INITIAL_GAINS, RANGES
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from colpitts_core.gains import PAPER_GAINS
from colpitts_core.model import PAPER_PARAMS
from colpitts_graph.params import (
    ParameterRejectedError,
    ParameterServiceError,
    describe_parameters,
    get_parameters,
    list_parameters,
    set_parameters,
    set_parameters_atomically,
    wait_for_node_parameters,
)
from colpitts_graph.topics import CONTROLLER_NODE

pytestmark = pytest.mark.ros

TARGET = "param_target"
TIMEOUT_S = 30.0  # generous: the machine is shared and discovery under load can be slow
CLI = [sys.executable, "-m", "colpitts_bringup.param"]


@pytest.fixture(scope="module")
def target(client: Node) -> Iterator[str]:
    command = [sys.executable, str(Path(__file__).with_name("param_target_node.py")), TARGET]
    with parameter_node(client, command, TARGET, timeout_s=TIMEOUT_S) as name:
        yield name


@pytest.fixture(scope="module")
def controller(client: Node) -> Iterator[str]:
    command = [sys.executable, "-m", "backstepping_controller", "--ros-args", "-p", "law:=adaptive"]
    with parameter_node(client, command, CONTROLLER_NODE, timeout_s=TIMEOUT_S) as name:
        yield name


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=120)


def baseline(client: Node, node: str, **values: float) -> None:
    set_parameters_atomically(client, target=node, values=values, timeout_s=TIMEOUT_S)


def gains(client: Node, node: str) -> dict[str, object]:
    return get_parameters(client, target=node, names=["k1", "k2", "k3"], timeout_s=TIMEOUT_S)


# --- the test node: list, get, set, describe through the command -----------------------------------------------------


@pytest.mark.parametrize("spelling", [TARGET, f"/{TARGET}"])
def test_list_prints_sorted_names_one_per_line(target: str, spelling: str) -> None:
    result = cli("list", spelling, "--timeout", str(TIMEOUT_S))
    assert result.returncode == 0, result.stderr
    names = result.stdout.splitlines()
    assert names == sorted(names)
    assert {"k1", "k2", "k3", "use_sim_time"} <= set(names)


def test_api_lists_the_same_names(client: Node, target: str) -> None:
    names = list_parameters(client, target=target, timeout_s=TIMEOUT_S)
    assert sorted(names) == cli("list", target, "--timeout", str(TIMEOUT_S)).stdout.splitlines()


def test_get_prints_type_and_value_set_from_another_process(client: Node, target: str) -> None:
    baseline(client, target, k3=1.25)
    result = cli("get", target, "k3", "--timeout", str(TIMEOUT_S))
    assert (result.returncode, result.stdout) == (0, "Double value is: 1.25\n")
    assert cli("get", target, "use_sim_time").stdout == "Boolean value is: False\n"


def test_set_then_get(client: Node, target: str) -> None:
    baseline(client, target, k1=INITIAL_GAINS["k1"], k3=INITIAL_GAINS["k3"])
    result = cli("set", f"/{target}", "k3", "2.0")
    assert (result.returncode, result.stdout) == (0, "Set parameter successful\n")
    assert gains(client, target) == {**INITIAL_GAINS, "k3": 2.0}


@pytest.mark.parametrize(
    ("name", "text", "reason"),
    [
        ("k1", "0.8", f"k1 = 0.8 is outside the admissible range 0 <= k1 < b = {PAPER_PARAMS.b}"),
        ("k1", "-0.1", "Parameter k1 out of range"),
        ("k2", "0.5", "Parameter k2 out of range"),
        ("k3", ".nan", "Parameter k3 out of range"),
        # As with ros2 param set: YAML makes "2" an integer, and a double parameter refuses the type.
        ("k3", "2", "Wrong parameter type"),
        ("k3", "fast", "Wrong parameter type"),
    ],
)
def test_rejected_set_exits_1_with_reason_and_keeps_gains(
    client: Node, target: str, name: str, text: str, reason: str
) -> None:
    baseline(client, target, k1=0.05, k3=1.5)
    result = cli("set", target, name, text)
    assert result.returncode == 1
    assert result.stdout == ""
    assert result.stderr.startswith(f"Setting parameter failed: {reason}")
    assert len(result.stderr.splitlines()) == 1
    assert gains(client, target) == {"k1": 0.05, "k2": 0.0, "k3": 1.5}


def test_set_of_an_undeclared_parameter_is_rejected(target: str) -> None:
    result = cli("set", target, "k9", "1.0")
    assert result.returncode == 1
    assert result.stderr.startswith("Setting parameter failed: ")


def test_set_two_values_one_by_one_applies_the_valid_one(client: Node, target: str) -> None:
    baseline(client, target, k1=0.05, k3=1.5)
    result = cli("set", target, "k1", "0.3", "k3", "-1.0")
    assert result.returncode == 1
    assert result.stdout == "k1: Set parameter successful\n"
    assert result.stderr.startswith("k3: Setting parameter failed: Parameter k3 out of range")
    assert gains(client, target) == {"k1": 0.3, "k2": 0.0, "k3": 1.5}


def test_atomic_set_of_two_values_through_the_command(client: Node, target: str) -> None:
    baseline(client, target, k1=0.05, k3=1.5)
    result = cli("set", target, "k1", "0.1", "k3", "3.0", "--atomic")
    assert (result.returncode, result.stdout) == (0, "Set parameters atomically successful\n")
    assert gains(client, target) == {"k1": 0.1, "k2": 0.0, "k3": 3.0}
    result = cli("set", target, "k1", "0.2", "k3", "-1.0", "--atomic")
    assert result.returncode == 1
    assert result.stderr.startswith("Setting parameters atomically failed: Parameter k3 out of range")
    assert gains(client, target) == {"k1": 0.1, "k2": 0.0, "k3": 3.0}


def test_get_undeclared_parameter_exits_1(target: str) -> None:
    result = cli("get", target, "k9")
    assert result.returncode == 1
    assert result.stderr == f"node /{target} does not declare parameter k9\n"


def test_describe_prints_type_description_and_range(target: str) -> None:
    result = cli("describe", target, "k1", "k3")
    assert result.returncode == 0, result.stderr
    expected = []
    for name in ("k1", "k3"):
        low, high = RANGES[name]
        expected += [
            f"Parameter name: {name}",
            "  Type: double",
            f"  Description: {DESCRIPTIONS[name]}",
            "  Constraints:",
            f"    Min value: {low}",
            f"    Max value: {high}",
        ]
    assert result.stdout.splitlines() == expected


def test_describe_undeclared_parameter_exits_1(target: str) -> None:
    result = cli("describe", target, "k1", "k9")
    assert result.returncode == 1
    assert result.stderr == f"node /{target} does not declare one of the parameters k1, k9\n"


# --- the API ------------------------------------------------------------------------------------------------------


def test_api_atomic_set_applies_both_or_raises_with_reason(client: Node, target: str) -> None:
    set_parameters_atomically(client, target=target, values={"k1": 0.25, "k3": 2.75}, timeout_s=TIMEOUT_S)
    assert gains(client, target) == {"k1": 0.25, "k2": 0.0, "k3": 2.75}
    with pytest.raises(ParameterRejectedError, match=f"node /{target} rejected") as error:
        set_parameters_atomically(client, target=target, values={"k1": 0.5, "k2": 1e-3}, timeout_s=TIMEOUT_S)
    assert error.value.reason.startswith("Parameter k2 out of range")
    assert gains(client, target) == {"k1": 0.25, "k2": 0.0, "k3": 2.75}


def test_api_int_for_a_double_is_rejected_as_by_ros(client: Node, target: str) -> None:
    [result] = set_parameters(client, target=target, values={"k3": 2}, timeout_s=TIMEOUT_S)
    assert not result.successful
    assert result.reason.startswith("Wrong parameter type")


def test_api_describe_returns_the_declared_descriptors(client: Node, target: str) -> None:
    descriptors = describe_parameters(client, target=target, names=["k1", "k2", "k3"], timeout_s=TIMEOUT_S)
    for descriptor in descriptors:
        assert descriptor.description == DESCRIPTIONS[descriptor.name]
        [fp_range] = descriptor.floating_point_range
        assert (fp_range.from_value, fp_range.to_value) == RANGES[descriptor.name]


def test_api_request_left_unanswered_is_sent_again(client: Node) -> None:
    # A server that answers the first request only when the test lets it (as if that response were lost) and every
    # later one at once: the answer the client gets must be to a request sent after the first.
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    server = rclpy.create_node("unanswered_once", context=context, start_parameter_services=False)
    release = threading.Event()
    requests = []

    def on_get(request: GetParameters.Request, response: GetParameters.Response) -> GetParameters.Response:
        requests.append(request)
        count = len(requests)
        if count == 1:
            release.wait(timeout=2 * TIMEOUT_S)
        response.values = [ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=count)]
        return response

    server.create_service(GetParameters, "~/get_parameters", on_get, callback_group=ReentrantCallbackGroup())
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(server)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        answer = get_parameters(client, target="unanswered_once", names=["k"], timeout_s=TIMEOUT_S)
    finally:
        release.set()
        executor.shutdown()
        spinner.join(timeout=TIMEOUT_S)
        server.destroy_node()
        rclpy.try_shutdown(context=context)
    assert answer["k"] >= 2
    assert len(requests) >= 2


# --- a node that is not there, and bad usage ----------------------------------------------------------------------


def test_missing_node_exits_1_within_the_timeout() -> None:
    result = cli("list", "/no_such_node", "--timeout", "0.5")
    assert result.returncode == 1
    assert result.stdout == ""
    assert result.stderr == "node /no_such_node not found: no parameter services within 0.5 s\n"


def test_api_missing_node_raises_naming_it(client: Node) -> None:
    with pytest.raises(ParameterServiceError, match="node /no_such_node not found"):
        wait_for_node_parameters(client, target="no_such_node", timeout_s=0.2)
    with pytest.raises(ParameterServiceError, match="node /no_such_node not found"):
        get_parameters(client, target="/no_such_node", names=["k1"], timeout_s=0.2)


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["frob", "x"],
        ["get", "x"],
        ["set", "x", "k1"],
        ["set", "x", "k1", "1.0", "k1", "2.0"],
        ["set", "x", "k1", "99999999999999999999"],
        ["describe", "x"],
        ["list", "a b"],
        ["list", "x", "--timeout", "0"],
        ["list", "x", "--timeout", "nan"],
    ],
)
def test_bad_usage_is_one_line_and_exit_2(argv: list[str]) -> None:
    result = cli(*argv)
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr.startswith("colpitts_bringup.param: error: ")
    assert len(result.stderr.splitlines()) == 1


# --- the real controller ------------------------------------------------------------------------------------------


def test_controller_list_get_describe(controller: str) -> None:
    names = cli("list", controller, "--timeout", str(TIMEOUT_S)).stdout.splitlines()
    assert {"k1", "k2", "k3", "rate_hz"} <= set(names)
    assert cli("get", f"/{controller}", "k3").stdout == f"Double value is: {PAPER_GAINS.k3}\n"
    lines = cli("describe", controller, "k1").stdout.splitlines()
    assert lines[:2] == ["Parameter name: k1", "  Type: double"]
    assert lines[2].startswith("  Description: ")
    assert lines[-2:] == ["    Min value: 0.0", f"    Max value: {PAPER_PARAMS.b}"]


def test_controller_live_gain_set_and_rejections(client: Node, controller: str) -> None:
    result = cli("set", controller, "k3", "2.0")
    assert (result.returncode, result.stdout) == (0, "Set parameter successful\n")
    result = cli("set", controller, "k1", f"{PAPER_PARAMS.b}")
    assert result.returncode == 1
    assert result.stderr.startswith("Setting parameter failed: k1 = 0.8 is outside the admissible range")
    result = cli("set", controller, "rate_hz", "500.0")
    assert result.returncode == 1
    assert result.stderr.startswith("Setting parameter failed: Trying to set a read-only parameter")
    assert gains(client, controller) == {"k1": PAPER_GAINS.k1, "k2": PAPER_GAINS.k2, "k3": 2.0}


def test_controller_bad_adaptation_gain_is_refused_in_one_line(client: Node, controller: str) -> None:
    baseline(client, controller, adaptation_gain=2.5)
    for text, reason in (
        ("-1.0", "Parameter adaptation_gain out of range Min: 0.0"),
        (".nan", "Parameter adaptation_gain out of range Min: 0.0"),  # YAML's NaN ("nan" is a string)
        ("abc", "Wrong parameter type, expected 'Type.DOUBLE' got 'Type.STRING'"),
    ):
        result = cli("set", controller, "adaptation_gain", text)
        assert result.returncode == 1 and len(result.stderr.splitlines()) == 1, result.stderr
        assert result.stderr.startswith(f"Setting parameter failed: {reason}"), result.stderr
    values = get_parameters(client, target=controller, names=["adaptation_gain"], timeout_s=TIMEOUT_S)
    assert values == {"adaptation_gain": 2.5}


def test_controller_api_atomic_set(client: Node, controller: str) -> None:
    set_parameters_atomically(client, target=controller, values={"k1": 0.1, "k3": 3.5}, timeout_s=TIMEOUT_S)
    assert gains(client, controller) == {"k1": 0.1, "k2": 0.0, "k3": 3.5}
    with pytest.raises(ParameterRejectedError, match="k3"):
        set_parameters_atomically(
            client, target=controller, values={"k1": 0.2, "k2": 0.0, "k3": -1.0}, timeout_s=TIMEOUT_S
        )
    assert gains(client, controller) == {"k1": 0.1, "k2": 0.0, "k3": 3.5}
