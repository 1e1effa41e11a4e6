"""The recorder in this process: the publishers it sees on the recorded topics go to the bag's publishers channel,
the run's own pinned by GID and any other marked foreign, a second node of the same name included."""

from __future__ import annotations

import pytest
from in_process import spin_until
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from colpitts_analysis.bag import open_bag
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import CLOCK_QOS, CLOCK_TYPE, RECORDED_PUBLISHERS_CHANNEL, absolute_name
from colpitts_recorder.bag_writer import BagWriter
from colpitts_recorder.recorder_node import Recorder

pytestmark = pytest.mark.ros


def test_the_recorder_writes_the_run_s_publishers_and_marks_a_same_name_impostor(context, tmp_path):
    with BagWriter(tmp_path / "bag") as writer:
        recorder = Recorder(writer, topics={"/clock": (CLOCK_TYPE, CLOCK_QOS)})
        master = Node("colpitts_master")
        master.create_publisher(Clock, "/clock", CLOCK_QOS)
        nodes, spinner = [recorder, master], Spinner([recorder])
        try:
            spin_until(spinner, lambda: len(recorder._publishers_written) == 1, timeout_s=10.0)
            nodes.append(impostor := Node("colpitts_master"))
            impostor.create_publisher(Clock, "/clock", CLOCK_QOS)
            spin_until(spinner, lambda: len(recorder._publishers_written) == 2, timeout_s=10.0)
        finally:
            spinner.close()
            for node in nodes:
                node.destroy_node()
    channel = absolute_name(RECORDED_PUBLISHERS_CHANNEL)
    statuses = [status for _, message in open_bag(tmp_path / "bag").decoded(channel) for status in message.status]
    assert [(status.level, status.name, status.values[0].value) for status in statuses] == [
        (b"\x00", "/clock", "/colpitts_master"),
        (b"\x02", "/clock", "/colpitts_master"),
    ]
    own, foreign = statuses
    assert own.message == "the run's own /colpitts_master"
    assert foreign.message.startswith("a foreign publisher on /clock: node /colpitts_master (GID ")
    assert f"not the run's own /colpitts_master, GID {own.hardware_id}" in foreign.message
