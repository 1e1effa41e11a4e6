"""colpitts_graph's spin loop, heartbeat and publish log, in this process: several nodes, one loop, real DDS."""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from in_process import spin_until
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Int64
from std_srvs.srv import Trigger

from colpitts_graph.heartbeat import Heartbeat
from colpitts_graph.publish_log import (
    BLOCK_RECORDS,
    CONTROL_RECORD,
    STATE_RECORD,
    PublishLog,
    RecordReader,
    SegmentSource,
    segment_path,
)
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, RING_QOS

pytestmark = pytest.mark.ros


class Relay(Node):
    """Answers every number on ``listen`` with number + 1 on ``say``, up to ``last``: two of them make a ring."""

    def __init__(self, name: str, listen: str, say: str, last: int) -> None:
        super().__init__(name)
        self.last, self.heard = last, []
        self.pub = self.create_publisher(Int64, say, RING_QOS)
        self.create_subscription(Int64, listen, self.on_number, RING_QOS)

    def on_number(self, msg: Int64) -> None:
        self.heard.append(msg.data)
        if msg.data < self.last:
            self.pub.publish(Int64(data=msg.data + 1))


def _wait_matched(spinner: Spinner, *publishers) -> None:
    spin_until(spinner, lambda: all(p.get_subscription_count() >= 1 for p in publishers))


def test_one_loop_spins_a_ring_of_nodes_and_still_serves_timers_and_services(context):
    ping = Relay("spinner_ping", "/spinner_test/b", "/spinner_test/a", last=20_000)
    pong = Relay("spinner_pong", "/spinner_test/a", "/spinner_test/b", last=20_000)
    ticks, answered = [], []
    pong.create_timer(0.05, lambda: ticks.append(time.monotonic()))
    pong.create_service(Trigger, "~/poke", lambda req, res: (answered.append(1), res)[1])
    client = ping.create_client(Trigger, "/spinner_pong/poke")
    spinner = Spinner([ping, pong])
    try:
        _wait_matched(spinner, ping.pub, pong.pub)
        spin_until(spinner, client.service_is_ready)
        ping.pub.publish(Int64(data=0))  # the ring now feeds itself: every message answered at once
        future = client.call_async(Trigger.Request())
        spin_until(spinner, lambda: future.done() and len(ticks) >= 3)
        assert pong.heard[-1] < 20_000, "the ring finished before the timer and the service were served"
        spin_until(spinner, lambda: pong.heard[-1] == 20_000)
    finally:
        spinner.close()
        ping.destroy_node()
        pong.destroy_node()
    # Every number once, in order, in both directions: no message lost or doubled by the sweeps.
    assert ping.heard == list(range(1, 20_000, 2)) and pong.heard == list(range(0, 20_001, 2))
    assert answered == [1]


class Alarm(Node):
    """A node that wants to be woken at a time (as the master's pacing is)."""

    def __init__(self, at: float) -> None:
        super().__init__("spinner_alarm")
        self.at: float | None = at
        self.woken: float | None = None

    def next_deadline(self) -> float | None:
        return self.at

    def on_deadline(self) -> None:
        self.woken, self.at = time.perf_counter(), None


def test_a_node_is_woken_at_its_deadline_not_at_the_poll(context):
    due = time.perf_counter() + 0.3
    alarm = Alarm(due)
    spinner = Spinner([alarm])
    try:
        while alarm.woken is None and time.perf_counter() < due + 5:
            spinner.spin_once(10.0)  # the wait is cut short by the deadline, not by this timeout
    finally:
        spinner.close()
        alarm.destroy_node()
    assert alarm.woken is not None and due <= alarm.woken < due + 0.1


def test_one_wake_up_takes_every_queued_message(context):
    # One node: no sweep after the wake-up, so only taking every queued message of a ready subscription gets all.
    node = Relay("spinner_single", "/spinner_test/single", "/spinner_test/unused", last=-1)
    pub = node.create_publisher(Int64, "/spinner_test/single", RING_QOS)
    spinner = Spinner([node])
    try:
        _wait_matched(spinner, pub)
        for k in range(50):
            pub.publish(Int64(data=k))
        time.sleep(0.1)  # in the reader's queue on publish (intra-process); a margin all the same
        spinner.spin_once(1.0)
    finally:
        spinner.close()
        node.destroy_node()
    assert node.heard == list(range(50))


def test_a_timer_is_called_once_per_period_not_once_per_wake_up(context):
    node = Node("spinner_timer")
    calls = []
    node.create_timer(0.05, lambda: calls.append(time.monotonic()))
    spinner = Spinner([node])
    try:
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            spinner.spin_once(0.0)  # thousands of wake-ups, ten periods
    finally:
        spinner.close()
        node.destroy_node()
    assert 7 <= len(calls) <= 11


