"""A node's liveness and progress at a low rate, on /diagnostics (diagnostic_msgs/DiagnosticArray).

Every ``HEARTBEAT_PERIOD_S`` of steady time (not sim time: a heartbeat must
go on when the run's clock stops) a ring node publishes one DiagnosticStatus
named after itself, whose key-value pairs say where it is (``step`` and what
the node adds). That is what the launcher supervises: liveness (a node silent
for a second is frozen or gone) and progress, at 10 messages per second and
node instead of a copy of every ring message. ``ros2 topic echo /diagnostics``
and the standard diagnostics tools show the same.
"""

from __future__ import annotations

import socket
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node

from colpitts_graph.node_support import steady_timer
from colpitts_graph.topics import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC

HEARTBEAT_PERIOD_S = 0.1

Status = tuple[bytes, str, dict[str, object]]
"""(level: DiagnosticStatus.OK/WARN/ERROR, message, values) of one heartbeat."""


class Heartbeat:
    """Publishes ``status()`` of ``node`` on ``topic`` (/diagnostics) every ``HEARTBEAT_PERIOD_S`` s, and on
    ``publish()``."""

    def __init__(self, node: Node, status: Callable[[], Status], *, topic: str = DIAGNOSTICS_TOPIC) -> None:
        self._node, self._status = node, status
        self._publisher = node.create_publisher(DiagnosticArray, topic, DIAGNOSTICS_QOS)
        self._name = node.get_fully_qualified_name()
        self._hardware_id = socket.gethostname()
        steady_timer(node, HEARTBEAT_PERIOD_S, self.publish)

    def publish(self) -> None:
        """Publish the node's status now (the timer calls it; a node calls it when something changes)."""
        level, message, values = self._status()
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [
            DiagnosticStatus(
                level=level,
                name=self._name,
                message=message,
                hardware_id=self._hardware_id,
                values=[KeyValue(key=key, value=str(value)) for key, value in values.items()],
            )
        ]
        self._publisher.publish(msg)

    def flush(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` until every subscriber acknowledged what was published (before the node goes)."""
        return self._publisher.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))
