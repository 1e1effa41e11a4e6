"""The one rule for a real setting: a finite int or float, not a bool; shared by every validated value of the core.

``bool`` is an ``int`` to Python, so ``isinstance(True, (int, float))`` holds: a flag passed where a number belongs
would otherwise be taken for 1.0. numpy's float64 is a ``float`` and passes.
"""

from __future__ import annotations

import math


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
