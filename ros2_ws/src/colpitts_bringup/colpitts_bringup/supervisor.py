"""The launcher's own node /colpitts_supervisor: watches the graph at a low rate, starts the run, enables.

It receives no message of the ring: it follows the nodes' heartbeats on
/diagnostics (10 per second and node: liveness and progress), tells when the
graph is connected, holds the clients of the start and enable services and
of the recorder's ~/counts, keeps the ring nodes' latched ``run_parameters``,
and counts the nodes in its namespace (another graph's). The run's figures come from the nodes' publish logs afterwards.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import HistoryPolicy, QoSProfile
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from colpitts_graph.heartbeat import Heartbeat as HeartbeatPublisher
from colpitts_graph.heartbeat import Status
from colpitts_graph.identity import ForeignPublisher, PublisherIdentity, graph_publishers
from colpitts_graph.parameter_service import RingParameterService
from colpitts_graph.topics import (
    CLOCK_TOPIC,
    CONTROL_TOPIC,
    CONTROLLER_NODE,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    ENABLE_SERVICE,
    ESTIMATES_TOPIC,
    FOXGLOVE_NODE,
    LAUNCHERS_TOPIC,
    MASTER_NODE,
    MASTER_START_SERVICE,
    MASTER_STATE_TOPIC,
    PARAMETER_EVENTS_TOPIC,
    RECORDER_COUNTS_SERVICE,
    RECORDER_NODE,
    RING_NODES,
    RUN_PARAMETERS_QOS,
    RUN_PARAMETERS_TOPIC,
    RUN_SETTINGS_TOPIC,
    SLAVE_NODE,
    SLAVE_START_SERVICE,
    SLAVE_STATE_TOPIC,
    SUPERVISOR_NODE,
    SYNC_ERROR_TOPIC,
    absolute_name,
    namespace_arguments,
)

# Keep-all: a reader's history is per topic, not per writer; with the writers' depth 1 it kept one node's latched
# sample of the three.
RUN_PARAMETERS_READER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=RUN_PARAMETERS_QOS.reliability,
    durability=RUN_PARAMETERS_QOS.durability,
)
# The topics whose publishers the supervisor watches: those of the graph that no ring node reads (the ring
# nodes' PublisherGuard watches the ring topics, with the same rule).
WATCHED_TOPICS = (CLOCK_TOPIC, SYNC_ERROR_TOPIC, ESTIMATES_TOPIC, DIAGNOSTICS_TOPIC, RUN_PARAMETERS_TOPIC)


def expected_endpoints(*, recording: bool, viewing: bool = False) -> dict[str, tuple[set[str], set[str]]]:
    """topic -> (publisher node names, subscriber node names) the run needs before it starts (``viewing``: with
    the live view's bridge, so that it shows the run from step 0). Every publisher of ``graph_publishers`` is
    there, so that the run knows its own endpoints when it starts."""
    recorder = {RECORDER_NODE} if recording else set()
    watchers = recorder | ({FOXGLOVE_NODE} if viewing else set())
    subscribers = {
        MASTER_STATE_TOPIC: {CONTROLLER_NODE} | watchers,
        SLAVE_STATE_TOPIC: {CONTROLLER_NODE, MASTER_NODE} | watchers,
        CONTROL_TOPIC: {SLAVE_NODE} | watchers,
        SYNC_ERROR_TOPIC: watchers,
        ESTIMATES_TOPIC: watchers,
        DIAGNOSTICS_TOPIC: {SUPERVISOR_NODE},
        CLOCK_TOPIC: recorder,
        RUN_PARAMETERS_TOPIC: recorder,
    }
    endpoints = {topic: (set(names), subscribers[topic]) for topic, names in graph_publishers(viewing=viewing).items()}
    if recording:
        endpoints[PARAMETER_EVENTS_TOPIC] = ({CONTROLLER_NODE}, recorder)
    return endpoints


@dataclass(frozen=True)
class Heartbeat:
    """The latest heartbeat of one node (or launcher): when it came (time.monotonic()), its message and values, and
    the host it came from."""

    received: float
    message: str
    values: dict[str, str]
    host: str = ""

    @property
    def step(self) -> int:
        return int(self.values["step"])


class SupervisorNode(Node):
    """Follows the ring nodes' heartbeats and drives the run through their services; states its launcher's
    state on the launchers' topic (``status``) and hears the other launchers of the run
    (``colpitts_bringup.placement``). A member's launcher runs one under its own ``name``, to follow the run."""

    def __init__(
        self,
        *,
        recording: bool,
        viewing: bool = False,
        namespace: str = "/",
        name: str = SUPERVISOR_NODE,
        status: Callable[[], Status] | None = None,
    ) -> None:
        # In the graph's namespace, with its clock: the relative names resolve to this graph's topics and services.
        # rclpy's parameter services, but a dump loads back cleanly (``colpitts_graph.parameter_service``).
        super().__init__(name, cli_args=["--ros-args", *namespace_arguments(namespace)], start_parameter_services=False)
        self._parameter_service = RingParameterService(self)
        self._endpoints = expected_endpoints(recording=recording, viewing=viewing)
        self.heartbeats: dict[str, Heartbeat] = {}
        self._names = {absolute_name(name, namespace): name for name in RING_NODES}
        publishers = graph_publishers(viewing=viewing)
        self.identity = PublisherIdentity.of_node(self, {topic: publishers[topic] for topic in WATCHED_TOPICS})
        self._diagnostics = self.create_subscription(
            DiagnosticArray, DIAGNOSTICS_TOPIC, self.on_diagnostics, DIAGNOSTICS_QOS
        )
        # Each ring node's parameters as it started (latched): the launcher checks them against what it states.
        self.run_parameters: dict[str, dict[str, object]] = {}
        self.create_subscription(
            ParameterEvent, RUN_PARAMETERS_TOPIC, self.on_run_parameters, RUN_PARAMETERS_READER_QOS
        )
        # By full name, so that messages about them say which graph's service it is.
        service = self.resolve_service_name
        self.master_start = self.create_client(Trigger, service(MASTER_START_SERVICE))
        self.slave_start = self.create_client(Trigger, service(SLAVE_START_SERVICE))
        self.enable = self.create_client(SetBool, service(ENABLE_SERVICE))
        self.recorder_counts = self.create_client(Trigger, service(RECORDER_COUNTS_SERVICE)) if recording else None
        # The run's launchers (placement): the latest status of each, by node name; the driver's run settings.
        self.launchers: dict[str, Heartbeat] = {}
        self.create_subscription(DiagnosticArray, LAUNCHERS_TOPIC, self.on_launchers, DIAGNOSTICS_QOS)
        self.launcher_beat = HeartbeatPublisher(self, status, topic=LAUNCHERS_TOPIC) if status is not None else None
        self.settings: str | None = None
        self._settings_publisher = None
        if name != SUPERVISOR_NODE:
            self.create_subscription(String, RUN_SETTINGS_TOPIC, self.on_settings, RUN_PARAMETERS_QOS)

    def publish_settings(self, text: str) -> None:
        """Latch the run's settings (``placement.settings_message``) for its members."""
        self._settings_publisher = self.create_publisher(String, RUN_SETTINGS_TOPIC, RUN_PARAMETERS_QOS)
        self._settings_publisher.publish(String(data=text))

    def on_settings(self, msg: String) -> None:
        self.settings = msg.data

    def settings_publishers(self) -> list[str]:
        """The full names of the nodes publishing run settings in this namespace (the driver's supervisor only)."""
        return [
            absolute_name(info.node_name, info.node_namespace)
            for info in self.get_publishers_info_by_topic(self.resolve_topic_name(RUN_SETTINGS_TOPIC))
        ]

    def on_launchers(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.launchers[status.name] = Heartbeat(now, status.message, values, status.hardware_id)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        # A message does not say which publisher sent it: while anything besides the ring's own heartbeat
        # publishers is matched, no heartbeat is taken (it may be a fake); ``foreign_publisher`` names that one.
        if self._diagnostics.get_publisher_count() > len(RING_NODES):
            return
        now = time.monotonic()
        for status in msg.status:
            name = self._names.get(status.name)
            if name is not None:
                values = {kv.key: kv.value for kv in status.values}
                self.heartbeats[name] = Heartbeat(now, status.message, values, status.hardware_id)

    def on_run_parameters(self, msg: ParameterEvent) -> None:
        name = self._names.get(msg.node)
        if name is not None:
            self.run_parameters[name] = {p.name: parameter_value_to_python(p.value) for p in msg.new_parameters}

    def step_of(self, node: str) -> int:
        """The step ``node`` last reported (-1 before its first heartbeat)."""
        heartbeat = self.heartbeats.get(node)
        return heartbeat.step if heartbeat is not None else -1

    def silent(self, *, longer_than_s: float) -> list[str]:
        """The ring nodes whose last heartbeat is older than ``longer_than_s`` (or that never sent one)."""
        now = time.monotonic()
        return [
            name
            for name in RING_NODES
            if (beat := self.heartbeats.get(name)) is None or now - beat.received > longer_than_s
        ]

    def connection_gap(self) -> str | None:
        """What is still missing before the run can start, or None when the graph is connected."""
        clients = [self.master_start, self.slave_start, self.enable]
        for client in clients + ([self.recorder_counts] if self.recorder_counts is not None else []):
            if not client.service_is_ready():
                return f"service {client.srv_name} not available"
        for topic, (publishers, subscribers) in self._endpoints.items():
            have_pub = {info.node_name for info in self.get_publishers_info_by_topic(topic)}
            have_sub = {info.node_name for info in self.get_subscriptions_info_by_topic(topic)}
            if publishers - have_pub or subscribers - have_sub:
                missing = sorted((publishers - have_pub) | (subscribers - have_sub))
                return f"{self.resolve_topic_name(topic)}: no endpoint of {', '.join(missing)} yet"
        if self._diagnostics.get_publisher_count() < len(RING_NODES):
            return f"{DIAGNOSTICS_TOPIC}: not every node's heartbeat publisher matched yet"
        if silent := self.silent(longer_than_s=float("inf")):
            return f"no heartbeat from {', '.join(silent)} yet"
        return None

    def foreign_publisher(self) -> ForeignPublisher | None:
        """The first publisher on a ``WATCHED_TOPICS`` topic that is not the run's own (``colpitts_graph.identity``:
        the first look pins the run's own), or None."""
        return self.identity.first_foreign(self, now=time.monotonic())

    def node_counts(self) -> Counter[str]:
        """How many nodes of each name the domain holds in this graph's namespace (this one included)."""
        own = self.get_namespace()
        return Counter(name for name, namespace in self.get_node_names_and_namespaces() if namespace == own)

    def recorder_expected(self, n_steps: int, *, adaptive: bool = False) -> dict[str, int]:
        """Messages the recorder must have written (by fully qualified topic) before the ring may stop: all steps
        0..N (``adaptive``: the controller's estimates of U_0..U_{N-1} too)."""
        n = n_steps
        expected = {MASTER_STATE_TOPIC: n + 1, CLOCK_TOPIC: n + 1, SLAVE_STATE_TOPIC: n + 1, CONTROL_TOPIC: n}
        expected[SYNC_ERROR_TOPIC] = n
        if adaptive:
            expected[ESTIMATES_TOPIC] = n
        expected[RUN_PARAMETERS_TOPIC] = len(RING_NODES)
        return {self.resolve_topic_name(topic): count for topic, count in expected.items()}
