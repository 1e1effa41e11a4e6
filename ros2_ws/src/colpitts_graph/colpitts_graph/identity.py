"""Who may publish on the graph's topics: the run's own endpoints, known by identity (endpoint GID), not by name.

The one rule that the ring nodes' ``PublisherGuard``, the launcher's supervisor, the recorder and ``report`` apply:

- Each watched topic has the nodes (full names) that may publish there, each with one publisher there
  (``graph_publishers``).
- The first endpoint seen there under one of those names is *pinned*: its GID is that node's publisher on that
  topic for the rest of the run. The run learns its endpoints as it starts, when nothing else of the graph's
  names is on the domain (the launcher looks for a second graph before it starts the ring, and keeps looking).
- Any other endpoint is *foreign*, whatever its name and whenever it comes: a node of another name, a second
  endpoint under a pinned name (a same-name impostor: its GID is not the pinned one), or an endpoint whose node
  stays unnamed. The middleware names an endpoint a moment after it knows it (about 0.1 s here, once over 1 s: a
  lost graph sample waits for the writer's next heartbeat, up to 3 s): while a topic still waits for one of its
  publishers, an unnamed endpoint may be that one and is foreign after ``UNNAMED_GRACE_S``; once every expected
  publisher is pinned it cannot be, and is foreign after ``NAMING_GRACE_S``, a wait for its name only.

A DDS message does not say which endpoint sent it (rclpy's ``MessageInfo`` has no publisher GID here), so a
subscriber cannot drop a foreign publisher's messages one by one: a foreign publisher ends the run instead.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from colpitts_graph.topics import (
    CLOCK_TOPIC,
    CONTROL_TOPIC,
    CONTROLLER_NODE,
    DIAGNOSTICS_TOPIC,
    ESTIMATES_TOPIC,
    FOXGLOVE_NODE,
    MASTER_NODE,
    MASTER_STATE_TOPIC,
    RING_NODES,
    RUN_PARAMETERS_TOPIC,
    SLAVE_NODE,
    SLAVE_STATE_TOPIC,
    SYNC_ERROR_TOPIC,
    UNKNOWN_NODE_NAME,
    absolute_name,
)

if TYPE_CHECKING:
    from rclpy.node import Node

UNNAMED_GRACE_S = 3.5
NAMING_GRACE_S = 1.0
FULL_LOOK_EVERY = 10


def graph_publishers(*, viewing: bool = True) -> dict[str, frozenset[str]]:
    """topic (as in ``colpitts_graph.topics``) -> the graph's nodes (relative names) that publish it: every topic
    the graph publishes or reads but /parameter_events, which every ROS node publishes. ``viewing``: with the
    live view's bridge, which publishes its run_parameters too."""
    ring = frozenset(RING_NODES)
    return {
        MASTER_STATE_TOPIC: frozenset({MASTER_NODE}),
        SLAVE_STATE_TOPIC: frozenset({SLAVE_NODE}),
        CONTROL_TOPIC: frozenset({CONTROLLER_NODE}),
        SYNC_ERROR_TOPIC: frozenset({CONTROLLER_NODE}),
        ESTIMATES_TOPIC: frozenset({CONTROLLER_NODE}),
        CLOCK_TOPIC: frozenset({MASTER_NODE}),
        DIAGNOSTICS_TOPIC: ring,
        RUN_PARAMETERS_TOPIC: ring | ({FOXGLOVE_NODE} if viewing else frozenset()),
    }


def format_gid(gid: bytes) -> str:
    """A GID as ``ros2 topic info -v`` shows it: ``01.0f.78.fd...``."""
    return ".".join(f"{b:02x}" for b in gid)


@dataclass(frozen=True)
class Endpoint:
    """A publisher as the graph names it: its topic, its node's full name ("" while unnamed) and its GID."""

    topic: str
    node: str
    gid: bytes

    @classmethod
    def from_info(cls, topic: str, info: object) -> Endpoint:
        """From rclpy's ``TopicEndpointInfo`` (``node_name``, ``node_namespace``, ``endpoint_gid``)."""
        named = info.node_name != UNKNOWN_NODE_NAME
        node = absolute_name(info.node_name, info.node_namespace) if named else ""
        return cls(topic, node, bytes(info.endpoint_gid))

    def describe(self) -> str:
        """``node /ns/name (GID ...)``, or ``a node not named yet (GID ...)``."""
        who = f"node {self.node}" if self.node else "a node not named yet"
        return f"{who} (GID {format_gid(self.gid)})"


