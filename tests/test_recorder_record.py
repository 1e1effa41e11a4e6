"""The recorder as a process over real DDS, fed by this test's publishers: SIGINT/SIGTERM, SIGKILL + recover, play.

Nothing here waits a fixed time: every wait polls a condition with a generous deadline.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from colpitts_graph.topics import CLOCK_QOS, RECORDER_NODE, RING_QOS
from colpitts_msgs.msg import ControlInput, OscillatorState, ParameterEstimates, SyncError
from colpitts_recorder.message_definitions import full_text
from colpitts_recorder.metadata import read_metadata
from colpitts_recorder.recover import Salvage, recover, salvage_records

pytestmark = pytest.mark.ros

N = 400  # steps; 4 messages each
CONTROL_TOPIC = "/controller/u"
TOPICS = ("/clock", "/master/state", "/slave/state", CONTROL_TOPIC)
SHORT = b"\x00\x01\x00\x00"  # a CDR header and nothing else


class Feeder(Node):
    """Publishes a fake run with the graph's topics, types and QoS; also a subscriber for play."""

    def __init__(self) -> None:
        super().__init__("bag_test_feeder")
        self.pubs = {
            "/clock": self.create_publisher(Clock, "/clock", CLOCK_QOS),
            "/master/state": self.create_publisher(OscillatorState, "/master/state", RING_QOS),
            "/slave/state": self.create_publisher(OscillatorState, "/slave/state", RING_QOS),
            CONTROL_TOPIC: self.create_publisher(ControlInput, CONTROL_TOPIC, RING_QOS),
        }
        # The controller's sync_error and (under the paper's law, silent) estimates publishers, which publish only
        # while they have subscribers: the recorder is ready once every topic it records has a publisher matched.
        self.sync_error = self.create_publisher(SyncError, "/sync_error", RING_QOS)
        self.estimates = self.create_publisher(ParameterEstimates, "/controller/estimates", RING_QOS)
        self.ready = self.create_client(Trigger, f"/{RECORDER_NODE}/ready")

    def publish_run(self, n: int, first: int = 0) -> None:
        for k in range(first, first + n):
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(k * 1_000_000, 10**9)
            self.pubs["/clock"].publish(clock)
            for topic, x in (("/master/state", 1.0), ("/slave/state", -1.0)):
                msg = OscillatorState(step=k, t=k * 1e-3, x=x * k, y=0.5, z=0.25)
                msg.header.stamp = clock.clock
                self.pubs[topic].publish(msg)
            control = ControlInput(step=k, t=k * 1e-3, u=0.1 * k, enabled=k >= N // 2, k1=0.0, k3=2.5)
            control.header.stamp = clock.clock
            self.pubs[CONTROL_TOPIC].publish(control)
        for publisher in self.pubs.values():
            assert publisher.wait_for_all_acked(Duration(seconds=20))


@pytest.fixture(scope="module")
def ros():
    rclpy.init()
    node = Feeder()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()


def _until(executor, condition, timeout=120.0, what="condition"):  # a loaded machine starts a process slowly
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.05)


