"""The recorder node /colpitts_recorder: serialized messages of the run's topics into a rosbag2 MCAP bag.

Subscriptions are ``raw=True`` (the CDR bytes as they arrived, never decoded
and re-encoded), with the reliability and durability of ``RECORDED_TOPICS``
(colpitts_graph.topics) and keep-all history (``keep_all``).
Log times are sim time (the graph runs on /clock), so that every topic of one
step shares one log time and a player by log time (Foxglove, ``play``) shows
master, slave and U of a step together: a stamped message (a ``std_msgs/Header``
first) is logged at its header stamp, /clock at its own time, and an unstamped
one (parameter events, run_parameters) at the latest /clock received. rosbag2's
recorder would log everything at the node clock's ``now()``, the latest /clock,
which put a master state and the slave state of its step up to 1.5 s of sim
time apart in as-fast-as-possible runs (the master runs ahead). With
``use_sim_time=False`` the log time is the middleware's reception time. The
publish time is the middleware's source timestamp (the publisher's wall clock)
either way. The times are read from the serialized messages (``stamp_ns``),
so /clock is not taken and decoded a second time by a time-source subscription.

No message's content can stop the recording: the bytes are stored as they came,
and a message of a stamped topic or of /clock whose bytes hold no valid time
(too short, a negative second, nanoseconds of a second or more) is logged at the
latest valid /clock instead and counted per topic (``unplaced``: the bag's
``custom_data`` and the final log line). A topic's channel is
created at its first message, with the publishers' offered QoS at that time
(as rosbag2 does on discovery); subscribed topics that got no message are
added with a count of 0 when the bag is finished.

Publishers: every ``PUBLISHERS_LOOK_S`` of steady time the node looks at the
publishers of the recorded topics (but /parameter_events, which every node
publishes) and writes each endpoint it sees for the first time, once it is
decided by ``colpitts_graph.identity`` (the run's own, or foreign), to the bag's
``RECORDED_PUBLISHERS_CHANNEL``: one ``DiagnosticStatus`` naming the topic, the
node and the GID, level ERROR and the reason for a foreign one, so that
``report`` can say whose messages a bag holds besides the run's.

Services (std_srvs/Trigger): ``~/ready`` is true once every subscription has
a matched publisher; ``~/counts`` gives the messages written per topic as JSON,
which the launcher polls to keep the publishers alive until all arrived.

Stopping: SIGINT or SIGTERM does not shut the context down at once (rclpy's
default handler would, and the messages still in flight would be lost);
the node drains until nothing has arrived for ``drain_quiet`` seconds, then
the bag is finished (metadata.yaml + a complete .mcap) and the exit status is 0.
The recording also stops, without draining, when the bag's disk has less than
``min_free_space`` bytes free (looked at with every flush) or the bag cannot be
written (an OSError): the bag is finished as far as it got, its ``custom_data``
says why (``stopped_early``), and ``record`` returns the reason.
"""

from __future__ import annotations

import json
import signal
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from std_srvs.srv import Trigger

from colpitts_graph.dds_profile import use_graph_profile
from colpitts_graph.identity import PublisherIdentity, graph_publishers, publisher_status
from colpitts_graph.node_support import steady_timer
from colpitts_graph.parameter_service import RingParameterService
from colpitts_graph.topics import (
    CLOCK_TOPIC,
    DIAGNOSTIC_ARRAY_TYPE,
    RECORDED_PUBLISHERS_CHANNEL,
    RECORDED_TOPICS,
    RECORDER_NODE,
)
from colpitts_recorder.bag_writer import BagWriter
from colpitts_recorder.free_space import DEFAULT_MIN_FREE_SPACE, low_space
from colpitts_recorder.message_definitions import (
    MessageDefinition,
    is_stamped,
    message_class,
    message_definition,
    stamp_ns,
)
from colpitts_recorder.metadata import STOPPED_EARLY_KEY, UNPLACED_KEY, qos_dict

