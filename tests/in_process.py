"""Spinning nodes in the test's own process (``colpitts_graph.spinner.Spinner``), for the in-process ROS tests."""

from __future__ import annotations

import time
from collections.abc import Callable

from colpitts_graph.spinner import Spinner


def spin_until(
    spinner: Spinner, condition: Callable[[], object], timeout_s: float = 30.0, poll_s: float = 0.05
) -> None:
    """Spin ``spinner`` until ``condition()`` is truthy; AssertionError after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        spinner.spin_once(poll_s)
