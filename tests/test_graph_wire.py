"""The ring in this process, as seen on the wire: a subscriber that deserializes as any rclpy subscriber does
receives every message of every ring topic and of /clock, with exactly the values the nodes logged (they publish
CDR bytes, colpitts_graph.cdr).
"""

from __future__ import annotations

import math
import struct

import pytest
import rclpy
from in_process import spin_until
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger

from backstepping_controller.controller_node import ControllerNode
from colpitts_graph.publish_log import CONTROL_RECORD, MASTER_RECORD, STATE_RECORD, RecordReader, SegmentSource
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import (
    CLOCK_QOS,
    CLOCK_TOPIC,
    CONTROL_TOPIC,
    MASTER_STATE_TOPIC,
    RING_QOS,
    SLAVE_STATE_TOPIC,
    SYNC_ERROR_TOPIC,
)
from colpitts_master.master_node import MasterNode
from colpitts_msgs.msg import ControlInput, OscillatorState, SyncError
from colpitts_slave.slave_node import SlaveNode

pytestmark = pytest.mark.ros

STEPS = 300
H = 1e-3


def _bits(values) -> list[bytes]:
    return [struct.pack("<d", v) for v in values]


def _stamp(msg, k: int) -> bool:
    return (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(round(k * H * 1e9), 10**9)


def test_a_plain_subscriber_receives_every_ring_message_with_the_logged_values(tmp_path):
    logs = {name: tmp_path / f"{name}.log" for name in ("colpitts_master", "colpitts_slave", "backstepping_controller")}
    params = tmp_path / "params.yaml"
    # One params file per node name, so that each node gets its own log; the master's run length on top.
    params.write_text(
        "".join(
            f"{name}:\n  ros__parameters:\n    publish_log: '{path}'\n    rate_hz: {1 / H}\n"
            + (f"    rtf: 0.0\n    steps: {STEPS}\n" if name == "colpitts_master" else "")
            for name, path in logs.items()
        )
    )
    rclpy.init(args=["--ros-args", "--params-file", str(params)])
    try:
        master, slave, controller, listener = MasterNode(), SlaveNode(), ControllerNode(), Node("plain_listener")
        received: dict[str, list] = {topic: [] for topic in (MASTER_STATE_TOPIC, SLAVE_STATE_TOPIC, CONTROL_TOPIC)}
        received[SYNC_ERROR_TOPIC] = []
        types = {MASTER_STATE_TOPIC: OscillatorState, SLAVE_STATE_TOPIC: OscillatorState}
        types |= {CONTROL_TOPIC: ControlInput, SYNC_ERROR_TOPIC: SyncError}
        for topic, msg_type in types.items():
            listener.create_subscription(msg_type, topic, received[topic].append, RING_QOS)
        clocks: list[Clock] = []
        listener.create_subscription(Clock, CLOCK_TOPIC, clocks.append, CLOCK_QOS)
        nodes = [master, slave, controller, listener]
        spinner = Spinner(nodes)
        try:
            controller.on_enable(SetBool.Request(data=True), SetBool.Response())
            spin_until(spinner, lambda: slave.on_start(Trigger.Request(), Trigger.Response()).success, timeout_s=20)
            spin_until(spinner, lambda: master.on_start(Trigger.Request(), Trigger.Response()).success, timeout_s=20)
            spin_until(spinner, lambda: len(received[SLAVE_STATE_TOPIC]) > STEPS, timeout_s=60)
            spin_until(spinner, lambda: len(received[SYNC_ERROR_TOPIC]) >= STEPS, timeout_s=10)
        finally:
            spinner.close()
            for node in nodes:
                node.destroy_node()
    finally:
        rclpy.shutdown()

    for topic, who, frame_id, record in (
        (MASTER_STATE_TOPIC, "colpitts_master", "master", MASTER_RECORD),
        (SLAVE_STATE_TOPIC, "colpitts_slave", "slave", STATE_RECORD),
    ):
        logged = RecordReader(SegmentSource(logs[who]), record).read()
        msgs = received[topic]
        assert [m.step for m in msgs] == logged["step"].tolist() == list(range(len(msgs)))
        assert all(m.header.frame_id == frame_id and _stamp(m, m.step) and m.t == m.step * H for m in msgs)
        for axis in "xyz":
            assert _bits(getattr(m, axis) for m in msgs) == _bits(logged[axis].tolist())
    # /clock: t_k of every M_k, published just before it.
    assert [(c.clock.sec, c.clock.nanosec) for c in clocks[: len(received[MASTER_STATE_TOPIC])]] == [
        divmod(round(m.step * H * 1e9), 10**9) for m in received[MASTER_STATE_TOPIC]
    ]
    logged = RecordReader(SegmentSource(logs["backstepping_controller"]), CONTROL_RECORD).read()
    controls = received[CONTROL_TOPIC]
    assert [m.step for m in controls] == logged["step"].tolist() == list(range(len(controls)))
    assert all(m.header.frame_id == "controller" and _stamp(m, m.step) and m.t == m.step * H for m in controls)
    assert [m.enabled for m in controls] == logged["enabled"].tolist() == [True] * len(controls)
    for name in ("u", "k1", "k2", "k3"):
        assert _bits(getattr(m, name) for m in controls) == _bits(logged[name].tolist())
    assert any(m.u != 0.0 for m in controls)
    masters = {m.step: m for m in received[MASTER_STATE_TOPIC]}
    slaves = {m.step: m for m in received[SLAVE_STATE_TOPIC]}
    for e in received[SYNC_ERROR_TOPIC]:
        m, s = masters[e.step], slaves[e.step]
        assert e.header.frame_id == "controller" and _stamp(e, e.step)
        assert _bits((e.e1, e.e2, e.e3)) == _bits((m.x - s.x, m.y - s.y, m.z - s.z))
        assert e.norm == math.hypot(e.e1, e.e2, e.e3)
