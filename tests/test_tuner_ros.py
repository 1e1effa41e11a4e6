"""``tune --push`` and the tuner node against the real controller (``python -m backstepping_controller``), over DDS.

Every process is separate; the test reads the controller's gains back through the standard parameter services.
A stand-in node that refuses every set checks the rejection path.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator

import pytest
from node_processes import parameter_node
from rclpy.node import Node
from tuner_runs import in_process

from colpitts_graph.params import get_parameters
from colpitts_graph.topics import CONTROLLER_NODE

pytestmark = pytest.mark.ros

TIMEOUT_S = 30.0  # generous: the machine is shared and discovery under load can be slow
SHORT = ["--t-final", "3", "--population", "6", "--iterations", "2"]
LOCKED_NODE = "locked_gains"
# A node with k1, k2, k3 that refuses every set, with a reason.
LOCKED_NODE_SOURCE = f"""
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException
rclpy.init()
node = rclpy.create_node({LOCKED_NODE!r})
for name, value in (("k1", 0.1), ("k2", 0.0), ("k3", 1.0)):
    node.declare_parameter(name, value)
node.add_on_set_parameters_callback(lambda ps: SetParametersResult(successful=False, reason="gains are locked"))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def run(*command: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *command], capture_output=True, text=True, timeout=180)


@pytest.fixture(scope="module")
def controller(client: Node) -> Iterator[str]:
    command = [sys.executable, "-m", "backstepping_controller"]
    with parameter_node(client, command, CONTROLLER_NODE, timeout_s=TIMEOUT_S) as name:
        yield name


@pytest.fixture(scope="module")
def locked(client: Node) -> Iterator[str]:
    command = [sys.executable, "-c", LOCKED_NODE_SOURCE]
    with parameter_node(client, command, LOCKED_NODE, timeout_s=TIMEOUT_S) as name:
        yield name


def gains(client: Node, target: str) -> dict[str, float]:
    return get_parameters(client, target=target, names=["k1", "k2", "k3"], timeout_s=TIMEOUT_S)


@pytest.mark.parametrize("seed", ["3", "4"])
def test_tune_push_sets_k1_and_k3_on_the_running_controller(client, controller, seed):
    done = run("-m", "sso_tuner", "tune", *SHORT, "--seed", seed, "--json", "--push", "--timeout", str(TIMEOUT_S))
    assert done.returncode == 0, done.stderr
    record = json.loads(done.stdout)
    assert record["push"] == {"target": f"/{CONTROLLER_NODE}", "ok": True, "error": None}
    assert gains(client, controller) == {"k1": record["k1"], "k2": 0.0, "k3": record["k3"]}


def test_push_to_a_missing_node_fails_after_printing_and_saving_the_result(tmp_path):
    out = tmp_path / "result.json"
    done = run(
        "-m", "sso_tuner", "tune", *SHORT, "--push", "--target", "/nobody_here", "--timeout", "1", "--out", str(out)
    )
    assert done.returncode == 1
    assert done.stdout.startswith("SSO (seed 0") and "pushed" not in done.stdout
    assert done.stderr.strip().splitlines() == [done.stderr.strip()] and "/nobody_here" in done.stderr
    assert "not found" in done.stderr
    saved = json.loads(out.read_text())
    assert saved["push"]["ok"] is False and "not found" in saved["push"]["error"] and "tss" in saved


def test_a_rejected_push_reports_the_nodes_reason(client, locked):
    done = run("-m", "sso_tuner", "tune", *SHORT, "--json", "--push", "--target", locked, "--timeout", str(TIMEOUT_S))
    assert done.returncode == 1
    assert "gains are locked" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert json.loads(done.stdout)["push"]["ok"] is False
    assert gains(client, locked) == {"k1": 0.1, "k2": 0.0, "k3": 1.0}


def test_tuner_node_tunes_once_pushes_and_exits(capsys, client, controller):
    args = ["--ros-args", "-p", "population:=6", "-p", "iterations:=2", "-p", "t_final:=3.0", "-p", "seed:=8"]
    done = run("-m", "sso_tuner.tuner_node", *args, "-p", "push:=true", "-p", f"push_timeout:={TIMEOUT_S}")
    assert done.returncode == 0, done.stderr
    logged = json.loads(done.stderr.split("result: ", 1)[1].splitlines()[0])
    assert logged["seed"] == 8 and logged["population"] == 6 and logged["t_final"] == 3.0
    assert gains(client, controller) == {"k1": logged["k1"], "k2": 0.0, "k3": logged["k3"]}
    # The node runs the same tuning as the command line.
    cli = json.loads(in_process(capsys, "tune", *SHORT, "--seed", "8", "--json")[1])
    assert (cli["k1"], cli["k3"], cli["tss"]) == (logged["k1"], logged["k3"], logged["tss"])


@pytest.mark.parametrize(
    ("parameter", "word"), [("population:=1", "population"), ("algorithm:=de", "algorithm"), ("dt:=0.0", "dt")]
)
def test_tuner_node_bad_parameter_is_one_line_and_exit_2(parameter, word):
    done = run("-m", "sso_tuner.tuner_node", "--ros-args", "-p", parameter)
    assert done.returncode == 2 and word in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_the_ros2_run_executable_runs_the_node():
    from ament_index_python.packages import get_package_prefix

    executable = f"{get_package_prefix('sso_tuner')}/lib/sso_tuner/tuner"
    args = ["--ros-args", "-p", "population:=4", "-p", "iterations:=1", "-p", "t_final:=1.0", "-p", "algorithm:=pso"]
    done = subprocess.run([executable, *args], capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stderr.split("result: ", 1)[1].splitlines()[0])["algorithm"] == "pso"


@pytest.fixture(scope="module")
def namespaced_controller(client: Node) -> Iterator[str]:
    command = [sys.executable, "-m", "backstepping_controller", "--ros-args", "-r", "__ns:=/lab_a"]
    with parameter_node(client, command, f"/lab_a/{CONTROLLER_NODE}", timeout_s=TIMEOUT_S) as name:
        yield name


def test_push_and_the_param_command_reach_a_controller_in_a_namespace(client, namespaced_controller):
    done = run("-m", "sso_tuner", "tune", *SHORT, "--json", "--push", "--target", "lab_a/" + CONTROLLER_NODE)
    assert done.returncode == 0, done.stderr
    record = json.loads(done.stdout)
    assert record["push"]["target"] == namespaced_controller and record["push"]["ok"] is True
    assert gains(client, namespaced_controller) == {"k1": record["k1"], "k2": 0.0, "k3": record["k3"]}
    shown = run("-m", "colpitts_bringup.param", "get", namespaced_controller, "k3", "--timeout", str(TIMEOUT_S))
    assert (shown.returncode, shown.stdout) == (0, f"Double value is: {record['k3']}\n")
    assert run("-m", "colpitts_bringup.param", "set", namespaced_controller, "k3", "2.5").returncode == 0
    assert gains(client, namespaced_controller)["k3"] == 2.5
