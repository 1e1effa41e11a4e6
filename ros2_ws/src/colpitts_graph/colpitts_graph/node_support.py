"""What the graph's node processes share: the common parameters (``rate_hz``, ``initial_state``,
``min_subscribers``) and the check that every given one is declared, the connection check, the faults (a
non-finite value, a foreign publisher), steady timers, stamped state messages, ``run_parameters``, and ``spin_nodes``,
the main of a node process or a node container (the ring's, the live view's).

A node that would publish (or integrate) a non-finite value raises ``NonFiniteError`` from
its callback instead, and one whose ring topic gets a second publisher raises
``ForeignPublisherError`` (``PublisherGuard``); ``spin_nodes`` logs either under that
node's name and returns exit status 1, so the launcher sees the process end
and ends the run with a non-zero exit.
"""

from __future__ import annotations

import gc
import math
import signal
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

import rclpy
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Header

from colpitts_core.cli_support import check_ros_domain_id
from colpitts_core.scratch import ScratchDirectoryError
from colpitts_graph.dds_profile import use_graph_profile
from colpitts_graph.descriptors import declare_described
from colpitts_graph.identity import PublisherIdentity
from colpitts_graph.realtime import lock_memory_if_asked
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import RUN_PARAMETERS_QOS, RUN_PARAMETERS_TOPIC, absolute_name

FAULT_EXIT_STATUS = 1
BAD_PARAMETER_EXIT_STATUS = 2
RATE_RANGE_HZ = (1.0, 1e6)  # the admissible rate_hz, declared by every ring node and checked by the launcher


def declare_step_size(node: Node) -> float:
    """Declare the read-only ``rate_hz`` parameter (steps per second of sim time); return h = 1 / rate_hz."""
    rate_hz = declare_described(
        node,
        "rate_hz",
        1000.0,
        "Steps per second of sim time; the step is h = 1 / rate_hz seconds.",
        value_range=RATE_RANGE_HZ,
    )
    return 1.0 / rate_hz


def declare_initial_state(node: Node, default: tuple[float, float, float], *, who: str) -> tuple[float, float, float]:
    """Declare the read-only ``initial_state`` parameter (x, y, z at t = 0) and return it, checked for 3 components."""
    value = declare_described(node, "initial_state", list(default), f"{who} state (x, y, z) at t = 0.")
    state = tuple(float(v) for v in value)
    if len(state) != 3:
        raise ValueError(f"initial_state must have 3 components, got {len(state)}")
    return state  # type: ignore[return-value]


class RingFaultError(RuntimeError):
    """The run cannot go on correctly (``spin_nodes`` logs it under ``node_name`` and exits 1); the message says why."""

    def __init__(self, node_name: str, message: str) -> None:
        super().__init__(message)
        self.node_name = node_name


class NonFiniteError(RingFaultError):
    """A state or control value is NaN or infinite; the message says which and at which step."""


class ForeignPublisherError(RingFaultError):
    """A node other than the graph's own publishes on a ring topic; the message names it and the topic."""


def check_finite(
    node: Node, what: str, step: int, values: tuple[float, ...], *, received: tuple[str, str] | None = None
) -> None:
    """Raise ``NonFiniteError`` from ``node`` naming ``what`` and ``step`` if any of ``values`` is not finite.

    ``received = (topic, publisher)`` for a value the node was sent rather than one it computed: the message
    then blames the source, not the node that would have integrated it.
    """
    # A NaN or an infinity makes the sum NaN or infinite, so a finite sum clears every value at once (the step's
    # common case, a quarter of the per-value test's cost); an overflowing sum of finite values is looked at value
    # by value.
    if math.isfinite(sum(values)) or all(math.isfinite(v) for v in values):
        return
    if received is None:
        message = f"non-finite {what} at step {step}: {values!r}; not published, stopping"
    else:
        topic, publisher = (node.resolve_topic_name(received[0]), absolute_name(received[1], node.get_namespace()))
        message = f"non-finite {what} received on {topic} from {publisher} at step {step}: {values!r}; stopping"
    raise NonFiniteError(node.get_name(), message)