_SEQUENCE_UNSUPPORTED = 2**64 - 1
PUBLISHERS_LOOK_S = 0.1
_BURST = 256


def keep_all(qos: QoSProfile) -> QoSProfile:
    """``qos`` with KEEP_ALL history (history does not affect matching).

    A reliable reader acknowledges a sample when the middleware has it in the
    reader's queue, not when this node takes it; with keep-last N a backlog of
    N untaken samples would push out the oldest, acknowledged ones. Keep-all
    lets the queue absorb a slow spell of this (Python) node instead.
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL,
        reliability=qos.reliability,
        durability=qos.durability,
        deadline=qos.deadline,
        lifespan=qos.lifespan,
        liveliness=qos.liveliness,
        liveliness_lease_duration=qos.liveliness_lease_duration,
    )


@dataclass(frozen=True)
class RecordResult:
    """How a recording ended: messages written and ``unplaced`` per topic, and why it stopped early (or None)."""

    counts: dict[str, int]
    unplaced: dict[str, int]
    stop_reason: str | None


class Recorder(Node):
    """Subscribe to ``topics`` (name -> (type, QoS)) and write every message to ``writer``."""

    def __init__(
        self,
        writer: BagWriter,
        topics: dict[str, tuple[str, QoSProfile]] | None = None,
        *,
        use_sim_time: bool = True,
        flush_period: float = 0.25,
        min_free_space: int = DEFAULT_MIN_FREE_SPACE,
    ) -> None:
        # rclpy's parameter services, but a dump loads back cleanly (``colpitts_graph.parameter_service``).
        super().__init__(RECORDER_NODE, start_parameter_services=False)
        self._parameter_service = RingParameterService(self)
        self._writer = writer
        self._sim_time = use_sim_time
        self._min_free_space = min_free_space
        self._sim_now_ns = 0  # the latest valid /clock, as a sim-time node clock would read it
        self.unplaced: dict[str, int] = {}  # topic -> messages logged at the latest /clock for want of a valid time
        self.stop_reason: str | None = None  # why the recording stopped before it was asked to
        self._definitions: dict[str, MessageDefinition] = {}
        self._stamped: set[str] = set()  # topics logged at their messages' header stamp
        self._by_topic: dict[str, Subscription] = {}
        self.last_message_time = time.monotonic()
        # Keyed by the full name (in the node's namespace, after remapping): what the bag and ~/counts say.
        self._clock_topic = self.resolve_topic_name(CLOCK_TOPIC)
        for name, (type_name, qos) in (topics or RECORDED_TOPICS).items():
            topic = self.resolve_topic_name(name)
            self._definitions[topic] = message_definition(type_name)
            message_type = message_class(type_name)
            if is_stamped(message_type):
                self._stamped.add(topic)
            self._by_topic[topic] = self.create_subscription(
                message_type, topic, partial(self._on_message, topic), keep_all(qos), raw=True
            )
        # Graph discovery (what a launcher sees) runs ahead of DDS matching: a publisher may be listed
        # before its messages reach this node. ~/ready answers true once every subscription is matched.
        self.create_service(Trigger, "~/ready", self._on_ready)
        # ~/counts: messages written per topic (JSON in the message), so a launcher can hold the
        # publishers until the recorder has everything: a publisher that exits takes unacked samples along.
        self.create_service(Trigger, "~/counts", self._on_counts)
        # A steady timer: the node clock is sim time and stops with the run.
        steady_timer(self, flush_period, self._on_flush)
        publishers = graph_publishers()
        self._identity = PublisherIdentity.of_node(
            self, {name: publishers[name] for name in (topics or RECORDED_TOPICS) if name in publishers}
        )
        self._publishers_channel = self.resolve_topic_name(RECORDED_PUBLISHERS_CHANNEL)
        self._publishers_written: set[tuple[str, bytes]] = set()
        steady_timer(self, PUBLISHERS_LOOK_S, self.look_at_publishers)

    def _on_message(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
        if self.stop_reason is not None:
            return
        try:
            self._take_all(topic, data, info)
        except OSError as error:  # the disk is full or gone: stop, and finish what can be finished
            self.stop_reason = f"cannot write the bag {self._writer.bag_dir}: {error}"
        self.last_message_time = time.monotonic()

    def _take_all(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
        self._write(topic, data, info)
        # The executor takes one message per wait; taking the rest of a burst here saves a wait
        # (the bulk of rclpy's per-message cost) for each. Bounded, so other topics are not starved.
        subscription = self._by_topic[topic]
        with subscription.handle:
            for _ in range(_BURST):
                taken = subscription.handle.take_message(subscription.msg_type, True)
                if taken is None:
                    break
                self._write(topic, *taken)

    def _write(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
        if not self._writer.has_topic(topic):
            self._add_channel(topic)
            self._check_first_sequence(topic, info.get("publication_sequence_number", 0))
        sequence = info.get("publication_sequence_number", 0)
        published = info["source_timestamp"]  # the publisher's clock: this node's own if it is not a time MCAP holds
        self._writer.write(
            topic,
            data,
            log_time_ns=self._log_time(topic, data, info),
            publish_time_ns=published if 0 <= published < 2**64 else info["received_timestamp"],
            sequence=0 if sequence == _SEQUENCE_UNSUPPORTED else sequence % 2**32,
        )

    def _log_time(self, topic: str, data: bytes, info: dict[str, Any]) -> int:
        """A stamped message's stamp, /clock's own time, else the latest valid /clock (sim time); the reception
        time without sim time. A stamped message or a /clock without a valid time is counted in ``unplaced``."""
        if not self._sim_time:
            return info["received_timestamp"]
        if topic != self._clock_topic and topic not in self._stamped:
            return self._sim_now_ns
        stamp = stamp_ns(data)
        if stamp is None:
            if topic not in self.unplaced:
                self.get_logger().warning(
                    f"{topic}: a message of {len(data)} bytes without a valid time: logged at the latest /clock "
                    "(counted in the bag's custom_data 'unplaced')"
                )
            self.unplaced[topic] = self.unplaced.get(topic, 0) + 1
            return self._sim_now_ns
        if topic == self._clock_topic:
            self._sim_now_ns = stamp
        return stamp

    def _check_first_sequence(self, topic: str, sequence: int) -> None:
        # A single publisher numbers its messages from 1: a later first number means the ones before
        # were published before that publisher had matched this subscription (volatile: never delivered).
        if 1 < sequence != _SEQUENCE_UNSUPPORTED and self.count_publishers(topic) == 1:
            self.get_logger().warning(
                f"{topic}: the first message received is number {sequence} of its publisher: "
                f"{sequence - 1} were published before it had matched this recorder"
            )

    def _add_channel(self, topic: str) -> None:
        offered = [qos_dict(info.qos_profile) for info in self.get_publishers_info_by_topic(topic)]
        self._writer.add_topic(topic, self._definitions[topic], offered_qos_profiles=offered)

    def unmatched_topics(self) -> list[str]:
        """The subscribed topics without a matched publisher yet; a latched (transient local) topic is never
        missing: its publishers keep their sample for whenever this node matches them."""
        return [
            topic
            for topic, sub in self._by_topic.items()
            if sub.get_publisher_count() < 1 and sub.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL
        ]

    def _on_ready(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        missing = self.unmatched_topics()
        response.success = not missing
        response.message = "all subscriptions matched" if not missing else "not matched yet: " + ", ".join(missing)
        return response

    def _on_counts(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        counts = self._writer.counts
        response.success = True
        response.message = json.dumps({topic: counts.get(topic, 0) for topic in self._by_topic})
        return response

    def _on_flush(self) -> None:
        if self.stop_reason is not None:
            return
        try:
            self._writer.flush()
            self.stop_reason = low_space(self._writer.bag_dir, self._min_free_space)
        except OSError as error:
            self.stop_reason = f"cannot write the bag {self._writer.bag_dir}: {error}"

    def look_at_publishers(self) -> None:
        """Write the endpoints on the recorded topics seen for the first time (and decided) to the publishers
        channel."""
        statuses = []
        for endpoint, foreign in self._identity.look(self, now=time.monotonic()):
            if (endpoint.topic, endpoint.gid) in self._publishers_written:
                continue
            if foreign is None and endpoint.gid not in self._identity.pinned[endpoint.topic].values():
                continue  # unnamed, still in its grace: decided at a later look
            self._publishers_written.add((endpoint.topic, endpoint.gid))
            if foreign is not None:
                self.get_logger().error(f"{foreign.message}; its messages are in the bag")
            statuses.append(publisher_status(endpoint, foreign))
        if statuses:
            if not self._writer.has_topic(self._publishers_channel):
                definition = message_definition(DIAGNOSTIC_ARRAY_TYPE)
                self._writer.add_topic(self._publishers_channel, definition, offered_qos_profiles=[])
            log_time = self._sim_now_ns if self._sim_time else time.time_ns()
            message = DiagnosticArray(status=statuses)
            message.header.stamp.sec, message.header.stamp.nanosec = divmod(log_time, 1_000_000_000)
            self._writer.write(
                self._publishers_channel, serialize_message(message), log_time_ns=log_time, publish_time_ns=log_time
            )

    def finish_bag(self) -> RecordResult:
        """What to do before the bag is closed: give every subscribed topic without messages its (empty) channel,
        as rosbag2 lists it, and put in ``custom_data`` what the recording says of itself (messages without a
        valid time, an early stop); the recording's result."""
        for topic in self._definitions:
            if not self._writer.has_topic(topic):
                self._add_channel(topic)
        if self.unplaced:
            self._writer.custom_data[UNPLACED_KEY] = json.dumps(self.unplaced)
        if self.stop_reason is not None:
            self._writer.custom_data[STOPPED_EARLY_KEY] = self.stop_reason
        return RecordResult(self._writer.counts, dict(self.unplaced), self.stop_reason)


