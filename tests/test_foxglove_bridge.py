"""The live view: the bridge node in this process against a publisher and a WebSocket client, the launcher's
--foxglove (a port in use, one run watched and recorded), and the ready layout docs/foxglove/colpitts.json."""

from __future__ import annotations

import concurrent.futures
import contextlib
import faulthandler
import json
import re
import socket
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from types import SimpleNamespace

import pytest
import rclpy
from foxglove_client import Received, decode, foxglove_client, receive, subscribe
from mcap_ros2.reader import read_ros2_messages
from node_processes import PRIVATE_DOMAIN
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.protocol import State
from websockets.sync.client import ClientConnection

from colpitts_bringup import launcher
from colpitts_bringup.node_arguments import node_specs
from colpitts_core.cli_support import run_main
from colpitts_foxglove.bridge_node import AHEAD, UNREADABLE, FoxgloveBridge
from colpitts_graph.node_support import set_stamp
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import CLOCK_TOPIC, CLOCK_TYPE, RECORDED_TOPICS, RING_QOS, VIEWED_TOPICS, absolute_name
from colpitts_msgs.msg import ControlInput, OscillatorState, ParameterEstimates, SyncError
from colpitts_recorder.message_definitions import message_class, message_definition
from colpitts_recorder.metadata import read_metadata

pytestmark = pytest.mark.ros

LAYOUT = Path(__file__).resolve().parents[1] / "docs" / "foxglove" / "colpitts.json"
TIMEOUT_S = 30.0
VIEWED = {absolute_name(topic): type_name for topic, type_name in VIEWED_TOPICS.items()}


def _stamp_ns(message) -> int:
    return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec


@pytest.fixture
def bridge(request: pytest.FixtureRequest) -> Iterator[tuple[FoxgloveBridge, Node]]:
    """The bridge in this process (port 0, 100 Hz, and the parameters a test gives as its ``param``) and a node
    of the test's own."""
    parameters = {"port": 0, "forward_rate_hz": 100.0, **getattr(request, "param", {})}
    rclpy.init(args=["--ros-args", *(a for name, value in parameters.items() for a in ("-p", f"{name}:={value}"))])
    node, feeder = FoxgloveBridge(), Node("foxglove_feeder")
    try:
        yield node, feeder
    finally:
        feeder.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown()


def _message(topic: str, k: int, h: float) -> OscillatorState | ControlInput | SyncError | ParameterEstimates | Clock:
    """Step k of ``topic`` at h, stamped with t_k, with a value that names its step (/clock: t_k)."""
    if topic == CLOCK_TOPIC:
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(round(k * h * 1e9), 10**9)
        return message
    if topic == "/controller/u":
        message = ControlInput(step=k, t=k * h, u=0.5 * k)
    elif topic == "/sync_error":
        message = SyncError(step=k, t=k * h, e1=-float(k))
    elif topic == "/controller/estimates":
        message = ParameterEstimates(step=k, t=k * h, a_hat=float(k))
    else:
        message = OscillatorState(step=k, t=k * h, x=float(k))
    set_stamp(message.header, k * h)
    return message


def _matched_publishers(node: FoxgloveBridge, feeder: Node) -> dict[str, Publisher]:
    """The feeder's publishers of /clock and the viewed topics, once the bridge's subscriptions matched them and
    every channel has a client subscribed."""
    types = {CLOCK_TOPIC: CLOCK_TYPE, **VIEWED}
    publishers = {t: feeder.create_publisher(message_class(n), t, RING_QOS) for t, n in types.items()}
    deadline = time.monotonic() + TIMEOUT_S
    while not all(f.channel.has_sinks() for f in node.forwarders.values()) or not all(
        p.get_subscription_count() for p in publishers.values()
    ):
        assert time.monotonic() < deadline, "the client's subscriptions or the bridge's did not match"
        time.sleep(0.01)
    return publishers


def _feed(node: FoxgloveBridge, publishers: dict[str, Publisher], messages: Iterable[tuple[str, object]]) -> None:
    """Publish (topic, message or serialized bytes) in order, the bridge spinning after every 200."""
    spinner = Spinner([node])
    try:
        for i, (topic, message) in enumerate(messages):
            publishers[topic].publish(message)
            if i % 200 == 199:
                spinner.spin_once(0.0)
        spinner.spin_once(0.0)
    finally:
        spinner.close()


