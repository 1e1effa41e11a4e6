"""colpitts_graph.ring_node in this process: what a ring node is made with, and its log closed when it goes."""

from __future__ import annotations

import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from in_process import spin_until
from rclpy.node import Node
from std_msgs.msg import Float64

from colpitts_graph.heartbeat import Status
from colpitts_graph.node_support import ForeignPublisherError
from colpitts_graph.publish_log import STATE_RECORD, RecordReader, SegmentSource
from colpitts_graph.ring_node import RingNode
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import RING_QOS

pytestmark = pytest.mark.ros


class _Probe(RingNode):
    def __init__(self) -> None:
        super().__init__("ring_probe", STATE_RECORD, output_topic="probe/state", inputs={"probe/u": "driver"})

    def status(self) -> Status:
        return DiagnosticStatus.OK, "probing", {"step": 4}


def test_a_ring_node_has_the_ring_parameters_beats_and_closes_its_log(tmp_path):
    path = tmp_path / "probe.log"
    # The node's overrides as a container or the launcher gives them: global --ros-args of the process.
    rclpy.init(args=["--ros-args", "-p", f"publish_log:={path}", "-p", "rate_hz:=250.0", "-p", "min_subscribers:=3"])
    try:
        node, listener = _Probe(), Node("heartbeat_listener")
        beats: list[DiagnosticArray] = []
        listener.create_subscription(DiagnosticArray, "/diagnostics", beats.append, 10)
        nodes = [node, listener]
        spinner = Spinner(nodes)
        try:
            assert (node._h, node._min_subscribers) == (1 / 250.0, 3)
            rate, publish_log = node.describe_parameters(["rate_hz", "publish_log"])
            assert rate.read_only and publish_log.read_only
            spin_until(spinner, lambda: any(s.message == "probing" for b in beats for s in b.status), timeout_s=10)
            # The second record follows the first at once, so only closing the log writes it.
            node._log.append(time.perf_counter(), float("nan"), 7, 1.0, 2.0, 3.0)
            node._log.append(time.perf_counter(), float("nan"), 8, 4.0, 5.0, 6.0)
            nodes.append(intruder := Node("intruder"))
            intruder.create_publisher(Float64, "probe/u", RING_QOS)
            with pytest.raises(ForeignPublisherError, match="a foreign publisher on /probe/u: node /intruder"):
                spin_until(spinner, lambda: False, timeout_s=5.0)
        finally:
            spinner.close()
            for each in nodes:
                each.destroy_node()
        records = RecordReader(SegmentSource(path), STATE_RECORD).read()
        assert records["step"].tolist() == [7, 8] and records["z"].tolist() == [3.0, 6.0]
    finally:
        rclpy.shutdown()
