"""Client side of the standard ROS 2 parameter services of a remote node.

Keyword-only functions over an rclpy ``Node``, modelled on ros2cli's ``ros2param.api``. Each call creates a client
on ``/<target>/<service>`` (``rcl_interfaces/srv``), waits until the server is matched, sends the request (a read
again after each second without an answer, a set once), spins the node until the response arrives or the deadline
passes, and destroys the client. These are the services that ``ros2 param`` uses, so the functions work against any
ROS 2 node and ``ros2 param`` works against ours.

The node must not be spinning in another executor during a call: each call spins it in a private executor. The
usual caller takes a short-lived node from ``parameter_client_node``.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterator, Sequence

import rclpy
import yaml
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, ParameterValue, SetParametersResult
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters, SetParametersAtomically
from rclpy.client import Client
from rclpy.context import Context
from rclpy.exceptions import NameValidationException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, get_parameter_value, parameter_value_to_python
from rclpy.signals import SignalHandlerOptions
from rclpy.validate_namespace import validate_namespace
from rclpy.validate_node_name import validate_node_name

__all__ = [
    "PARAMETER_SERVICES",
    "ParameterRejectedError",
    "ParameterServiceError",
    "absolute_node_name",
    "describe_parameters",
    "get_parameter_values",
    "get_parameters",
    "list_parameters",
    "parameter_client_node",
    "parameter_value_to_python",
    "parse_parameter_value",
    "set_parameters",
    "set_parameters_atomically",
    "wait_for_node_parameters",
]

# The services every node with parameter services offers (rclpy.parameter_service, rclcpp ParameterService).
PARAMETER_SERVICES = (
    "describe_parameters",
    "get_parameter_types",
    "get_parameters",
    "list_parameters",
    "set_parameters",
    "set_parameters_atomically",
)

# Graph polling period: short against a CLI's latency budget, long against the cost of one graph query.
_POLL_S = 0.01

# A server drops its response if our response reader is not matched yet when it answers (Fast DDS waits 100 ms,
# rclpy then only warns "failed to send response (timeout)"): a read unanswered for this long is sent again. A set
# is not: a server that is only slow (a busy machine) would apply it once per copy, each a parameter event, and
# would undo a set another client made in between.
_RESEND_S = 1.0

_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1


class ParameterServiceError(RuntimeError):
    """The remote node's parameter services are missing, did not answer in time, or the request made no sense."""


class ParameterRejectedError(ParameterServiceError):
    """The remote node refused a set; ``reason`` is the node's own reason."""

    def __init__(self, target: str, reason: str) -> None:
        super().__init__(f"node {target} rejected the parameters: {reason}")
        self.target = target
        self.reason = reason


def absolute_node_name(target: str) -> str:
    """Return the fully qualified name of ``target`` (``k`` or ``/ns/k``), as ros2cli does: a leading slash added.

    Raises
    ------
    ValueError
        If the name or its namespace is not a valid ROS name (one line, naming the input).
    """
    name = target if target.startswith("/") else f"/{target}"
    namespace, _, base = name.rpartition("/")
    try:
        validate_namespace(namespace or "/")
        validate_node_name(base)
    except NameValidationException as error:
        # rclpy's message spans three lines (name and a caret); keep the first.
        raise ValueError(f"invalid node name {target!r}: {str(error).splitlines()[0].rstrip(':')}") from None
    return name


def parse_parameter_value(text: str) -> ParameterValue:
    """Turn command-line text into a ``ParameterValue`` with ros2cli's YAML semantics.

    ``2`` is an integer, ``2.0`` a double, ``true`` a bool, ``[1.0, 2.0]`` a double array, anything else a string
    (as in ``ros2 param set``, which uses the same ``rclpy.parameter.get_parameter_value``). Text that YAML cannot
    scan at all, and a YAML mapping or date, is the string as typed (where rclpy would raise or keep the object).

    Raises
    ------
    ValueError
        If an integer does not fit in int64 (the message would fail only when sent).
    """
    try:
        value = get_parameter_value(text)
    except yaml.YAMLError:
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=text)
    except OverflowError:  # an integer array element beyond int64
        raise ValueError(f"integer out of the int64 range in {text!r}") from None
    _check_int64(value, what=repr(text))
    if value.type == ParameterType.PARAMETER_STRING and not isinstance(value.string_value, str):
        # rclpy stores YAML's mapping or date as is, which fails only when sent; ros2cli means the text.
        value.string_value = text
    return value


def _check_int64(value: ParameterValue, *, what: str) -> None:
    """An integer scalar beyond int64 is accepted by the message but fails when sent; catch it here."""
    if value.type == ParameterType.PARAMETER_INTEGER and not _INT64_MIN <= value.integer_value <= _INT64_MAX:
        raise ValueError(f"integer out of the int64 range: {what}")