def _sync_errors(n: int, h: float, *, extra: dict[int, object] | None = None) -> list[tuple[str, object]]:
    """(topic, message) of /clock and /sync_error for steps 0..n-1, with ``extra[k]`` on /sync_error after step k."""
    messages: list[tuple[str, object]] = []
    for k in range(n):
        messages += [(CLOCK_TOPIC, _message(CLOCK_TOPIC, k, h)), ("/sync_error", _message("/sync_error", k, h))]
        if extra and k in extra:
            messages.append(("/sync_error", extra[k]))
    return messages


def _steps(received: list[Received]) -> dict[str, list[int]]:
    steps = defaultdict(list)
    for r in received:
        steps[r.topic].append(r.message.step)
    return steps


def test_the_server_advertises_ros2msg_cdr_and_forwards_decimated_decodable_messages(bridge):
    node, feeder = bridge
    with foxglove_client(node.port, topics=VIEWED, timeout_s=TIMEOUT_S) as (client, channels):
        assert {c["topic"]: c["schemaName"] for c in channels.values()} == VIEWED
        for channel in channels.values():
            assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg")
            assert channel["schema"] == message_definition(channel["schemaName"]).text  # the full text, as in bags
        subscribe(client, channels)
        publishers = _matched_publishers(node, feeder)
        h, n = 1e-3, 1000  # 1 kHz for a second of sim time, forwarded at 100 Hz
        _feed(node, publishers, ((t, _message(t, k, h)) for k in range(n) for t in (CLOCK_TOPIC, *VIEWED)))
        received = receive(client, channels, quiet_s=1.0)
    by_topic = defaultdict(list)
    for r in received:
        assert r.log_time_ns == _stamp_ns(r.message)  # as in the bags: log time = stamp
        by_topic[r.topic].append(r.message)
    assert set(by_topic) == set(VIEWED)
    for topic, messages in by_topic.items():
        assert [m.step for m in messages] == list(range(0, n, 10)), topic  # the first of every 10 ms of sim time
    assert [m.x for m in by_topic["/master/state"]] == [float(k) for k in range(0, n, 10)]
    assert [m.e1 for m in by_topic["/sync_error"]] == [-float(k) for k in range(0, n, 10)]


def test_a_message_whose_stamp_cannot_be_read_is_counted_and_logged_once_and_the_view_goes_on(bridge, capfd):
    node, feeder = bridge
    h, n = 1e-3, 200
    negative = _message("/sync_error", 0, h)
    negative.header.stamp.sec = -1
    unreadable = {50: b"\x00\x01\x00\x00", 120: negative}  # 4 bytes, as in the issue; a stamp before 1970
    with foxglove_client(node.port, topics=VIEWED, timeout_s=TIMEOUT_S) as (client, channels):
        subscribe(client, channels)
        publishers = _matched_publishers(node, feeder)
        _feed(node, publishers, _sync_errors(n, h, extra=unreadable))
        received = receive(client, channels, quiet_s=1.0)
    assert _steps(received) == {"/sync_error": list(range(0, n, 10))}
    assert node.forwarders["/sync_error"].skipped == {UNREADABLE: 2}
    logged = capfd.readouterr().err
    assert logged.count(UNREADABLE) == 1, logged
    assert "/sync_error: a message with no readable stamp (4 bytes) is not forwarded" in logged


def test_messages_stamped_far_ahead_of_the_clock_do_not_stop_the_channel_nor_does_a_clock_gone_back(bridge):
    node, feeder = bridge
    h, n = 2e-3, 1500  # 3 s of sim time at 500 Hz, forwarded at 100 Hz: every 5th step
    absurd = _message("/sync_error", 0, h)
    absurd.header.stamp.sec = 2**31 - 1
    with foxglove_client(node.port, topics=VIEWED, timeout_s=TIMEOUT_S) as (client, channels):
        subscribe(client, channels)
        publishers = _matched_publishers(node, feeder)
        _feed(
            node, publishers, _sync_errors(n, h, extra=dict.fromkeys((100, 101, 102), absurd))
        )  # three, as in the issue
        # Then a new run from t = 0 (a bridge that stayed): its clock goes back.
        _feed(node, publishers, _sync_errors(100, h))
        received = receive(client, channels, quiet_s=1.0)
    assert _steps(received) == {"/sync_error": list(range(0, n, 5)) + list(range(0, 100, 5))}
    assert node.forwarders["/sync_error"].skipped == {AHEAD: 3}


