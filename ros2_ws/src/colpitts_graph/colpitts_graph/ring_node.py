"""What each node of the ring (master, slave, controller) is made with, and closes when it goes."""

from __future__ import annotations

import numpy as np
from rclpy.node import Node

from colpitts_graph.heartbeat import Heartbeat, Status
from colpitts_graph.node_support import PublisherGuard, declare_min_subscribers, declare_step_size
from colpitts_graph.parameter_service import RingParameterService
from colpitts_graph.publish_log import PublishLog
from colpitts_msgs.srv import PublishLogChunk


class RingNode(Node):
    """A ``Node`` of the ring: its parameter services, step size, publish log, heartbeat and publisher guard.

    Parameters
    ----------
    name
        The node's name.
    record
        The dtype of the node's publish log records.
    output_topic
        The topic the ring reads from this node: its ``min_subscribers`` parameter counts the matches it needs
        there before the first message.
    inputs
        topic -> the only node that may publish there (the ring topics this node subscribes to).

    It makes ``RingParameterService`` instead of rclpy's own, so that a parameter dump loads cleanly
    (``colpitts_graph.parameter_service``); ``self._h``, the step h = 1 / ``rate_hz`` s; ``self._min_subscribers``;
    ``self._log``, the log of every message the node publishes, on this host, served on ``~/publish_log`` to the
    launcher that drives the run (wherever it runs) and removed when the node is destroyed; ``self._heartbeat``, which
    publishes the subclass's ``status()`` on /diagnostics; and the ``PublisherGuard`` of ``inputs``.
    """

    def __init__(self, name: str, record: np.dtype, *, output_topic: str, inputs: dict[str, str]) -> None:
        super().__init__(name, start_parameter_services=False)
        self._parameter_service = RingParameterService(self)
        self._h = declare_step_size(self)
        self._min_subscribers = declare_min_subscribers(self, output_topic)
        self._log = PublishLog(self, record)
        self.create_service(PublishLogChunk, "~/publish_log", self._log.serve)
        self._heartbeat = Heartbeat(self, self.status)
        PublisherGuard(self, inputs)

    def status(self) -> Status:
        """The heartbeat's (level, message, values) now; each ring node says its own."""
        raise NotImplementedError

    def destroy_node(self) -> None:
        """Close the publish log before going."""
        self._log.close()
        super().destroy_node()
