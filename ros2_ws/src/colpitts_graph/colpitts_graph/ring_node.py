"""What each node of the ring (master, slave, controller) is made with, and closes when it goes."""

from __future__ import annotations

import numpy as np
from rclpy.node import Node

from colpitts_graph.node_support import declare_step_size
from colpitts_graph.parameter_service import RingParameterService
from colpitts_graph.publish_log import PublishLog


class RingNode(Node):
    """A ``Node`` with the ring's parameter services, its step size and its publish log.

    ``RingParameterService`` instead of rclpy's own, so that a parameter dump loads cleanly
    (``colpitts_graph.parameter_service``); ``self._h``, the step h = 1 / ``rate_hz`` s; ``self._log``, the log of
    every message the node publishes, with records of ``record``, closed (its last block written) when the node is
    destroyed, so that the launcher reads a complete log once the process has ended.
    """

    def __init__(self, name: str, record: np.dtype) -> None:
        super().__init__(name, start_parameter_services=False)
        self._parameter_service = RingParameterService(self)
        self._h = declare_step_size(self)
        self._log = PublishLog(self, record)

    def destroy_node(self) -> None:
        """Close the publish log before going."""
        self._log.close()
        super().destroy_node()
