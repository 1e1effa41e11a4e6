"""Test-session isolation: every pytest run gets its own ROS_DOMAIN_ID.

Nodes started by the tests inherit it, so two test runs on one machine never
hear each other; discovery stays on localhost (env.sh sets the range).
Also the fixtures that several test modules share.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from rclpy.node import Node

# Domain IDs 1..100 are safe for Fast DDS port arithmetic; 0 and 42 are left to users.
_domain = 1 + os.getpid() % 100
if _domain == 42:
    _domain = 43
os.environ["ROS_DOMAIN_ID"] = str(_domain)
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


@pytest.fixture
def context():
    """rclpy initialised for the test, shut down after it (a module may define its own, e.g. with arguments)."""
    import rclpy  # here, not at collection: most tests need no ROS

    rclpy.init()
    yield
    rclpy.shutdown()


@pytest.fixture(scope="module")
def client(request: pytest.FixtureRequest) -> Iterator[Node]:
    """A node of the module's own for calling other nodes' parameter services (``colpitts_graph.params``)."""
    from colpitts_graph.params import parameter_client_node  # here, not at collection: most tests need no ROS

    with parameter_client_node(name=f"_{request.module.__name__}_{os.getpid()}") as node:
        yield node
