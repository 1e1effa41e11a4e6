"""The graph's Fast DDS profile: middleware settings that rclpy's QoS cannot express, for the node processes.

``fastdds_profiles.xml`` (next to this module) is the default DataWriter profile
of every process of the graph (``use_graph_profile``, called before
``rclpy.init`` by ``colpitts_graph.node_support.spin_nodes`` and the recorder;
the launcher's is ``colpitts_bringup.transport.run_profile``, which its
processes inherit): a writer heartbeat period of 50 ms instead of Fast DDS's
3 s (the file says why). It changes when the middleware acknowledges and
repairs samples, nothing a subscriber or a recorder sees: topics, types and QoS
(rmw_fastrtps applies the node's history, depth, reliability and durability
over the profile) stay. It names no transports: those stay ROS 2's (the file
says why).

A profile the user names in ``FASTRTPS_DEFAULT_PROFILES_FILE`` (Fast DDS 2.x's
variable) is theirs and is used instead, as it is.
"""

from __future__ import annotations

import os
from pathlib import Path

PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
PROFILES_FILE = Path(__file__).with_name("fastdds_profiles.xml")


def use_graph_profile() -> str:
    """Make ``PROFILES_FILE`` this process's Fast DDS default profile unless ``PROFILES_ENV`` names one already;
    the profile file in force. Before the middleware starts (``rclpy.init``): Fast DDS reads it once."""
    return os.environ.setdefault(PROFILES_ENV, str(PROFILES_FILE))
