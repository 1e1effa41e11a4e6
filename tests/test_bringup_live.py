"""A live run, changed from outside while it runs: gains through the parameter services, the enable service.

One graph per layout (composed, separate) runs in real time (rtf 2, h = 0.01 s,
30 s of sim time); this test process and a ``colpitts_bringup.param`` process
act on it mid-run, then the saved states and the summary are checked. The last
test starts a controller alone, before any graph exists.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from node_processes import PRIVATE_DOMAIN
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_srvs.srv import SetBool

from colpitts_core.control import control_input
from colpitts_core.gains import PAPER_GAINS, check_gains
from colpitts_core.model import PAPER_PARAMS
from colpitts_graph.topics import CONTROL_TOPIC, CONTROLLER_NODE, ENABLE_SERVICE, RING_QOS
from colpitts_msgs.msg import ControlInput

pytestmark = pytest.mark.ros

PAPER_K = (PAPER_GAINS.k1, PAPER_GAINS.k2, PAPER_GAINS.k3)
NEW_K3 = 5.0
INVALID = [
    ("k1", 0.8),  # k1 < b is strict: inside the advertised range, rejected by check_gains
    ("k1", 1.5),  # outside the range
    ("k1", -0.1),
    ("k2", 0.1),  # k2 must be 0
    ("k3", -1.0),
    ("k3", math.nan),
    ("k3", "fast"),  # wrong type
    ("k3", 3),  # an integer where a double is declared
]


def wait_for(spin, condition, timeout_s=60.0, what="condition"):
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        spin()
    return condition()


class Observer:
    """The test's own node: a /controller/u listener, the enable client and a parameter client."""

    def __init__(self) -> None:
        self.node = Node("graph_live_test")
        self.last: ControlInput | None = None
        self.node.create_subscription(ControlInput, CONTROL_TOPIC, self._on_u, RING_QOS)
        self.enable = self.node.create_client(SetBool, ENABLE_SERVICE)
        self.params = AsyncParameterClient(self.node, CONTROLLER_NODE)

    def _on_u(self, msg: ControlInput) -> None:
        self.last = msg

    def spin(self) -> None:
        rclpy.spin_once(self.node, timeout_sec=0.05)

    def result(self, future, what: str):
        wait_for(self.spin, future.done, what=what)
        return future.result()

    def call_enable(self, data: bool) -> SetBool.Response:
        return self.result(self.enable.call_async(SetBool.Request(data=data)), "enable response")

    def set_one(self, name: str, value: object):
        return self.result(self.params.set_parameters([Parameter(name, value=value)]), f"set {name}").results[0]

    def get(self) -> tuple[float, ...]:
        response = self.result(self.params.get_parameters(["k1", "k2", "k3"]), "get")
        return tuple(v.double_value for v in response.values)