def record(
    bag_dir: str,
    *,
    writer: BagWriter,
    use_sim_time: bool,
    flush_period: float,
    batch_period: float,
    drain_quiet: float,
    drain_limit: float,
    min_free_space: int = DEFAULT_MIN_FREE_SPACE,
    args: Sequence[str] | None = None,
) -> RecordResult:
    """Record until SIGINT/SIGTERM (drain, then finish the bag) or until the bag's disk is low (finish at once)."""
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    use_graph_profile()  # the graph's middleware settings (colpitts_graph.dds_profile): its writers' heartbeat
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        with writer:
            node = Recorder(writer, use_sim_time=use_sim_time, flush_period=flush_period, min_free_space=min_free_space)
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            node.get_logger().info(f"recording to {bag_dir}")
            while not stop.is_set() and node.stop_reason is None:
                before = node.last_message_time
                executor.spin_once(timeout_sec=0.1)
                if node.last_message_time != before:
                    # Messages came: let the next ones queue up (keep-all) so that one wake-up takes a
                    # burst; waking per message costs most of a core at 4,000 messages/s.
                    time.sleep(batch_period)
            if node.stop_reason is None:
                node.get_logger().info("stopping: draining messages still in flight")
                deadline = time.monotonic() + drain_limit
                node.last_message_time = time.monotonic()
                while (
                    time.monotonic() - node.last_message_time < drain_quiet
                    and time.monotonic() < deadline
                    and node.stop_reason is None
                ):
                    executor.spin_once(timeout_sec=0.05)
            node.look_at_publishers()  # a last look: a publisher that came during the drain is in the bag too
            result = node.finish_bag()
            executor.remove_node(node)
        unplaced = f"; without a valid time (logged at the latest /clock): {result.unplaced}" if result.unplaced else ""
        node.get_logger().info(
            f"bag {bag_dir} finished: " + ", ".join(f"{t} {n}" for t, n in result.counts.items()) + unplaced
        )
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return result