def _forward_sync_errors(node: FoxgloveBridge, steps: range, h: float) -> None:
    """The serialized /sync_error of ``steps`` straight into the bridge's callbacks, its clock at each step."""
    for k in steps:
        node.clock.update(serialize_message(_message(CLOCK_TOPIC, k, h)))
        node.forwarders["/sync_error"].forward(serialize_message(_message("/sync_error", k, h)))


def _wait_for(condition: Callable[[], bool], what: str) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


def _subscribed(node: FoxgloveBridge, client: ClientConnection, channels: dict[int, dict], k: int, h: float) -> int:
    """Subscribe ``client`` and forward /sync_error steps k, k + 1, ... until it receives one (so its subscription
    is in place); the next step to forward."""
    subscribe(client, channels)
    while True:
        _forward_sync_errors(node, range(k, k + 1), h)
        k += 1
        if receive(client, channels, quiet_s=0.1):
            return k


@pytest.mark.parametrize("bridge", [{"max_clients": 2}], indirect=True)
def test_a_client_beyond_max_clients_is_refused_with_503_and_the_first_ones_still_receive(bridge):
    node, _ = bridge
    h = 0.01  # every step its own 10-ms period: all forwarded
    with contextlib.ExitStack() as clients:
        first = [clients.enter_context(foxglove_client(node.port, topics=VIEWED, timeout_s=TIMEOUT_S)) for _ in "ab"]
        with pytest.raises(InvalidStatus) as refused, foxglove_client(node.port, topics=(), timeout_s=TIMEOUT_S):
            pass
        assert refused.value.response.status_code == 503
        assert b"2 clients are connected, the most this live view serves at once" in refused.value.response.body
        assert (node.viewers, node.refused_viewers) == (2, 1)
        k = 0
        for client, channels in first:
            k = _subscribed(node, client, channels, k, h)
        for client, channels in first:
            receive(client, channels, quiet_s=0.1)
        _forward_sync_errors(node, range(k, k + 50), h)
        for client, channels in first:
            assert _steps(receive(client, channels, quiet_s=1.0)) == {"/sync_error": list(range(k, k + 50))}
    _wait_for(lambda: node.viewers == 0, "the clients to leave")
    with foxglove_client(node.port, topics=VIEWED, timeout_s=TIMEOUT_S):  # a place is free again
        assert node.viewers == 1