def _start_recorder(bag: Path, ros) -> subprocess.Popen:
    node, executor = ros
    process = subprocess.Popen(
        [sys.executable, "-m", "colpitts_recorder", str(bag)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:  # a recorder left running would be "another graph" to every later launcher on this domain
        _until(executor, node.ready.service_is_ready, what="the recorder's ~/ready service")
        deadline = time.monotonic() + 120
        while True:
            future = node.ready.call_async(Trigger.Request())
            _until(executor, future.done, what="a ~/ready answer")
            if future.result().success:
                break
            assert time.monotonic() < deadline, future.result().message
        _until(
            executor,
            lambda: all(p.get_subscription_count() >= 1 for p in node.pubs.values()),
            what="our publishers to match the recorder",
        )
    except BaseException:
        process.kill()
        process.communicate(timeout=30)
        raise
    return process


def _stop(process: subprocess.Popen, signum: int) -> tuple[int, str]:
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    return process.returncode, err


@pytest.fixture(scope="module")
def recorded(ros, tmp_path_factory):
    bag = tmp_path_factory.mktemp("rec") / "run"
    process = _start_recorder(bag, ros)
    node = ros[0]
    node.publish_run(N // 2)
    node.sync_error.publish(SHORT)  # rclpy's raw publish: serialized bytes that are no SyncError
    node.publish_run(N - N // 2, first=N // 2)
    assert node.sync_error.wait_for_all_acked(Duration(seconds=20))
    code, err = _stop(process, signal.SIGINT)
    assert code == 0 and "Traceback" not in err, err
    return bag


def test_sigint_finishes_the_bag_with_every_message(recorded):
    metadata = read_metadata(recorded)
    counts = {t.name: t.message_count for t in metadata.topics}
    assert {t: counts[t] for t in TOPICS} == dict.fromkeys(TOPICS, N)
    assert metadata.message_count == sum(counts.values())  # /parameter_events may add a few
    offered = next(t for t in metadata.topics if t.name == "/master/state").offered_qos_profiles
    assert offered and offered[0]["reliability"] == "reliable" and offered[0]["durability"] == "volatile"


def test_both_readers_agree_with_what_was_published(recorded):
    with AnyReader([recorded]) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        master = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages([by_topic["/master/state"]])]
    assert sorted(m.step for m in master) == list(range(N))
    assert all(m.x == float(m.step) for m in master)
    path = recorded / read_metadata(recorded).relative_file_paths[0]
    controls = [m for m in read_ros2_messages(str(path), topics=[CONTROL_TOPIC])]
    assert sorted(m.ros_msg.step for m in controls) == list(range(N))
    assert all(m.ros_msg.u == pytest.approx(0.1 * m.ros_msg.step) for m in controls)
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    schemas = {s.name: s for s in summary.schemas.values()}
    assert schemas["colpitts_msgs/msg/ControlInput"].data.decode() == full_text("colpitts_msgs/msg/ControlInput")
    assert summary.statistics.message_count == read_metadata(recorded).message_count


def test_log_times_are_the_stamps_and_publish_times_the_wall_clock(recorded):
    path = recorded / read_metadata(recorded).relative_file_paths[0]
    now = time.time_ns()
    counts = dict.fromkeys(TOPICS, 0)
    for message in read_ros2_messages(str(path), topics=list(TOPICS)):
        stamp = message.ros_msg.clock if message.channel.topic == "/clock" else message.ros_msg.header.stamp
        # The recorder takes a topic's messages in bursts: the latest /clock would be another step's time.
        assert message.log_time_ns == stamp.sec * 10**9 + stamp.nanosec, message.channel.topic
        assert abs(message.publish_time_ns - now) < 3600 * 10**9  # a DDS source timestamp
        counts[message.channel.topic] += 1
    assert counts == dict.fromkeys(TOPICS, N)


def test_sigterm_finishes_the_bag_too(ros, tmp_path):
    node, executor = ros
    process = _start_recorder(tmp_path / "term", ros)
    node.publish_run(50)
    counts = node.create_client(Trigger, f"/{RECORDER_NODE}/counts")

    def all_written() -> bool:
        future = counts.call_async(Trigger.Request())
        _until(executor, future.done, what="a ~/counts answer")
        return all(json.loads(future.result().message)[t] == 50 for t in TOPICS)

    _until(executor, all_written, what="~/counts to show every message")
    node.destroy_client(counts)
    code, err = _stop(process, signal.SIGTERM)
    assert code == 0, err
    counts = {t.name: t.message_count for t in read_metadata(tmp_path / "term").topics}
    assert counts["/master/state"] == 50


def test_sigkill_then_recover_keeps_the_flushed_chunks(ros, tmp_path):
    node, executor = ros
    bag = tmp_path / "killed"
    process = _start_recorder(bag, ros)
    node.publish_run(N)
    mcap = next(bag.glob("*.mcap"))

    def flushed() -> int:
        salvage = Salvage()
        return sum(1 for channel, _ in salvage_records(mcap, salvage) if channel.topic in TOPICS)

    _until(executor, lambda: flushed() == 4 * N, what="the recorder to flush every message")  # ~0.25 s period
    process.kill()
    process.communicate(timeout=30)
    assert not (bag / "metadata.yaml").exists()
    result = recover(bag, tmp_path / "saved")
    assert {t: result.kept[t] for t in TOPICS} == dict.fromkeys(TOPICS, N)
    assert read_metadata(tmp_path / "saved").message_count == result.total
    with AnyReader([tmp_path / "saved"]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections}["/slave/state"] == N


def test_play_onto_topics_with_a_live_publisher_is_refused_naming_it(ros, recorded):
    done = subprocess.run(
        [sys.executable, "-m", "colpitts_analysis", "play", str(recorded), "--topics", "/master/state", "/clock"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and done.stdout == ""
    [line] = done.stderr.strip().splitlines()
    # Named, or (discovery names a node a second or two after its publishers) not yet: refused either way.
    assert line.startswith("colpitts_analysis: error: /master/state has a live publisher (")
    assert "(/bag_test_feeder)" in line or "(a node not discovered by name yet)" in line
    assert line.endswith("or --force")


def test_play_into_a_subscriber(ros, recorded):
    node, executor = ros
    got: dict[str, list[int]] = {"/master/state": [], CONTROL_TOPIC: []}
    subs = [
        node.create_subscription(
            OscillatorState, "/master/state", lambda m: got["/master/state"].append(m.step), RING_QOS
        ),
        node.create_subscription(ControlInput, CONTROL_TOPIC, lambda m: got[CONTROL_TOPIC].append(m.step), RING_QOS),
    ]
    player = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "colpitts_analysis",
            "play",
            str(recorded),
            "--rate",
            "2",
            "--topics",
            "/master/state",
            CONTROL_TOPIC,
            "/clock",
            "--json",
            "--wait-for",
            "/master/state",
            CONTROL_TOPIC,
            "--force",  # the feeder's publishers of the same topics are still alive
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _until(
            executor,
            lambda: len(got["/master/state"]) >= N and len(got[CONTROL_TOPIC]) >= N,
            timeout=60,
            what="the played messages",
        )
        out, err = player.communicate(timeout=60)
    finally:
        player.kill()
        for sub in subs:
            node.destroy_subscription(sub)
    assert player.returncode == 0, err
    assert got["/master/state"] == list(range(N))  # in the recorded order, none lost
    assert sorted(got[CONTROL_TOPIC]) == list(range(N))
    assert json.loads(out)["sent"] == {"/master/state": N, CONTROL_TOPIC: N, "/clock": N}


def test_a_four_byte_message_on_sync_error_is_recorded_as_it_came(recorded):
    # The recording of the fixture got one raw publish of 4 bytes on /sync_error amid the run: before, the recorder
    # died of it (struct.error, exit 1, a bag cut short); every test of that bag holds with it.
    metadata = read_metadata(recorded)
    assert {t.name: t.message_count for t in metadata.topics}["/sync_error"] == 1
    assert json.loads(metadata.custom_data["unplaced"]) == {"/sync_error": 1}
    with AnyReader([recorded]) as reader:
        [(log_time, raw)] = [(t, bytes(raw)) for c, t, raw in reader.messages() if c.topic == "/sync_error"]
    assert raw == SHORT
    assert log_time in {k * 10**6 for k in range(N)}  # at the latest /clock the recorder had taken