@dataclass(frozen=True)
class ForeignPublisher:
    """An endpoint that is not the run's, and why (``message``: one line naming the topic and the publisher)."""

    endpoint: Endpoint
    message: str


class PublisherIdentity:
    """The run's own publishers on the watched topics, pinned by GID as they are first seen (module docstring).

    Parameters
    ----------
    expected
        topic (full name) -> the full names of the nodes that may publish there.
    """

    def __init__(self, expected: Mapping[str, Iterable[str]]) -> None:
        self.expected = {topic: frozenset(nodes) for topic, nodes in expected.items()}
        self.pinned: dict[str, dict[str, bytes]] = {topic: {} for topic in self.expected}  # topic -> node -> GID
        self._unnamed_since: dict[bytes, float] = {}
        self._looks = 0

    @classmethod
    def of_node(cls, node: Node, expected: Mapping[str, Iterable[str]]) -> PublisherIdentity:
        """The identity of ``expected`` (topic -> node names, as in ``colpitts_graph.topics``) as ``node`` sees them:
        topics resolved by it (its namespace, its remappings), node names in its namespace."""
        namespace = node.get_namespace()
        return cls(
            {
                node.resolve_topic_name(topic): {absolute_name(name, namespace) for name in names}
                for topic, names in expected.items()
            }
        )

    def own(self, topic: str) -> str:
        """The nodes that may publish on ``topic``, for messages."""
        return ", ".join(sorted(self.expected[topic]))

    def check(self, endpoint: Endpoint, *, now: float) -> ForeignPublisher | None:
        """Whether ``endpoint`` (seen at ``now``, monotonic seconds) is foreign; pins it if it is the first of an
        expected node."""
        topic, pinned = endpoint.topic, self.pinned[endpoint.topic]
        if endpoint.gid in pinned.values():
            return None
        if not endpoint.node:
            complete = len(pinned) == len(self.expected[topic])
            grace = NAMING_GRACE_S if complete else UNNAMED_GRACE_S
            if now - self._unnamed_since.setdefault(endpoint.gid, now) < grace:
                return None
            why = f"still unnamed after {grace:g} s"
        elif endpoint.node in self.expected[topic] and endpoint.node not in pinned:
            pinned[endpoint.node] = endpoint.gid
            return None
        elif endpoint.node in pinned:
            why = f"not the run's own {endpoint.node}, GID {format_gid(pinned[endpoint.node])}"
        else:
            why = ""
        return ForeignPublisher(
            endpoint,
            f"a foreign publisher on {topic}: {endpoint.describe()}{f', {why}' if why else ''} "
            f"(only {self.own(topic)} may publish there)",
        )

    def look(self, node: Node, *, now: float) -> Iterator[tuple[Endpoint, ForeignPublisher | None]]:
        """Check the publishers ``node`` sees on the watched topics: (endpoint, foreign or None) for each looked at.

        A topic whose publisher count is its pinned count holds no new endpoint and is skipped (a count costs a
        fifth of a look at the endpoints, which rclpy turns into Python objects); every ``FULL_LOOK_EVERY``-th
        look goes through every topic anyway, in case one of the run's publishers left as another came.
        """
        self._looks += 1
        full = self._looks % FULL_LOOK_EVERY == 1
        for topic in self.expected:
            if not full and node.count_publishers(topic) == len(self.pinned[topic]):
                continue
            for info in node.get_publishers_info_by_topic(topic):
                endpoint = Endpoint.from_info(topic, info)
                yield endpoint, self.check(endpoint, now=now)

    def first_foreign(self, node: Node, *, now: float) -> ForeignPublisher | None:
        """The first foreign publisher of a ``look`` (which checks every endpoint, pinning the run's), or None."""
        found = None
        for _, foreign in self.look(node, now=now):
            found = found or foreign
        return found


def publisher_status(endpoint: Endpoint, foreign: ForeignPublisher | None) -> DiagnosticStatus:
    """How a recorder states a decided endpoint (``RECORDED_PUBLISHERS_CHANNEL``): name = the topic, message =
    the verdict (the foreign publisher's line, level ERROR), hardware_id = the GID, value ``node``."""
    return DiagnosticStatus(
        level=DiagnosticStatus.ERROR if foreign is not None else DiagnosticStatus.OK,
        name=endpoint.topic,
        message=foreign.message if foreign is not None else f"the run's own {endpoint.node}",
        hardware_id=format_gid(endpoint.gid),
        values=[KeyValue(key="node", value=endpoint.node)],
    )