def test_a_client_that_never_reads_holds_up_nobody_and_loses_its_oldest_messages(bridge):
    node, _ = bridge
    # Each client's own subscription is in place before the feed: the server takes each client's subscribe in its
    # own time, and a channel ``has_sinks`` once any client subscribed. (Issue 17: waiting for that alone, under
    # load the feed began before the server took the reader's subscribe; the reader never got the first steps and
    # waited for a count it could not reach.) The reader subscribes once the silent client's subscription is in,
    # so that the test always meets that order; each is proved by a message it receives.
    with (
        foxglove_client(node.port, topics=VIEWED, timeout_s=TIMEOUT_S) as (silent, silent_channels),
        foxglove_client(node.port, topics=VIEWED, timeout_s=TIMEOUT_S) as (reader, channels),
    ):
        h = 0.01  # every step its own 10-ms period: all forwarded
        first = _subscribed(node, silent, silent_channels, 0, h)  # and then the silent client never reads
        first = _subscribed(node, reader, channels, first, h)
        # Each message 8 kB (a long frame_id): 24 MB in all, more than a client's queue (MESSAGE_BACKLOG messages:
        # 8 MB) and its sockets (4-5 MB) hold.
        n, batch = 3000, 100
        steps = range(first, first + n)
        messages = []
        for k in steps:
            message = _message("/sync_error", k, h)
            message.header.frame_id = "x" * 8000
            messages.append(serialize_message(message))
        received: list[int] = []  # the reader's steps, from the feed's (the newest, steps[-1], is never dropped)

        def read() -> None:
            while not received or received[-1] < steps[-1]:
                try:
                    frame = reader.recv(timeout=TIMEOUT_S)
                except TimeoutError:
                    faulthandler.dump_traceback(all_threads=True)  # where each thread of the relay was
                    raise AssertionError(
                        f"the reader got {len(received)} of the steps {first}..{steps[-1]} (the last "
                        f"{received[-1:]}), then none for {TIMEOUT_S:g} s ({node.viewers} clients connected)"
                    ) from None
                if (message := decode(frame, channels)) is not None and message.message.step >= first:
                    received.append(message.message.step)

        with concurrent.futures.ThreadPoolExecutor(1) as pool:
            reading = pool.submit(read)
            for start in range(0, n, batch):
                # The reader at most two batches behind (whatever the machine's speed), so that it loses nothing;
                # by the steps it got, so that one it lost cannot stop the feed.
                _wait_for(
                    lambda start=start: (
                        (received[-1] - first if received else -1) >= start - 2 * batch or reading.done()
                    ),
                    "the reader",
                )
                for k in range(start, start + batch):
                    node.clock.update(serialize_message(_message(CLOCK_TOPIC, steps[k], h)))
                    node.forwarders["/sync_error"].forward(messages[k])
            reading.result()
        # Until the newest message (never dropped), or until the gate's end of the connection: on a busy machine
        # the run outlasts STALL_S of the silent client's full socket, and the gate disconnects it; it then
        # receives only what had reached its side of the relay (the oldest messages), and nothing after them.
        late = []
        with contextlib.suppress(ConnectionClosed):
            while not late or late[-1] != steps[-1]:
                if (message := decode(silent.recv(timeout=TIMEOUT_S), silent_channels)) is not None:
                    late.append(message.message.step)
        disconnected = silent.state is State.CLOSED
    assert received == list(steps)
    late = [k for k in late if k >= first]  # the feed's, past the subscription's
    assert 0 < len(late) < n and late == sorted(set(late))  # it lost some: its memory is bounded
    if disconnected:  # the first steps, as they came, and nothing since
        assert late == list(range(first, first + len(late)))
    else:  # the newest came, so the ones it lost were older
        assert late[-1] == steps[-1]


@pytest.fixture
def taken_port() -> Iterator[int]:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        yield taken.getsockname()[1]


def test_a_port_in_use_is_one_line_and_exit_2_before_anything_starts(taken_port, capsys, monkeypatch):
    monkeypatch.setattr(launcher, "launch", lambda *a, **k: pytest.fail("the run started"))
    status = run_main(launcher.main, ["--foxglove", str(taken_port)], prog=launcher.PROG)
    err = capsys.readouterr().err
    assert status == 2
    assert err == (
        f"colpitts_bringup: error: --foxglove: port {taken_port} on 127.0.0.1 is in use (another run's live view?); "
        "choose another port: --foxglove PORT\n"
    )
    status = run_main(launcher.main, ["--foxglove-rate", "10"], prog=launcher.PROG)
    assert status == 2 and capsys.readouterr().err.count("\n") == 1
    rclpy.init(args=["--ros-args", "-p", f"port:={taken_port}"])
    try:
        with pytest.raises(ValueError, match=f"^cannot serve Foxglove on 127.0.0.1:{taken_port}: "):
            FoxgloveBridge()
    finally:
        rclpy.try_shutdown()