def _parameter_msg(name: str, value: object) -> ParameterMsg:
    """A ``ParameterValue`` is sent as is; a Python value gets rclpy's type (float -> double, int -> integer)."""
    if isinstance(value, ParameterValue):
        message = ParameterMsg(name=name, value=value)
    else:
        try:
            message = Parameter(name, value=value).to_parameter_msg()
        except (TypeError, OverflowError):
            raise ValueError(
                f"parameter {name}: no ROS parameter type for {value!r} ({type(value).__name__})"
            ) from None
    _check_int64(message.value, what=f"parameter {name} = {value!r}")
    return message


def _wait_until(condition: Callable[[], bool], *, deadline: float) -> bool:
    """Poll ``condition`` until it holds or ``deadline`` (time.monotonic) passes; return its last value."""
    while not condition():
        if time.monotonic() >= deadline:
            return condition()
        time.sleep(_POLL_S)
    return True


def wait_for_node_parameters(node: Node, *, target: str, timeout_s: float) -> None:
    """Wait until all six parameter services of ``target`` are in the ROS graph.

    Raises
    ------
    ParameterServiceError
        After ``timeout_s`` seconds, naming the node and the services still missing (or that none appeared).
    """
    name = absolute_node_name(target)
    wanted = {f"{name}/{service}" for service in PARAMETER_SERVICES}

    def missing() -> set[str]:
        return wanted - {service for service, _ in node.get_service_names_and_types()}

    if _wait_until(lambda: not missing(), deadline=time.monotonic() + timeout_s):
        return
    absent = missing()
    if absent == wanted:
        raise ParameterServiceError(f"node {name} not found: no parameter services within {timeout_s:g} s")
    services = ", ".join(sorted(service.rsplit("/", 1)[1] for service in absent))
    raise ParameterServiceError(f"node {name}: parameter services missing after {timeout_s:g} s: {services}")


def _exchange(
    executor: SingleThreadedExecutor, client: Client, request: object, *, deadline: float, resend: bool
) -> object | None:
    """Send ``request`` and spin until its response (returned) or ``deadline`` (None); if ``resend``, send it again
    after each ``_RESEND_S`` without a response."""
    while True:
        future = client.call_async(request)
        remaining = deadline - time.monotonic()
        executor.spin_until_future_complete(
            future, timeout_sec=max(0.0, min(_RESEND_S, remaining) if resend else remaining)
        )
        if future.done():
            return future.result()
        client.remove_pending_request(future)
        if not resend or remaining <= _RESEND_S:
            return None


def _call(
    node: Node,
    *,
    target: str,
    service: str,
    srv_type: type,
    request: object,
    timeout_s: float,
    read: bool = True,
    probe: object | None = None,
) -> object:
    """One request to ``/<target>/<service>``; the response, or ``ParameterServiceError`` after ``timeout_s``.

    A ``read`` is sent again after each ``_RESEND_S`` unanswered (a response the server dropped); a set
    (``read=False``) is sent once. Before it, ``probe`` (a request of the same service that changes nothing), if
    given, is sent until answered: its response proves that the server's responses reach this client, so that the
    set's own response is not the one dropped.
    """
    name = absolute_node_name(target)
    service_name = f"{name}/{service}"
    deadline = time.monotonic() + timeout_s
    client = node.create_client(srv_type, service_name)
    executor = SingleThreadedExecutor(context=node.context)
    try:
        # Poll the match ourselves: Client.wait_for_service sleeps in steps of 0.25 s.
        if not _wait_until(client.service_is_ready, deadline=deadline):
            raise ParameterServiceError(f"node {name} not found: no service {service_name} within {timeout_s:g} s")
        executor.add_node(node)
        unanswered = f"node {name}: no response from {service_name} within {timeout_s:g} s"
        if probe is not None and _exchange(executor, client, probe, deadline=deadline, resend=True) is None:
            raise ParameterServiceError(unanswered)
        response = _exchange(executor, client, request, deadline=deadline, resend=read)
        if response is None:
            raise ParameterServiceError(unanswered if read else f"{unanswered} (the node may have applied the set)")
        return response
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_client(client)


def _names_phrase(names: Sequence[str]) -> str:
    return f"parameter {names[0]}" if len(names) == 1 else f"one of the parameters {', '.join(names)}"


# The services that take a list of names and answer one item per name: their type and the response's list field.
_PER_NAME_SERVICES = {
    "get_parameters": (GetParameters, "values"),
    "describe_parameters": (DescribeParameters, "descriptors"),
}


