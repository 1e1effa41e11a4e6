"""Test-session isolation: every pytest run gets its own ROS_DOMAIN_ID.

Nodes started by the tests inherit it, so two test runs on one machine never
hear each other; discovery stays on localhost (env.sh sets the range).
Also the fixtures that several test modules share.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from rclpy.node import Node


def _session_domain() -> int:
    """This session's ROS_DOMAIN_ID, one of 1..100 (safe for Fast DDS's port arithmetic) without 42 (left to users).

    Under pytest-xdist each worker is a session of its own: the workers of one run take consecutive domains from
    their common parent's PID, so they never share one; a plain run takes its own PID's.
    """
    worker = os.environ.get("PYTEST_XDIST_WORKER")  # "gw0", "gw1", ... in a worker; unset in a plain run
    seed = os.getppid() * 8 + int(worker[2:]) if worker else os.getpid()
    domains = [domain for domain in range(1, 101) if domain != 42]
    return domains[seed % len(domains)]


os.environ["ROS_DOMAIN_ID"] = str(_session_domain())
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


@pytest.fixture(scope="session")
def simulated_bag(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """``simulated_bag(t_final=, enable_at=, chunk_size=)``: a new bag of an offline run (h = 1 ms, k1 = 0, k3 = 2.5)
    as the graph would record it, in ``chunk_size``-byte chunks; its path."""
    from colpitts_analysis.simulated_bag import write_trajectory_bag  # here, not at collection: most tests need none
    from colpitts_core.gains import Gains
    from colpitts_core.scenario import Scenario
    from colpitts_core.simulate import simulate
    from colpitts_recorder.bag_writer import WriterOptions

    def make(*, t_final: float, enable_at: float, chunk_size: int) -> Path:
        path = tmp_path_factory.mktemp("bag") / "run"
        trajectory = simulate(Scenario(dt=1e-3, t_final=t_final, enable_at=enable_at), Gains(k1=0.0, k3=2.5))
        write_trajectory_bag(path, trajectory, options=WriterOptions(chunk_size=chunk_size))
        return path

    return make
