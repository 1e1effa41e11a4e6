"""``param dump`` then ``param load`` (what ``ros2 param dump`` / ``ros2 param load`` do) against the controller, in
this process: the dump loads back cleanly, and the gains of one load take effect together."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator

import pytest
import rclpy
import yaml
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from backstepping_controller.controller_node import ControllerNode
from colpitts_bringup.config import RunConfig
from colpitts_bringup.param import main as param_main
from colpitts_bringup.supervisor import SupervisorNode
from colpitts_graph.parameter_service import RingParameterService
from colpitts_graph.params import _RESEND_S
from colpitts_graph.topics import PARAMETER_EVENTS_QOS, PARAMETER_EVENTS_TOPIC
from colpitts_recorder.bag_writer import BagWriter
from colpitts_recorder.recorder_node import Recorder

pytestmark = pytest.mark.ros

TARGET = "/backstepping_controller"


@contextlib.contextmanager
def _spinning(*nodes: Node) -> Iterator[None]:
    """Spin ``nodes`` in a thread of their own while the block runs (the param command spins its own node); destroy
    them after."""
    executor = SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)])
    spinner.start()
    try:
        yield
    finally:
        stop.set()
        spinner.join()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()


@pytest.fixture
def controller() -> Iterator[tuple[ControllerNode, list[ParameterEvent]]]:
    rclpy.init()
    node, listener = ControllerNode(), Node("param_load_listener")
    events: list[ParameterEvent] = []
    listener.create_subscription(
        ParameterEvent,
        PARAMETER_EVENTS_TOPIC,
        lambda event: events.append(event) if event.node == TARGET and event.changed_parameters else None,
        PARAMETER_EVENTS_QOS,
    )
    try:
        with _spinning(node, listener):
            yield node, events
    finally:
        rclpy.try_shutdown()


def _param(capsys, *argv: str) -> tuple[int, str, str]:
    status = param_main([*argv, "--timeout", "30"])
    out, err = capsys.readouterr()
    return status, out, err


def test_a_dump_loads_back_cleanly_and_its_gains_change_together(controller, capsys, tmp_path):
    node, events = controller
    status, dump, _ = _param(capsys, "dump", TARGET)
    assert status == 0
    document = yaml.safe_load(dump)
    values = document[TARGET]["ros__parameters"]
    assert {"k1", "k2", "k3", "rate_hz", "min_subscribers", "start_type_description_service"} <= set(values)
    values["k1"], values["k3"] = 1.0e-4, 2.2  # retuned in the file
    path = tmp_path / "controller.yaml"
    path.write_text(yaml.safe_dump(document))

    status, out, err = _param(capsys, "load", TARGET, str(path))
    assert (status, err) == (0, "")
    lines = out.splitlines()
    assert len(lines) == len(values) and all(" successful" in line for line in lines)
    assert "Set parameter rate_hz successful: read-only; unchanged" in lines
    assert node.get_parameter("k1").value == 1.0e-4 and node.get_parameter("k3").value == 2.2
    deadline = time.monotonic() + 10
    while not events and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.2)  # a second event, if one were coming, arrives well within this
    assert len(events) == 1  # one set: the gains are checked and applied together
    assert {"k1", "k2", "k3"} <= {p.name for p in events[0].changed_parameters}

    values["rate_hz"], values["k3"] = 500.0, 3.0  # a read-only parameter changed: refused, the rest applied
    path.write_text(yaml.safe_dump(document))
    status, out, err = _param(capsys, "load", TARGET, str(path))
    assert status == 1 and err.startswith("Set parameter rate_hz failed: ")
    assert node.get_parameter("rate_hz").value == 1000.0 and node.get_parameter("k3").value == 3.0


def test_a_dump_fed_back_as_params_is_refused_in_one_line_naming_what_the_launcher_owns(controller, capsys, tmp_path):
    # A dump holds every parameter, the launcher's too (rate_hz, enable_step, publish_log, ...): as --params it would
    # override them, so it is refused for exactly that, and its gains alone pass.
    status, dump, _ = _param(capsys, "dump", TARGET)
    assert status == 0
    path = tmp_path / "dump.yaml"
    path.write_text(dump)
    with pytest.raises(ValueError) as refused:
        RunConfig(params_file=str(path))
    message = str(refused.value)
    assert "\n" not in message and message.startswith(f"--params: {path} sets what the launcher owns: ")
    for owned in ("rate_hz of /backstepping_controller (use --rate)", "enable_step of /backstepping_controller (use "):
        assert owned in message
    assert "publish_log of /backstepping_controller (set by the launcher)" in message
    assert " k1 of " not in message and "use_sim_time" not in message
    values = yaml.safe_load(dump)[TARGET]["ros__parameters"]
    path.write_text(yaml.safe_dump({TARGET: {"ros__parameters": {k: values[k] for k in ("k1", "k2", "k3")}}}))
    RunConfig(params_file=str(path))


def test_a_load_the_node_answers_late_is_applied_once(capsys, tmp_path):
    # On a busy machine a node answered a load after the client's 1-s resend of a read: each copy of the set was
    # applied again (3 of 8 runs beside 4 busy loops: 2-3 parameter events instead of 1). A set is sent once.
    applied: list[list[str]] = []

    class LateParameterService(RingParameterService):
        def _set_parameters_callback(
            self, request: SetParameters.Request, response: SetParameters.Response
        ) -> SetParameters.Response:
            if request.parameters:
                applied.append([p.name for p in request.parameters])
                time.sleep(1.5 * _RESEND_S)  # busy: the answer comes after a read would have been sent again
            return super()._set_parameters_callback(request, response)

    rclpy.init()
    node = Node("late_param_target", start_parameter_services=False)
    node.declare_parameter("k1", 0.0)
    LateParameterService(node)
    path = tmp_path / "late.yaml"
    path.write_text(yaml.safe_dump({"/late_param_target": {"ros__parameters": {"k1": 0.5}}}))
    try:
        with _spinning(node):
            status, out, err = _param(capsys, "load", "/late_param_target", str(path))
            time.sleep(1.5 * _RESEND_S)  # a copy sent before the answer would be applied by now
    finally:
        rclpy.try_shutdown()
    assert (status, out, err) == (0, "Set parameter k1 successful\n", "")
    assert applied == [["k1"]]


@pytest.mark.parametrize("kind", ["supervisor", "recorder"])
def test_a_dump_of_the_supervisor_or_the_recorder_loads_back_cleanly(kind, capsys, tmp_path):
    rclpy.init()
    writer = BagWriter(tmp_path / "bag") if kind == "recorder" else None
    if writer is not None:
        writer.open()
    node = SupervisorNode(recording=False) if writer is None else Recorder(writer)
    try:
        with _spinning(node):
            target = node.get_fully_qualified_name()
            status, dump, _ = _param(capsys, "dump", target)
            assert status == 0 and "start_type_description_service" in dump  # rclpy's own, read-only
            path = tmp_path / "dump.yaml"
            path.write_text(dump)
            status, out, err = _param(capsys, "load", target, str(path))
            assert (status, err) == (0, "")
            assert "Set parameter start_type_description_service successful: read-only; unchanged" in out.splitlines()
    finally:
        if writer is not None:
            writer.close()
        rclpy.try_shutdown()
