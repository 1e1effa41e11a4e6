"""Pieces every node of the ring shares: the non-finite fault, state messages, the spin-until-shutdown main.

A node that would publish a non-finite value raises ``NonFiniteError`` from
its callback instead; ``run`` logs it and returns exit status 1, so the
launcher sees the node die and ends the run with a non-zero exit.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Callable

import numpy as np
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription

from colpitts_graph.spinner import Spinner
from colpitts_msgs.msg import OscillatorState

FAULT_EXIT_STATUS = 1
BAD_PARAMETER_EXIT_STATUS = 2


def declare_step_size(node: Node) -> float:
    """Declare the read-only ``rate_hz`` parameter (steps per second of sim time); return h = 1 / rate_hz."""
    node.declare_parameter(
        "rate_hz",
        1000.0,
        ParameterDescriptor(
            description="Steps per second of sim time; the step is h = 1 / rate_hz seconds.",
            floating_point_range=[FloatingPointRange(from_value=1.0, to_value=1e6)],
            read_only=True,
        ),
    )
    return 1.0 / node.get_parameter("rate_hz").value


def declare_initial_state(node: Node, default: tuple[float, float, float], *, who: str) -> tuple[float, float, float]:
    """Declare the read-only ``initial_state`` parameter (x, y, z at t = 0) and return it, checked for 3 components."""
    node.declare_parameter(
        "initial_state",
        list(default),
        ParameterDescriptor(description=f"{who} state (x, y, z) at t = 0.", read_only=True),
    )
    state = tuple(float(v) for v in node.get_parameter("initial_state").value)
    if len(state) != 3:
        raise ValueError(f"initial_state must have 3 components, got {len(state)}")
    return state  # type: ignore[return-value]


class NonFiniteError(RuntimeError):
    """A state or control value is NaN or infinite; the message says which and at which step."""


def check_finite(what: str, step: int, values: tuple[float, ...]) -> None:
    """Raise ``NonFiniteError`` naming ``what`` and ``step`` if any of ``values`` is not finite."""
    if not all(math.isfinite(v) for v in values):
        raise NonFiniteError(f"non-finite {what} at step {step}: {values!r}; not published, stopping")


def declare_min_subscribers(node: Node, topic: str) -> int:
    """Declare and read the ``min_subscribers`` parameter: matches ``topic`` needs before the node publishes."""
    node.declare_parameter(
        "min_subscribers",
        1,
        ParameterDescriptor(
            description=f"Matched subscriptions {topic} needs before the first message (the launcher sets it, "
            "so that no subscriber it waits for, e.g. a recorder, misses the start).",
            integer_range=[IntegerRange(from_value=0, to_value=100)],
            read_only=True,
        ),
    )
    return node.get_parameter("min_subscribers").value


def connection_gap(
    node: Node, publisher: Publisher, *, min_subscribers: int, subscription: Subscription | None = None
) -> str | None:
    """What is missing before ``publisher`` may publish its first message, or None.

    It must have matched at least ``min_subscribers`` subscriptions and every subscription this node
    sees in the graph; ``subscription`` (if given) must have matched a publisher.
    """
    needed = max(min_subscribers, node.count_subscribers(publisher.topic_name))
    matched = publisher.get_subscription_count()
    if matched < needed:
        return f"{matched}/{needed} subscriptions of {publisher.topic_name} matched"
    if subscription is not None and subscription.get_publisher_count() < 1:
        return f"no publisher of {subscription.topic_name} matched"
    return None


class PublishLog:
    """``time.perf_counter()`` (CLOCK_MONOTONIC, one clock for every process of the machine) of each message
    a node publishes, written as .npz at shutdown to the node's ``timing_file`` parameter ('' = not kept).

    The launcher compares the master's and the slave's logs: latency and overruns on one clock, no extra hop.
    """

    def __init__(self, node: Node) -> None:
        node.declare_parameter(
            "timing_file",
            "",
            ParameterDescriptor(
                description="Where to write the publish times (.npz) at shutdown; empty: not kept.", read_only=True
            ),
        )
        self.path = node.get_parameter("timing_file").value
        self.published: list[float] = []

    def mark(self) -> None:
        """Record the publish time of the message about to be published."""
        self.published.append(time.perf_counter())

    def write(self, **extra: float) -> None:
        """Write ``published`` (and ``extra`` scalars) to the timing file, if one was given."""
        if self.path:
            np.savez(self.path, published=np.asarray(self.published), **extra)


def state_message(msg: OscillatorState, *, step: int, dt: float, state: tuple[float, float, float]) -> OscillatorState:
    """Fill ``msg`` with the state at step ``step`` (t = step * dt, stamped with that sim time)."""
    t = step * dt
    msg.step = step
    msg.t = t
    nanoseconds = round(t * 1e9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(nanoseconds, 1_000_000_000)
    msg.x, msg.y, msg.z = state
    return msg


def run(make_node: Callable[[], Node], args: list[str] | None) -> int:
    """The ``main`` of a ring node: init, construct, spin until SIGINT/SIGTERM or a fault; the exit status.

    The node is spun by a ``Spinner``; a node with ``next_deadline()`` and ``on_deadline()`` methods
    is woken at those times (the master's pacing).

    A bad parameter (range, type, an inadmissible value) is one line on stderr and exit status 2.
    """
    # rclpy's own SIGINT handler would raise KeyboardInterrupt anywhere, even inside a take; a flag the
    # spin loop polls ends the node between two messages instead.
    stop_requested = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop_requested.append(signum))
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = make_node()
    except (ValueError, ParameterException) as error:
        print(f"{sys.argv[0]}: error: {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return BAD_PARAMETER_EXIT_STATUS
    spinner = Spinner(
        node, deadline=getattr(node, "next_deadline", None), on_deadline=getattr(node, "on_deadline", None)
    )
    status = 0
    try:
        spinner.spin(stop=lambda: bool(stop_requested))
    except NonFiniteError as error:
        node.get_logger().error(str(error))
        status = FAULT_EXIT_STATUS
    finally:
        spinner.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return status