def test_a_view_open_to_the_network_is_one_warning_line_and_the_run_goes_on(capsys, monkeypatch):
    runs = []
    ended = SimpleNamespace(status=0, summary=None, error=None)  # the run itself is not this test's
    monkeypatch.setattr(launcher, "launch", lambda config, **_: runs.append(config) or ended)
    args = ["--foxglove", "0", "--foxglove-host", "0.0.0.0", "--foxglove-max-clients", "3"]
    assert run_main(launcher.main, args, prog=launcher.PROG) == 0
    assert capsys.readouterr().err == (
        "colpitts_bringup: warning: --foxglove-host 0.0.0.0: the live view is open to the network (anyone who can "
        "reach this machine can connect to it and watch the run)\n"
    )
    assert [(c.foxglove_host, c.foxglove_max_clients) for c in runs] == [("0.0.0.0", 3)]
    bridge = next(spec for spec in node_specs(runs[0], params_files=()) if spec.module == "colpitts_foxglove")
    assert "max_clients:=3" in bridge.args
    for host in ("127.0.0.1", "localhost"):  # this machine only: no warning
        assert run_main(launcher.main, ["--foxglove", "0", "--foxglove-host", host], prog=launcher.PROG) == 0
        assert capsys.readouterr().err == ""
    for bad in (["--foxglove", "0", "--foxglove-max-clients", "0"], ["--foxglove-max-clients", "3"]):
        assert run_main(launcher.main, bad, prog=launcher.PROG) == 2
        err = capsys.readouterr().err
        assert err.startswith("colpitts_bringup: error:") and err.count("\n") == 1 and "max-clients" in err, err
    assert len(runs) == 3


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_a_run_with_foxglove_streams_every_topic_and_records_log_time_equal_stamp(tmp_path):
    """Under the adaptive law, so that every viewed topic has messages: the estimates too."""
    port, bag = _free_port(), tmp_path / "bag"
    command = [sys.executable, "-m", "colpitts_bringup", "--duration", "2", "--rtf", "1", "--enable-at", "0.5"]
    command += ["--law", "adaptive", "--mismatch", "0.05,0,0,0,0"]
    command += ["--foxglove", str(port), "--foxglove-rate", "50", "--record", str(bag), "--json", *PRIVATE_DOMAIN]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with foxglove_client(port, topics=VIEWED, timeout_s=60) as (client, channels):
            subscribe(client, channels)
            received = receive(client, channels, quiet_s=10)
        out, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 0, err[-3000:]
    assert json.loads(out)["steps"] == 2000
    steps = defaultdict(list)
    for r in received:
        steps[r.topic].append(r.message.step)
    assert set(steps) == set(VIEWED)
    # 50 messages per second of sim time at 1 kHz: one per 20 steps, the first the bridge received of them (step
    # 20 k on a quiet machine; a later one when a loaded machine lost the first from the best-effort subscription).
    for topic, forwarded in steps.items():
        periods = [k // 20 for k in forwarded]
        assert forwarded and periods == sorted(set(periods)), topic
    path = bag / read_metadata(bag).relative_file_paths[0]
    counts = defaultdict(int)
    for message in read_ros2_messages(str(path), topics=list(VIEWED)):
        assert message.log_time_ns == _stamp_ns(message.ros_msg), message.channel.topic
        counts[message.channel.topic] += 1
    assert min(counts.values()) >= 2000 and set(counts) == set(VIEWED)


def _message_paths(node: object) -> Iterator[str]:
    """Every message path (``/topic.field``) named anywhere in a layout's panel configurations."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "value" and isinstance(value, str) and value.startswith("/"):
                yield value
            else:
                yield from _message_paths(value)
    elif isinstance(node, list):
        for item in node:
            yield from _message_paths(item)


def _panel_ids(tree: object) -> Iterator[str]:
    if isinstance(tree, str):
        yield tree
    else:
        yield from _panel_ids(tree["first"])
        yield from _panel_ids(tree["second"])


def test_the_layout_is_json_whose_panels_name_fields_of_topics_the_live_view_and_the_bags_have():
    layout = json.loads(LAYOUT.read_text())
    assert sorted(_panel_ids(layout["layout"])) == sorted(layout["configById"])
    recorded = {absolute_name(topic) for topic in RECORDED_TOPICS}
    paths = list(_message_paths(layout["configById"]))
    assert len(paths) >= 9
    for message_path in paths:
        topic, field = re.fullmatch(r"(/[a-z_/]+)\.([a-z0-9_]+)", message_path).groups()
        assert topic in VIEWED and topic in recorded, message_path
        assert field in message_class(VIEWED[topic]).get_fields_and_field_types(), message_path
