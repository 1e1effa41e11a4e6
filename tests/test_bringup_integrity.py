"""Nothing foreign gets into a run: a second publisher on a ring topic ends it naming the intruder; a second graph
on the same domain is refused before it starts, and the first runs on undisturbed; ``play`` onto a live graph is
refused, and forced it ends the run instead of mixing into it; graphs in different namespaces share a domain."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from node_processes import PRIVATE_DOMAIN, alive, long_run, start_long_run
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from colpitts_analysis.bag import open_bag
from colpitts_analysis.run import extract_run, graph_namespace
from colpitts_analysis.simulated_bag import write_trajectory_bag
from colpitts_core.gains import PAPER_GAINS, Gains
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate
from colpitts_graph.topics import (
    CLOCK_QOS,
    CONTROL_TOPIC,
    DIAGNOSTICS_QOS,
    MASTER_STATE_TOPIC,
    RING_NODES,
    RING_QOS,
)
from colpitts_msgs.msg import ControlInput, OscillatorState

pytestmark = pytest.mark.ros

LAYOUTS = ("composed", "separate")
NODES = RING_NODES


def _run_with_intruder(
    tmp_path, layout: str, name: str, publisher: Callable[[Node], Callable[[], None]], *, before=None
) -> str:
    """A long run beside node ``name`` of this process, which calls ``publisher(node)()`` every 0.01 s until the run
    ends (30 s at most; ``before(children)`` first); the launcher's log, once it ended with exit 1, no traceback, no
    summary and no process left."""
    log = tmp_path / "launcher.err"
    with long_run(log, layout) as (launcher, children):
        rclpy.init()
        intruder = Node(name)
        try:
            publish = publisher(intruder)
            if before is not None:
                before(children)
            started = time.monotonic()
            while launcher.poll() is None and time.monotonic() - started < 30:
                publish()
                time.sleep(0.01)
            launcher.wait(timeout=60)
        finally:
            intruder.destroy_node()
            rclpy.shutdown()
    err = log.read_text()
    assert launcher.returncode == 1, err[-2000:]
    assert "Traceback" not in err
    assert launcher.stdout.read() == ""  # no summary of a run that is not the ring's
    assert not any(alive(pid) for pid in children)
    return err


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize(
    ("topic", "msg_type", "victim"),
    [
        (CONTROL_TOPIC, ControlInput, "colpitts_slave"),
        (MASTER_STATE_TOPIC, OscillatorState, "backstepping_controller"),
    ],
)
def test_a_foreign_publisher_on_a_ring_topic_ends_the_run_naming_it(tmp_path, layout, topic, msg_type, victim):
    def publisher(node: Node) -> Callable[[], None]:
        ring = node.create_publisher(msg_type, topic, RING_QOS)
        return lambda: ring.publish(msg_type(step=0))  # e.g. u = 0 for step 0: wrong or not, it is not the ring's

    err = _run_with_intruder(tmp_path, layout, "intruder", publisher)
    assert f"[{victim}]: a foreign publisher on /{topic}: node /intruder" in err


def test_a_same_name_impostor_joining_mid_run_ends_it_naming_it(tmp_path):
    # A node named colpitts_master in another process re-publishes the master's states (x + 0.5) and /clock.
    def publisher(node: Node) -> Callable[[], None]:
        states = node.create_publisher(OscillatorState, MASTER_STATE_TOPIC, RING_QOS)
        clock = node.create_publisher(Clock, "/clock", CLOCK_QOS)
        return lambda: (states.publish(OscillatorState(step=1, x=10.45 + 0.5)), clock.publish(Clock()))

    err = _run_with_intruder(tmp_path, "composed", "colpitts_master", publisher)
    named = [line for line in err.splitlines() if "/colpitts_master" in line and "error" in line.lower()]
    assert any(
        "a foreign publisher on /master/state: node /colpitts_master (GID " in line
        or "a foreign publisher on /clock: node /colpitts_master (GID " in line
        or "a second node named /colpitts_master is on the domain" in line
        for line in named
    ), err[-2000:]


def test_fake_heartbeats_do_not_hide_a_stopped_container_their_publisher_ends_the_run(tmp_path):
    def publisher(node: Node) -> Callable[[], None]:
        beats = node.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        progress = itertools.count(10**6, 10)  # "every node makes progress"

        def publish() -> None:
            values = [KeyValue(key="step", value=str(next(progress)))]
            beats.publish(DiagnosticArray(status=[DiagnosticStatus(name=f"/{n}", values=values) for n in NODES]))

        return publish

    def stop_the_container(children: dict[int, str]) -> None:
        os.kill(next(iter(children)), signal.SIGSTOP)

    err = _run_with_intruder(tmp_path, "composed", "heartbeat_fake", publisher, before=stop_the_container)
    last = err.strip().splitlines()[-1]
    assert "a foreign publisher on /diagnostics: node /heartbeat_fake (GID " in last or "is stopped" in last, last


def test_a_second_graph_on_the_domain_is_refused_and_the_first_runs_on(tmp_path):
    first_log = tmp_path / "first.err"
    first, _ = start_long_run(first_log, "composed")
    try:
        second = subprocess.run(
            [sys.executable, "-m", "colpitts_bringup", "--duration", "1", "--enable-at", "0", "--rtf", "0", "--json"],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert second.returncode == 2
        lines = second.stderr.strip().splitlines()
        refusal = f"colpitts_bringup: error: another graph is running on ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}"
        assert lines[-1].startswith(refusal) and "stop it, or run this one with another ROS_DOMAIN_ID" in lines[-1]
        assert "Traceback" not in second.stderr
        # Its nodes, if they came up before the other graph was discovered, said so at most once a second.
        assert sum("ignored control input" in line for line in lines) <= 5
        assert json.loads(second.stdout) == {"error": lines[-1].removeprefix("colpitts_bringup: error: ")}
        time.sleep(1.0)
        assert first.poll() is None, first_log.read_text()[-2000:]  # undisturbed: still running
        assert "no heartbeat" not in first_log.read_text() and "ignored control input" not in first_log.read_text()
    finally:
        first.send_signal(subprocess.signal.SIGINT)
        first.wait(timeout=60)
    assert first.returncode == 130


def test_play_onto_a_live_graph_is_refused_and_forced_it_ends_the_run(tmp_path):
    bag = tmp_path / "bag"
    # 5 s of states: longer than the middleware may take to discover the player (up to ~3 s here).
    write_trajectory_bag(bag, simulate(Scenario(dt=1e-3, t_final=5.0), Gains(k1=0.0, k3=2.5)))
    log = tmp_path / "launcher.err"
    with long_run(log, "composed") as (launcher, children):
        refused = subprocess.run(
            [sys.executable, "-m", "colpitts_analysis", "play", str(bag), "--topics", "/master/state"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert refused.returncode == 2 and "has a live publisher" in refused.stderr
        assert launcher.poll() is None  # the run goes on
        forced = subprocess.run(
            [sys.executable, "-m", "colpitts_analysis", "play", str(bag), "--topics", "/master/state", "--force"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert forced.returncode == 0, forced.stderr
        launcher.wait(timeout=60)
    err = log.read_text()
    assert launcher.returncode == 1 and "a foreign publisher on /master/state: node /colpitts_player (GID " in err
    assert "frozen" not in err and "hung" not in err
    assert launcher.stdout.read() == ""
    assert not any(alive(pid) for pid in children)


def test_two_graphs_in_different_namespaces_share_the_domain_and_each_equals_offline(tmp_path):
    """One composed with the user's gains (keyed by plain node name), one separate and recording: side by side on
    one domain, neither hears the other; the bag's topics are the namespace's and its run is found there."""
    gains = tmp_path / "gains.yaml"
    gains.write_text("backstepping_controller:\n  ros__parameters:\n    k1: 0.1\n    k3: 3.0\n")
    common = ("--rate", "100", "--duration", "6", "--enable-at", "2", "--rtf", "0", "--json")
    bag = tmp_path / "bag_b"
    runs = {
        "/run_a": ("--namespace", "run_a", "--layout", "composed", "--params", str(gains)),
        "/run_b": ("--namespace", "/run_b", "--layout", "separate", "--record", str(bag)),
    }
    launchers = {
        namespace: subprocess.Popen(
            [
                sys.executable,
                "-m",
                "colpitts_bringup",
                *PRIVATE_DOMAIN,
                *common,
                *args,
                "--save-states",
                str(tmp_path / f"{namespace[1:]}.npz"),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for namespace, args in runs.items()
    }
    outputs = {namespace: launcher.communicate(timeout=180) for namespace, launcher in launchers.items()}
    scenario = Scenario(dt=0.01, t_final=6.0, enable_at=2.0)
    expected = {"/run_a": Gains(k1=0.1, k3=3.0), "/run_b": PAPER_GAINS}  # the controller's defaults
    for namespace, (out, err) in outputs.items():
        assert launchers[namespace].returncode == 0, err[-3000:]
        summary = json.loads(out)
        offline = simulate(scenario, expected[namespace])
        states = np.load(tmp_path / f"{namespace[1:]}.npz")
        assert summary["namespace"] == namespace and summary["gains"][0]["k3"] == expected[namespace].k3
        assert np.max(np.abs(states["slave"] - offline.slave) / np.maximum(1.0, np.abs(offline.slave))) <= 1e-9
        assert summary["tss_after_enable"] == pytest.approx(offline.tss, rel=1e-9)
        assert "foreign" not in err and "ignored" not in err
    recorded = open_bag(bag)
    assert {"/run_b/master/state", "/run_b/slave/state", "/run_b/controller/u", "/run_b/clock"} <= set(recorded.topics)
    assert graph_namespace(recorded) == "/run_b"
    run = extract_run(recorded)
    assert run.n_steps == 600 and run.enable_step == 200
