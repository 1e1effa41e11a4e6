"""colpitts_graph.identity: the run's publishers by identity (GID), not by name; the rule alone, then in the
launcher's supervisor with nodes of one rclpy context (the ring nodes' guard: test_graph_node_support.py)."""

from __future__ import annotations

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from in_process import spin_until
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from colpitts_bringup.supervisor import SupervisorNode
from colpitts_graph.identity import NAMING_GRACE_S, UNNAMED_GRACE_S, Endpoint, PublisherIdentity, format_gid
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import CLOCK_QOS, DIAGNOSTICS_QOS, RING_NODES

pytestmark = pytest.mark.ros

OWN, IMPOSTOR, OTHER, UNNAMED = (bytes([i] * 16) for i in (1, 2, 3, 4))


def test_the_first_endpoint_of_an_expected_node_is_pinned_and_any_other_is_foreign():
    identity = PublisherIdentity({"/master/state": {"/colpitts_master"}})
    assert identity.check(Endpoint("/master/state", "/colpitts_master", OWN), now=0.0) is None
    assert identity.check(Endpoint("/master/state", "/colpitts_master", OWN), now=9.0) is None  # still the run's
    impostor = identity.check(Endpoint("/master/state", "/colpitts_master", IMPOSTOR), now=10.0)
    assert impostor is not None and impostor.message == (
        f"a foreign publisher on /master/state: node /colpitts_master (GID {format_gid(IMPOSTOR)}), "
        f"not the run's own /colpitts_master, GID {format_gid(OWN)} (only /colpitts_master may publish there)"
    )
    other = identity.check(Endpoint("/master/state", "/intruder", OTHER), now=10.0)
    assert other is not None and other.message.startswith("a foreign publisher on /master/state: node /intruder (GID")


def test_an_unnamed_endpoint_waits_for_its_name_longer_while_the_topic_still_expects_a_publisher():
    waiting = PublisherIdentity({"/clock": {"/colpitts_master"}})
    assert waiting.check(Endpoint("/clock", "", UNNAMED), now=0.0) is None
    assert waiting.check(Endpoint("/clock", "", UNNAMED), now=UNNAMED_GRACE_S - 0.1) is None  # it may be the master
    late = waiting.check(Endpoint("/clock", "", UNNAMED), now=UNNAMED_GRACE_S)
    assert late is not None and "a node not named yet" in late.message and "still unnamed after 3.5 s" in late.message
    complete = PublisherIdentity({"/clock": {"/colpitts_master"}})
    complete.check(Endpoint("/clock", "/colpitts_master", OWN), now=0.0)
    assert complete.check(Endpoint("/clock", "", UNNAMED), now=1.0) is None
    assert complete.check(Endpoint("/clock", "", UNNAMED), now=1.0 + NAMING_GRACE_S) is not None  # cannot be ours
    # Named within the grace, it is judged by its name.
    named = PublisherIdentity({"/clock": {"/colpitts_master"}})
    assert named.check(Endpoint("/clock", "", OWN), now=0.0) is None
    assert named.check(Endpoint("/clock", "/colpitts_master", OWN), now=0.5) is None
    assert named.pinned == {"/clock": {"/colpitts_master": OWN}}


def test_every_expected_node_is_pinned_once_and_a_node_of_another_name_is_foreign():
    identity = PublisherIdentity({"/diagnostics": {"/colpitts_master", "/colpitts_slave"}})
    first = [Endpoint("/diagnostics", "/colpitts_master", OWN), Endpoint("/diagnostics", "/colpitts_slave", OTHER)]
    assert [identity.check(endpoint, now=0.0) for endpoint in first] == [None, None]
    assert [identity.check(endpoint, now=1.0) for endpoint in first] == [None, None]
    fake = identity.check(Endpoint("/diagnostics", "/heartbeat_fake", IMPOSTOR), now=1.0)
    assert fake is not None and "node /heartbeat_fake" in fake.message
    assert "(only /colpitts_master, /colpitts_slave may publish there)" in fake.message


def test_the_supervisor_pins_the_run_s_clock_publisher_names_a_foreign_one_and_takes_no_heartbeat_meanwhile(context):
    supervisor = SupervisorNode(recording=False)
    ring = [Node(name) for name in RING_NODES]  # the run's three heartbeat publishers; the master's /clock
    beat, *_ = (node.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS) for node in ring)
    ring[0].create_publisher(Clock, "/clock", CLOCK_QOS)
    nodes = [supervisor, *ring]
    spinner = Spinner([supervisor])

    def heartbeat(step: int) -> DiagnosticArray:
        values = [KeyValue(key="step", value=str(step))]
        return DiagnosticArray(status=[DiagnosticStatus(name="/colpitts_master", values=values)])

    try:
        spin_until(spinner, lambda: supervisor.count_publishers("/clock") == 1, timeout_s=5.0)
        assert supervisor.foreign_publisher() is None  # the snapshot: the master's /clock is the run's
        spin_until(spinner, lambda: supervisor._diagnostics.get_publisher_count() == 3, timeout_s=5.0)
        beat.publish(heartbeat(7))
        spin_until(spinner, lambda: supervisor.step_of("colpitts_master") == 7, timeout_s=5.0)
        nodes.append(fake := Node("heartbeat_fake"))
        fakes = fake.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        fake.create_publisher(Clock, "/clock", CLOCK_QOS)
        spin_until(spinner, lambda: supervisor._diagnostics.get_publisher_count() == 4, timeout_s=5.0)
        fakes.publish(heartbeat(900))  # "the master is at step 900": not taken, whoever sent it
        started = time.monotonic()
        while time.monotonic() - started < 0.3:
            spinner.spin_once(0.05)
        assert supervisor.step_of("colpitts_master") == 7
        spin_until(spinner, lambda: supervisor.foreign_publisher() is not None, timeout_s=5.0)
        found = supervisor.foreign_publisher()
    finally:
        spinner.close()
        for node in nodes:
            node.destroy_node()
    assert found.message.startswith("a foreign publisher on /")
    assert "node /heartbeat_fake (GID " in found.message