def test_a_service_alone_is_served(context):
    server, caller = Node("spinner_server"), Node("spinner_caller")
    server.create_service(Trigger, "~/ask", lambda req, res: setattr(res, "message", "answered") or res)
    client = caller.create_client(Trigger, "/spinner_server/ask")
    spinner = Spinner([server, caller])
    try:
        spin_until(spinner, client.service_is_ready, timeout_s=5.0)
        future = client.call_async(Trigger.Request())
        spin_until(spinner, future.done, timeout_s=5.0)
    finally:
        spinner.close()
        server.destroy_node()
        caller.destroy_node()
    assert future.result().message == "answered"


def test_spin_returns_at_the_poll_once_stop_is_true(context):
    idle = Node("spinner_idle")  # nothing wakes the wait: stop() is seen at the poll
    spinner = Spinner([idle])
    stop_at = time.monotonic() + 0.2
    try:
        spinner.spin(stop=lambda: time.monotonic() >= stop_at, poll_s=0.05)
        stopped_after = time.monotonic() - stop_at
    finally:
        spinner.close()
        idle.destroy_node()
    assert stopped_after < 0.1


def test_spin_returns_once_the_context_is_shut_down():
    rclpy.init()
    try:
        node = Node("spinner_shut_down")
        node.create_timer(0.1, rclpy.shutdown)
        spinner = Spinner([node])
        started = time.monotonic()
        try:
            spinner.spin(stop=lambda: time.monotonic() - started > 5.0, poll_s=0.05)
        finally:
            spinner.close()
            node.destroy_node()
        assert time.monotonic() - started < 1.0
    finally:
        rclpy.try_shutdown()


def test_heartbeat_names_the_node_and_reports_its_values(context):
    beating = Node("heartbeat_test_node")
    Heartbeat(beating, lambda: (DiagnosticStatus.WARN, "waiting", {"step": 7, "enabled": False}))
    listener = Node("heartbeat_listener")
    got: list[DiagnosticArray] = []
    listener.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, got.append, DIAGNOSTICS_QOS)
    spinner = Spinner([beating, listener])
    try:
        started = time.monotonic()
        spin_until(spinner, lambda: len(got) >= 3)
        elapsed = time.monotonic() - started
    finally:
        spinner.close()
        beating.destroy_node()
        listener.destroy_node()
    status = got[-1].status[0]
    assert status.name == "/heartbeat_test_node" and status.message == "waiting"
    assert status.level == DiagnosticStatus.WARN
    assert {kv.key: kv.value for kv in status.values} == {"step": "7", "enabled": "False"}
    assert elapsed < 3.0  # 10 per second, not one in a while


def test_publish_log_round_trip_with_blocks_and_an_unflushed_tail(context, tmp_path):
    path = tmp_path / "log.bin"
    node = Node("publish_log_test", parameter_overrides=[Parameter("publish_log", value=str(path))])
    log = PublishLog(node, STATE_RECORD)
    reader = RecordReader(SegmentSource(path), STATE_RECORD)
    n = BLOCK_RECORDS + 10
    start = time.perf_counter()
    for k in range(n):  # published times within one flush period: only the full block is on disk
        log.append(start, np.nan, k, 1.0 * k, 2.0 * k, 3.0 * k)
    assert reader.read()["step"].tolist() == list(range(BLOCK_RECORDS))
    log.close()
    tail = reader.read()
    assert tail["step"].tolist() == list(range(BLOCK_RECORDS, n)) and tail["z"][-1] == 3.0 * (n - 1)
    with segment_path(path, 0).open("ab") as file:  # a record being written: not read until it is whole
        file.write(b"\0" * (STATE_RECORD.itemsize - 1))
        file.flush()
        assert len(reader.read()) == 0
        file.write(b"\0")
    assert len(reader.read()) == 1
    node.destroy_node()


def test_publish_log_flushes_once_the_flush_period_has_passed(context, tmp_path):
    path = tmp_path / "control.bin"
    node = Node("publish_log_test2", parameter_overrides=[Parameter("publish_log", value=str(path))])
    log = PublishLog(node, CONTROL_RECORD)
    reader = RecordReader(SegmentSource(path), CONTROL_RECORD)
    log.append(time.perf_counter(), 0, 0, 0.5, True, 0.1, 0.0, 2.0)
    assert len(reader.read()) == 0
    log.append(time.perf_counter() + 1.0, 1, 1, 0.25, False, 0.1, 0.0, 2.0)  # published a second later
    records = reader.read()
    assert records["u"].tolist() == [0.5, 0.25] and records["enabled"].tolist() == [True, False]
    log.close()
    node.destroy_node()
