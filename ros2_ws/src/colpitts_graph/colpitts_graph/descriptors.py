"""One way to declare a node's parameter: with a description, its range and whether it is read-only.

Every parameter of our nodes is declared through ``declare_described``, so that ``ros2 param describe`` shows
the same kind of descriptor everywhere and the range's type follows the default's (an ``int`` default gets an
``IntegerRange``, a ``float`` one a ``FloatingPointRange``), which is what rclpy checks a set value against.
"""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

ParameterValue = bool | int | float | str | list[float]


def range_descriptor(
    default: ParameterValue, value_range: tuple[float, float] | None
) -> dict[str, list[FloatingPointRange] | list[IntegerRange]]:
    """The descriptor's range field for ``default``'s type: ``{}`` without a range."""
    if value_range is None:
        return {}
    low, high = value_range
    if isinstance(default, bool) or not isinstance(default, int | float):
        raise TypeError(f"a range needs an int or float default, got {default!r}")
    if isinstance(default, int):
        return {"integer_range": [IntegerRange(from_value=int(low), to_value=int(high))]}
    return {"floating_point_range": [FloatingPointRange(from_value=float(low), to_value=float(high))]}


def declare_described(
    node: Node,
    name: str,
    default: ParameterValue,
    description: str,
    *,
    value_range: tuple[float, float] | None = None,
    read_only: bool = True,
) -> ParameterValue:
    """Declare ``name`` on ``node`` with a descriptor and return its value (the override given, else ``default``).

    Parameters
    ----------
    value_range
        ``(low, high)``, both included; an ``IntegerRange`` for an ``int`` default, else a ``FloatingPointRange``.
    read_only
        Most of our parameters are read once, as the node is made; only a node that acts on a set (the
        controller's gains) declares them writable.
    """
    descriptor = ParameterDescriptor(
        description=description, read_only=read_only, **range_descriptor(default, value_range)
    )
    node.declare_parameter(name, default, descriptor)
    return node.get_parameter(name).value
