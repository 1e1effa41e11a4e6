"""A foreign publisher for the tests of other hosts: ``python intruder.py TOPIC`` publishes rosgraph_msgs/Clock on
TOPIC as node /intruder every 10 ms until it is stopped."""

from __future__ import annotations

import contextlib
import sys

import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from colpitts_graph.topics import CLOCK_QOS

if __name__ == "__main__":
    rclpy.init()
    node = Node("intruder")
    publisher = node.create_publisher(Clock, sys.argv[1], CLOCK_QOS)
    node.create_timer(0.01, lambda: publisher.publish(Clock()))
    with contextlib.suppress(KeyboardInterrupt):
        rclpy.spin(node)