def steady_timer(node: Node, period_s: float, callback: Callable[[], None]) -> None:
    """A timer of ``node`` on the steady clock: it fires when the run's (sim) clock stands still, too."""
    node.create_timer(period_s, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


PUBLISHER_CHECK_PERIOD_S = 0.1


class PublisherGuard:
    """Ends the node's run (``ForeignPublisherError``) once any endpoint but the run's own publishes on a topic
    it subscribes to: a second publisher's messages would be integrated as if they were the ring's.

    Checked from the ROS graph every ``PUBLISHER_CHECK_PERIOD_S`` of steady time, so no per-message cost; a
    publisher is noticed within that period of its discovery. Publishers are told apart by identity
    (``colpitts_graph.identity``): the first endpoint of the expected node is pinned by its GID, and any other,
    a second node of the same name included, is foreign.
    """

    def __init__(self, node: Node, expected: dict[str, str]) -> None:
        self._node = node
        self._identity = PublisherIdentity.of_node(node, {topic: {name} for topic, name in expected.items()})
        steady_timer(node, PUBLISHER_CHECK_PERIOD_S, self.check)

    def check(self) -> None:
        foreign = self._identity.first_foreign(self._node, now=time.monotonic())
        if foreign is not None:
            raise ForeignPublisherError(self._node.get_name(), f"{foreign.message}; stopping")


def declare_min_subscribers(node: Node, topic: str, *, name: str = "min_subscribers", default: int = 1) -> int:
    """Declare and read the parameter ``name`` (``min_subscribers``): matches ``topic`` needs before the node
    publishes."""
    return declare_described(
        node,
        name,
        default,
        f"Matched subscriptions {topic} needs before the first message (the launcher sets it, "
        "so that no subscriber it waits for, e.g. a recorder, misses the start).",
        value_range=(0, 100),
    )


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


def serialized_publish(publisher: Publisher) -> Callable[[bytes], None]:
    """``publisher``'s publish of a serialized message, ``publish(data: bytes)``, straight to rcl.

    ``Publisher.publish`` looks at the message's type and takes the handle's guard on every call (3 of the 7 us of a
    publish here with no reader); a ring node publishes bytes only (``colpitts_graph.cdr``), from its own
    callbacks, while the node and so its publisher exist. The same rcl call, the same message on the wire.
    """
    return publisher.handle.publish_raw


def stamp(t: float) -> tuple[int, int]:
    """(sec, nanosec) of the sim time ``t`` (s), to the nanosecond: the stamp of a ring message and /clock."""
    return divmod(round(t * 1e9), 1_000_000_000)


def set_stamp(header: Header, t: float) -> None:
    """Stamp ``header`` with the sim time ``t`` (s), as /clock publishes it."""
    header.stamp.sec, header.stamp.nanosec = stamp(t)


def check_overrides_declared(node: Node) -> None:
    """ValueError naming the parameters given to ``node`` (``--params-file``, ``-p``) that it does not declare.

    rclpy ignores an override of an undeclared parameter without a word, so a misspelt gain in a params file would
    run the paper's gains instead. rclpy keeps the overrides and the declared parameters in private attributes only.
    """
    unknown = sorted(set(node._parameter_overrides) - set(node._parameters))
    if unknown:
        raise ValueError(
            f"{node.get_fully_qualified_name()} has no parameter {', '.join(map(repr, unknown))} "
            f"(its parameters: {', '.join(sorted(node._parameters))})"
        )


def program_name() -> str:
    """How this process calls itself in messages: the module run with ``python -m`` (``colpitts_slave``,
    ``colpitts_graph.container``), else the script's name."""
    spec = getattr(sys.modules["__main__"], "__spec__", None)
    return spec.name.removesuffix(".__main__") if spec is not None else Path(sys.argv[0]).name


def publish_run_parameters(node: Node) -> None:
    """Publish every parameter of ``node`` once on ``run_parameters`` (a ``ParameterEvent`` naming the node, all its
    parameters as new ones), latched: a bag of the run then holds the values the run started with, which rclpy's
    /parameter_events announced before any recorder was there. The node keeps the publisher, which serves late
    joiners."""
    publisher = node.create_publisher(ParameterEvent, RUN_PARAMETERS_TOPIC, RUN_PARAMETERS_QOS)
    event = ParameterEvent(node=node.get_fully_qualified_name(), stamp=node.get_clock().now().to_msg())
    event.new_parameters = [p.to_parameter_msg() for _, p in sorted(node.get_parameters_by_prefix("").items())]
    publisher.publish(event)


HELP_OPTIONS = ("-h", "--help")


def help_requested(argv: Sequence[str]) -> bool:
    """Whether ``argv`` (``sys.argv``: the program, then its arguments) asks for ``--help`` outside ``--ros-args``."""
    return any(arg in HELP_OPTIONS for arg in remove_ros_args(list(argv))[1:])


def node_usage(prog: str, node_classes: Sequence[Callable[[], Node]]) -> str:
    """The ``--help`` text of a node process: how to give it parameters, and what each node is."""
    nodes = "\n".join(
        f"  {getattr(node, '__name__', node)}: {(node.__doc__ or '').strip().splitlines()[0]}" for node in node_classes
    )
    return (
        f"usage: {prog} [--ros-args [-p NAME:=VALUE ...] [--params-file FILE.yaml] [-r __ns:=/NS] ...]\n\n"
        f"ROS 2 node process; it runs until SIGINT or SIGTERM.\n{nodes}\n\n"
        "Each parameter is declared with a description and a range: `python -m colpitts_bringup.param list|describe "
        "NODE` while it runs; docs/node-graph.md lists them."
    )


def before_ros(args: list[str] | None, *, prog: str, usage: Callable[[], str]) -> int | None:
    """What a node process does before it joins ROS: the exit status if it must not (``--help``: ``usage()``
    printed, 0; a ROS_DOMAIN_ID Fast DDS cannot use: one line, 2), else None. ``args``: rclpy's (None: sys.argv)."""
    if help_requested(sys.argv if args is None else args):
        print(usage())
        return 0
    try:
        check_ros_domain_id()
    except ValueError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return BAD_PARAMETER_EXIT_STATUS
    return None


def spin_nodes(node_classes: Sequence[Callable[[], Node]], args: list[str] | None, *, batch_s: float = 0.0) -> int:
    """The ``main`` of a node process or of a node container: init, construct, spin until SIGINT/SIGTERM or a fault.

    One ``Spinner`` spins every node made from ``node_classes``, in this process, in one loop; the nodes do
    not know whether they share it. Returns the exit status: 0, or 1 after a fault (a ``RingFaultError`` from a
    callback: a non-finite value, a foreign publisher; or its publish log's directory does not fit on this host's
    disk: one line), or 2 for a bad parameter (range, type, an
    inadmissible value, one the node does not have: one line on stderr), or a ROS_DOMAIN_ID Fast DDS cannot use.
    ``--help`` prints ``node_usage`` and returns 0, starting nothing. ``batch_s``: ``Spinner.spin``'s.
    """
    done = before_ros(args, prog=program_name(), usage=lambda: node_usage(program_name(), node_classes))
    if done is not None:
        return done
    # rclpy's own SIGINT handler would raise KeyboardInterrupt anywhere, even inside a take; a flag the
    # spin loop polls ends the nodes between two messages instead.
    stop_requested = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop_requested.append(signum))
    use_graph_profile()  # the middleware's settings of the graph (colpitts_graph.dds_profile), read at init
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Node] = []
    try:
        for node_class in node_classes:
            nodes.append(node_class())
            check_overrides_declared(nodes[-1])
    except (ValueError, ParameterException, ScratchDirectoryError) as error:
        print(f"{program_name()}: error: {error}", file=sys.stderr)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        return FAULT_EXIT_STATUS if isinstance(error, ScratchDirectoryError) else BAD_PARAMETER_EXIT_STATUS
    for node in nodes:
        publish_run_parameters(node)
        # Also warms the logging path up: a process's first log line took 31 ms here, a node's first 1 ms,
        # which in the middle of a real-time run (the controller's "enabled from step ...") is late steps.
        others = [other.get_name() for other in nodes if other is not node]
        node.get_logger().info(f"ready, in one process with {', '.join(others)}" if others else "ready")
    spinner = Spinner(nodes)
    # Asked by the launcher in real time: every page the nodes have and will have stays in RAM (no page faults
    # mid-run); refused (no right), the run goes on and the summary says so.
    if (refused := lock_memory_if_asked()) is not None:
        nodes[0].get_logger().warning(refused)
    # Everything made so far (the imports, rclpy, the nodes: ~70,000 objects) lives as long as the process;
    # frozen, it is no longer traversed by the collector, whose full passes took 15-17 ms in the middle of a
    # run (and each young pass over 1 ms): as many late steps at 1 kHz.
    gc.freeze()
    status = 0
    try:
        spinner.spin(stop=lambda: bool(stop_requested), batch_s=batch_s)
    except RingFaultError as error:
        get_logger(error.node_name).error(str(error))
        status = FAULT_EXIT_STATUS
    except Exception as error:  # a bug: its traceback, then the one line that says why the process exits 1
        traceback.print_exc()
        get_logger(program_name()).error(f"unexpected {type(error).__name__}: {error}; stopping")
        status = FAULT_EXIT_STATUS
    finally:
        spinner.close()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
