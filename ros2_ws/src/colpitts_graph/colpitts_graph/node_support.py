"""Pieces every node of the ring shares: the non-finite fault, state messages, the spin-until-shutdown main.

A node that would publish a non-finite value raises ``NonFiniteError`` from
its callback instead; ``spin`` logs it and returns exit status 1, so the
launcher sees the node die and ends the run with a non-zero exit.
"""

from __future__ import annotations

import math

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from colpitts_msgs.msg import OscillatorState

FAULT_EXIT_STATUS = 1


class NonFiniteError(RuntimeError):
    """A state or control value is NaN or infinite; the message says which and at which step."""


def check_finite(what: str, step: int, values: tuple[float, ...]) -> None:
    """Raise ``NonFiniteError`` naming ``what`` and ``step`` if any of ``values`` is not finite."""
    if not all(math.isfinite(v) for v in values):
        raise NonFiniteError(f"non-finite {what} at step {step}: {values!r}; not published, stopping")


def state_message(msg: OscillatorState, *, step: int, dt: float, state: tuple[float, float, float]) -> OscillatorState:
    """Fill ``msg`` with the state at step ``step`` (t = step * dt, stamped with that sim time)."""
    t = step * dt
    msg.step = step
    msg.t = t
    nanoseconds = round(t * 1e9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(nanoseconds, 1_000_000_000)
    msg.x, msg.y, msg.z = state
    return msg


def spin(node: Node) -> int:
    """Spin ``node`` until Ctrl-C, external shutdown or a fault; destroy it; return the exit status."""
    status = 0
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except NonFiniteError as error:
        node.get_logger().error(str(error))
        status = FAULT_EXIT_STATUS
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status
