"""``play``: republish a bag's messages on their topics at the recorded timing, so live tools can watch a run.

The serialized bytes go out as they were recorded (``Publisher.publish(bytes)``,
rclpy's raw publish), /clock included, with the QoS the original publishers
offered (reliability, durability, depth from ``offered_qos_profiles``).
Message *i* is sent at ``(log_time_i - log_time_0) / rate`` after the start:
the log times of a sim-time recording are sim time, so ``--rate 1`` replays
at the run's sim speed.

Before publishing, it looks for live publishers of the same topics for up to
``LIVE_CHECK_S`` and refuses (unless ``force``): replayed states on the topics
of a running graph would be integrated as its own (that graph's nodes would
also notice the foreign publisher and end the run). /parameter_events, which
every node publishes, is not looked at.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from colpitts_analysis.bag import Bag, BagError
from colpitts_graph.topics import PARAMETER_EVENTS_TOPIC, UNKNOWN_NODE_NAME, absolute_name
from colpitts_recorder.message_definitions import DefinitionNotFoundError, message_class

PLAYER_NODE = "colpitts_player"
LIVE_CHECK_S = 3.5  # discovery of another process's publishers took up to 3.1 s here (Fast DDS re-announces every 3 s)
_SLEEP_GRAIN = 0.002
_DEFAULT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def playback_qos(offered: list[dict[str, Any]]) -> QoSProfile:
    """The QoS to offer when playing: the first recorded offer's reliability and durability, keep-last 1000.

    History and depth are not part of an offer seen through discovery (recorded as
    ``unknown``, 0), and do not affect compatibility; the depth is the graph's.
    """
    if not offered:
        return _DEFAULT_QOS
    try:
        reliability = ReliabilityPolicy[str(offered[0]["reliability"]).upper()]
        durability = DurabilityPolicy[str(offered[0]["durability"]).upper()]
    except (KeyError, TypeError):
        return _DEFAULT_QOS
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=_DEFAULT_QOS.depth, reliability=reliability, durability=durability
    )


class Player(Node):
    """One publisher per topic of the bag (``topics``: a subset), each with the recorded type and QoS, made by
    ``advertise``: only after ``refuse_live_topics``, since a running graph's nodes end their run as soon as a
    second publisher appears on a ring topic, before anything is published on it."""

    def __init__(self, bag: Bag, classes: dict[str, type]) -> None:
        super().__init__(PLAYER_NODE)
        self._bag, self._classes = bag, classes  # topic -> message class (``message_classes``)
        self._topics = list(classes)
        self.publishers_by_topic = {}

    def advertise(self) -> None:
        """Create the publishers."""
        offered = {t.name: t.offered_qos_profiles for t in self._bag.metadata.topics}
        for topic, cls in self._classes.items():
            self.publishers_by_topic[topic] = self.create_publisher(cls, topic, playback_qos(offered.get(topic, [])))

    def refuse_live_topics(self, within_s: float) -> None:
        """BagError naming a played topic that a node besides this one publishes, looked for ``within_s``.

        A publisher discovered before its node's name counts too; the look goes on to the end of the window for
        its name.
        """
        end = time.monotonic() + within_s
        while True:
            last_look = time.monotonic() >= end
            for topic in self._topics:
                if topic == PARAMETER_EVENTS_TOPIC:
                    continue
                infos = self.get_publishers_info_by_topic(topic)
                others = [
                    absolute_name(info.node_name, info.node_namespace)
                    for info in infos
                    if info.node_name != UNKNOWN_NODE_NAME
                ]
                if not others and last_look and any(info.node_name == UNKNOWN_NODE_NAME for info in infos):
                    others = ["a node not discovered by name yet"]
                if others:
                    raise BagError(
                        f"{topic} has a live publisher ({', '.join(others)}): playing would mix the bag into a "
                        "running graph; stop it, use another ROS_DOMAIN_ID, or --force"
                    )
            if last_look:
                return
            time.sleep(0.05)

    def wait_for_subscribers(self, topics: Sequence[str], timeout: float) -> None:
        """Block until every topic in ``topics`` has a matched subscriber; ``BagError`` after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        for topic in topics:
            publisher = self.publishers_by_topic.get(topic)
            if publisher is None:
                raise BagError(f"--wait-for {topic}: the bag has no messages on it")
            while publisher.get_subscription_count() < 1:
                if time.monotonic() > deadline:
                    raise BagError(f"--wait-for {topic}: no subscriber within {timeout:g} s")
                time.sleep(0.02)


def message_classes(bag: Bag, topics: Sequence[str]) -> dict[str, type]:
    """The message class of each of ``topics``; BagError naming a topic whose type is not installed here."""
    classes = {}
    for topic in topics:
        try:
            classes[topic] = message_class(bag.topics[topic].type)
        except DefinitionNotFoundError as error:
            raise BagError(f"{bag.path}: cannot play {topic}: {error}") from None
    return classes


def play(
    bag: Bag,
    *,
    rate: float = 1.0,
    topics: Sequence[str] | None = None,
    wait_for: Sequence[str] = (),
    wait_timeout: float = 30.0,
    force: bool = False,
    args: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Publish the messages of ``bag`` (``topics``, default all with messages); return what was sent."""
    if not rate > 0:
        raise ValueError(f"--rate must be > 0, got {rate}")
    chosen = list(topics) if topics else [t for t, s in bag.topics.items() if s.count]
    unknown = [t for t in chosen if t not in bag.topics]
    if unknown:
        raise BagError(f"{bag.path}: no topic {', '.join(unknown)} in the bag")
    classes = message_classes(bag, chosen)  # before joining the domain: bad input costs no discovery wait
    bag.verify()  # a corrupt chunk is found before anything is published
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    sent = dict.fromkeys(chosen, 0)
    try:
        node = Player(bag, classes)
        if not force:
            node.refuse_live_topics(LIVE_CHECK_S)
        node.advertise()
        node.wait_for_subscribers(wait_for, wait_timeout)
        start_wall, start_log = time.monotonic(), None
        for raw in bag.messages(chosen):
            if start_log is None:
                start_log = raw.log_time_ns
            delay = start_wall + (raw.log_time_ns - start_log) * 1e-9 / rate - time.monotonic()
            if delay > _SLEEP_GRAIN:  # sleeping for less overshoots by more than it waits
                time.sleep(delay)
            node.publishers_by_topic[raw.topic].publish(raw.data)
            sent[raw.topic] += 1
        for publisher in node.publishers_by_topic.values():
            publisher.wait_for_all_acked(Duration(seconds=5))
        elapsed = time.monotonic() - start_wall
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return {"bag": str(bag.path), "damaged": bag.damaged or None, "rate": rate, "sent": sent, "wall_time_s": elapsed}
