"""The launcher's own node /colpitts_supervisor: watches the graph, starts the run, enables, collects.

It receives every M_k, S_k and U_k of the run into preallocated arrays (the
record the summary is computed from), tells when the graph is connected, and
holds the clients of the start, enable and stats services.
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

from colpitts_bringup.summary import RunRecord
from colpitts_graph.topics import (
    CLOCK_TOPIC,
    CONTROL_TOPIC,
    CONTROLLER_NODE,
    ENABLE_SERVICE,
    MASTER_NODE,
    MASTER_START_SERVICE,
    MASTER_STATE_TOPIC,
    OBSERVER_QOS,
    PARAMETER_EVENTS_TOPIC,
    RECORDER_COUNTS_SERVICE,
    RECORDER_NODE,
    SLAVE_NODE,
    SLAVE_START_SERVICE,
    SLAVE_STATE_TOPIC,
    SUPERVISOR_NODE,
)
from colpitts_msgs.msg import ControlInput, OscillatorState


def expected_endpoints(*, recording: bool) -> dict[str, tuple[set[str], set[str]]]:
    """topic -> (publisher node names, subscriber node names) the run needs before it starts."""
    recorder = {RECORDER_NODE} if recording else set()
    endpoints = {
        MASTER_STATE_TOPIC: ({MASTER_NODE}, {CONTROLLER_NODE, SUPERVISOR_NODE} | recorder),
        SLAVE_STATE_TOPIC: ({SLAVE_NODE}, {CONTROLLER_NODE, MASTER_NODE, SUPERVISOR_NODE} | recorder),
        CONTROL_TOPIC: ({CONTROLLER_NODE}, {SLAVE_NODE, SUPERVISOR_NODE} | recorder),
    }
    if recording:
        endpoints[CLOCK_TOPIC] = ({MASTER_NODE}, recorder)
        endpoints[PARAMETER_EVENTS_TOPIC] = ({CONTROLLER_NODE}, recorder)
    return endpoints


class SupervisorNode(Node):
    """Collects a run of ``n_steps`` steps of ``dt`` and drives it through the nodes' services."""

    def __init__(self, *, n_steps: int, dt: float, recording: bool) -> None:
        super().__init__(SUPERVISOR_NODE)
        self.n_steps, self.dt = n_steps, dt
        self._endpoints = expected_endpoints(recording=recording)
        self._master = np.full((n_steps + 1, 3), np.nan)
        self._slave = np.full((n_steps + 1, 3), np.nan)
        self._u = np.full(n_steps, np.nan)
        self._enabled = np.zeros(n_steps, dtype=bool)
        self._gains = np.full((n_steps, 3), np.nan)
        self.master_step = self.slave_step = self.control_step = -1
        self._subs = [
            self.create_subscription(OscillatorState, MASTER_STATE_TOPIC, self.on_master, OBSERVER_QOS),
            self.create_subscription(OscillatorState, SLAVE_STATE_TOPIC, self.on_slave, OBSERVER_QOS),
            self.create_subscription(ControlInput, CONTROL_TOPIC, self.on_control, OBSERVER_QOS),
        ]
        self.master_start = self.create_client(Trigger, MASTER_START_SERVICE)
        self.slave_start = self.create_client(Trigger, SLAVE_START_SERVICE)
        self.enable = self.create_client(SetBool, ENABLE_SERVICE)
        self.recorder_counts = self.create_client(Trigger, RECORDER_COUNTS_SERVICE) if recording else None

    def on_master(self, msg: OscillatorState) -> None:
        if msg.step <= self.n_steps:
            self._master[msg.step] = msg.x, msg.y, msg.z
            self.master_step = msg.step

    def on_slave(self, msg: OscillatorState) -> None:
        if msg.step <= self.n_steps:
            self._slave[msg.step] = msg.x, msg.y, msg.z
            self.slave_step = msg.step

    def on_control(self, msg: ControlInput) -> None:
        if msg.step < self.n_steps:
            k = msg.step
            self._u[k], self._enabled[k] = msg.u, msg.enabled
            self._gains[k] = msg.k1, msg.k2, msg.k3
            self.control_step = k

    def complete(self) -> bool:
        """Every state up to step N and every input up to step N - 1 received."""
        return self.slave_step == self.n_steps == self.master_step and self.control_step == self.n_steps - 1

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
                return f"{topic}: no endpoint of {', '.join(missing)} yet"
        for sub in self._subs:
            if sub.get_publisher_count() < 1:
                return f"{sub.topic_name}: publisher not matched yet"
        return None

    def recorder_expected(self) -> dict[str, int]:
        """Messages the recorder must have written before the ring may stop: all steps 0..N."""
        n = self.n_steps
        return {MASTER_STATE_TOPIC: n + 1, CLOCK_TOPIC: n + 1, SLAVE_STATE_TOPIC: n + 1, CONTROL_TOPIC: n}

    def record(self) -> RunRecord:
        """The arrays received (copies), with NaN where a message is missing."""
        return RunRecord(
            dt=self.dt,
            master=self._master.copy(),
            slave=self._slave.copy(),
            u=self._u.copy(),
            enabled=self._enabled.copy(),
            gains=self._gains.copy(),
        )