def _call_for_names(node: Node, *, target: str, service: str, names: Sequence[str], timeout_s: float) -> list:
    """One request for ``names`` to ``/<target>/<service>`` (one of ``_PER_NAME_SERVICES``); its answers, in order.

    Raises
    ------
    ParameterServiceError
        If the count of answers is not the count of names: a service that meets an undeclared name answers with
        nothing at all (rclpy and rclcpp alike).
    """
    srv_type, answers = _PER_NAME_SERVICES[service]
    names = list(names)
    response = _call(
        node,
        target=target,
        service=service,
        srv_type=srv_type,
        request=srv_type.Request(names=names),
        timeout_s=timeout_s,
    )
    result = list(getattr(response, answers))
    if len(result) != len(names):
        raise ParameterServiceError(f"node {absolute_node_name(target)} does not declare {_names_phrase(names)}")
    return result


def list_parameters(node: Node, *, target: str, timeout_s: float) -> list[str]:
    """Names of all parameters declared on ``target``, in the node's order."""
    response = _call(
        node,
        target=target,
        service="list_parameters",
        srv_type=ListParameters,
        request=ListParameters.Request(),
        timeout_s=timeout_s,
    )
    return list(response.result.names)


def get_parameter_values(
    node: Node, *, target: str, names: Sequence[str], timeout_s: float
) -> dict[str, ParameterValue]:
    """The ``ParameterValue`` messages of ``names`` on ``target`` (types kept, as ``ros2 param get`` needs them).

    Raises
    ------
    ParameterServiceError
        If a name is not declared: the service then answers with no values at all (rclpy and rclcpp alike).
    """
    values = _call_for_names(node, target=target, service="get_parameters", names=names, timeout_s=timeout_s)
    return dict(zip(names, values, strict=True))


def get_parameters(node: Node, *, target: str, names: Sequence[str], timeout_s: float) -> dict[str, object]:
    """The values of ``names`` on ``target`` as Python objects (float, int, bool, str, list, None if not set)."""
    values = get_parameter_values(node, target=target, names=names, timeout_s=timeout_s)
    return {name: parameter_value_to_python(value) for name, value in values.items()}


def describe_parameters(
    node: Node, *, target: str, names: Sequence[str], timeout_s: float
) -> list[ParameterDescriptor]:
    """The descriptors (type, description, ranges, read-only, constraints) of ``names`` on ``target``, in order."""
    return _call_for_names(node, target=target, service="describe_parameters", names=names, timeout_s=timeout_s)


def set_parameters(
    node: Node, *, target: str, values: dict[str, object], timeout_s: float
) -> list[SetParametersResult]:
    """Set each of ``values`` on its own (``/set_parameters``); one result per name, in order, rejections included.

    A value is a ``ParameterValue`` (from ``parse_parameter_value``) or a Python value typed as rclpy types it: an
    ``int`` stays an integer, so a double parameter rejects ``2`` and takes ``2.0``, exactly as with ``ros2 param``.
    """
    response = _call(
        node,
        target=target,
        service="set_parameters",
        srv_type=SetParameters,
        request=SetParameters.Request(parameters=[_parameter_msg(name, value) for name, value in values.items()]),
        timeout_s=timeout_s,
        read=False,
        probe=SetParameters.Request(),  # sets nothing: no callback, no parameter event (rclpy and rclcpp alike)
    )
    return list(response.results)


def set_parameters_atomically(node: Node, *, target: str, values: dict[str, object], timeout_s: float) -> None:
    """Set all of ``values`` in one transaction (``/set_parameters_atomically``): all are applied or none.

    Values are typed as in ``set_parameters``.

    Raises
    ------
    ParameterRejectedError
        With the node's reason, if the node refused the set (then none of the values was applied).
    """
    response = _call(
        node,
        target=target,
        service="set_parameters_atomically",
        srv_type=SetParametersAtomically,
        request=SetParametersAtomically.Request(
            parameters=[_parameter_msg(name, value) for name, value in values.items()]
        ),
        timeout_s=timeout_s,
        read=False,  # no probe: an empty atomic set runs the node's callbacks and publishes a parameter event
    )
    if not response.result.successful:
        raise ParameterRejectedError(absolute_node_name(target), response.result.reason)


@contextlib.contextmanager
def parameter_client_node(*, name: str | None = None) -> Iterator[Node]:
    """A short-lived node for parameter calls, in its own rclpy context (initialised here, shut down on exit).

    The private context makes it usable whether or not the caller has called ``rclpy.init``; no signal handlers are
    installed, so Ctrl-C stays an ordinary ``KeyboardInterrupt``. The default name ``_colpitts_param_<pid>`` is
    hidden (leading underscore) and unique per process; the node offers no parameter services of its own.
    """
    context = Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node(
            name or f"_colpitts_param_{os.getpid()}",
            context=context,
            start_parameter_services=False,
            enable_rosout=False,
        )
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
