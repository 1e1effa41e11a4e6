"""The rules for a number setting, shared by every validated value of the core.

A real is a finite int or float, not a bool; an integer is an int or a numpy integer scalar, not a bool.
``bool`` is an ``int`` to Python, so ``isinstance(True, (int, float))`` holds: a flag passed where a number belongs
would otherwise be taken for 1. numpy's float64 is a ``float`` and passes as a real; numpy's integers are not
``int`` but are accepted as integers (a count read from an array), and ``numpy.bool_`` is neither.
"""

from __future__ import annotations

import math

import numpy as np


def is_real(value: object) -> bool:
    """Whether ``value`` is an int or a float, not a bool (finite or not)."""
    return not isinstance(value, bool) and isinstance(value, (int, float))


def is_finite_real(value: object) -> bool:
    """Whether ``value`` is a finite int or float, not a bool."""
    return is_real(value) and math.isfinite(value)


def finite_real(name: str, value: object, error: type[Exception] = ValueError) -> float:
    """``value`` as a float if it is a finite real (not a bool), else ``error`` naming ``name``."""
    if not is_finite_real(value):
        raise error(f"{name} must be a finite number, got {value!r}")
    return float(value)


def integer(
    name: str, value: object, error: type[Exception] = ValueError, *, minimum: int, maximum: int | None = None
) -> int:
    """``value`` as an int if it is an integer (not a bool) in [``minimum``, ``maximum``], else ``error``.

    ``maximum`` None: no upper bound. The message names ``name``, the value and the bound.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise error(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    number = int(value)
    if maximum is None and number < minimum:
        raise error(f"{name} must be >= {minimum}, got {number}")
    if maximum is not None and not minimum <= number <= maximum:
        raise error(f"{name} must lie in [{minimum}, {maximum}], got {number}")
    return number