@pytest.fixture(scope="module", params=("composed", "separate"))
def live(request, tmp_path_factory):
    states = tmp_path_factory.mktemp(f"live_{request.param}") / "states.npz"
    rclpy.init()
    observer = Observer()
    launcher = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "colpitts_bringup",
            *PRIVATE_DOMAIN,
            "--rate",
            "100",
            "--duration",
            "30",
            "--rtf",
            "2",
            "--enable-at",
            "1",
            "--json",
            "--save-states",
            str(states),
            "--layout",
            request.param,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for(observer.spin, lambda: observer.last is not None and observer.last.enabled, what="enabled run")
        actions = {"enable_again": observer.call_enable(True)}
        cli = subprocess.run(
            [sys.executable, "-m", "colpitts_bringup.param", "set", CONTROLLER_NODE, "k3", str(NEW_K3)],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        actions["cli"] = cli
        actions["rejected"] = [(name, value, observer.set_one(name, value)) for name, value in INVALID]
        actions["kept"] = observer.get()
        actions["disable"] = observer.call_enable(False)
        actions["disable_again"] = observer.call_enable(False)
        step = observer.last.step
        wait_for(observer.spin, lambda: observer.last.step >= step + 100, what="100 disabled steps")
        actions["reenable"] = observer.call_enable(True)
        stdout, stderr = launcher.communicate(timeout=120)
    finally:
        if launcher.poll() is None:
            launcher.kill()
        observer.node.destroy_node()
        rclpy.shutdown()
    assert launcher.returncode == 0, stderr[-3000:]
    return actions, json.loads(stdout), dict(np.load(states))


def _step(message: str) -> int:
    match = re.search(r"from step (\d+)", message)
    assert match, message
    return int(match.group(1))


def test_live_gain_change_from_another_process_applies_from_the_next_step(live):
    actions, summary, states = live
    assert actions["cli"].returncode == 0, actions["cli"].stderr
    assert "Set parameter successful" in actions["cli"].stdout
    timeline = summary["gains"]
    assert len(timeline) == 2 and timeline[0]["step"] == 0
    changed = timeline[1]["step"]
    assert (timeline[1]["k1"], timeline[1]["k2"], timeline[1]["k3"]) == (PAPER_K[0], 0.0, NEW_K3)
    assert changed > summary["enable_step"]
    assert np.all(states["gains"][:changed] == PAPER_K) and np.all(states["gains"][changed:] == (PAPER_K[0], 0, NEW_K3))
    # U of the steps around the change: recomputed from the received states with the gains of each step.
    params = PAPER_PARAMS.as_tuple()
    m, s = states["master"], states["slave"]
    for k in range(changed - 5, changed + 5):
        k1, _, k3 = states["gains"][k]
        expected = control_input(*m[k], *s[k], k1, k3, params) if states["enabled"][k] else 0.0
        assert states["u"][k] == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_invalid_gains_are_rejected_with_a_reason_and_previous_kept(live):
    actions, _, states = live
    for name, value, result in actions["rejected"]:
        assert not result.successful, (name, value)
        assert result.reason, (name, value)
    reasons = {(n, str(v)): r.reason for n, v, r in actions["rejected"]}
    assert "b = 0.8" in reasons[("k1", "0.8")]
    assert "k2" in reasons[("k2", "0.1")] and "0.1" in reasons[("k2", "0.1")]
    assert actions["kept"] == (PAPER_K[0], 0.0, NEW_K3)
    for k1, k2, k3 in states["gains"]:  # every step ran with admissible gains
        check_gains(k1, k2, k3, b=PAPER_PARAMS.b)


def test_enable_twice_disable_and_reenable(live):
    actions, summary, states = live
    assert actions["enable_again"].success and "already enabled; nothing changed" in actions["enable_again"].message
    assert actions["disable"].success and "disabled from step" in actions["disable"].message
    assert actions["disable_again"].success and "already disabled; nothing changed" in actions["disable_again"].message
    assert actions["reenable"].success
    off, on = _step(actions["disable"].message), _step(actions["reenable"].message)
    assert on < summary["steps"] - 100, "the run ended before the checks were done (machine too loaded?)"
    k_on = summary["enable_step"]
    assert k_on == 100  # --enable-at 1 s at h = 0.01 s, exactly
    assert [(e["step"], e["enabled"]) for e in summary["enable"]] == [
        (0, False),
        (k_on, True),
        (off, False),
        (on, True),
    ]
    assert np.all(states["u"][off:on] == 0.0) and not states["enabled"][off:on].any()
    assert np.all(states["enabled"][on:]) and np.any(states["u"][on:] != 0.0)


def test_enable_before_the_graph_is_connected_is_answered():
    controller = subprocess.Popen([sys.executable, "-m", "backstepping_controller"], stderr=subprocess.PIPE, text=True)
    rclpy.init()
    node = Node("graph_enable_test")
    try:
        client = node.create_client(SetBool, ENABLE_SERVICE)
        assert client.wait_for_service(timeout_sec=60)
        responses = []
        for data in (True, True):
            future = client.call_async(SetBool.Request(data=data))
            rclpy.spin_until_future_complete(node, future, timeout_sec=30)
            responses.append(future.result())
        assert responses[0].success and "enabled from step 0" in responses[0].message
        assert responses[1].success and "already enabled; nothing changed" in responses[1].message
        assert controller.poll() is None  # still alive, no crash
    finally:
        node.destroy_node()
        rclpy.shutdown()
        controller.send_signal(subprocess.signal.SIGINT)
        controller.wait(timeout=30)
    assert controller.returncode == 0
