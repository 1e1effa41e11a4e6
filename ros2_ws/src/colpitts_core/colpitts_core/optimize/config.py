"""Validation shared by the optimisers' frozen configuration dataclasses."""

from __future__ import annotations

from colpitts_core.checks import finite_real


class InvalidConfigError(ValueError):
    """An optimiser setting out of range; the message names the setting."""


def check_int(name: str, value: object, *, minimum: int) -> int:
    """``value`` if it is an integer (not a bool) >= ``minimum``, else ``InvalidConfigError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidConfigError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise InvalidConfigError(f"{name} must be >= {minimum}, got {value}")
    return value


def check_real(name: str, value: object, *, above: float | None = None, below: float | None = None) -> float:
    """``value`` as a float if finite and strictly inside (``above``, ``below``), else ``InvalidConfigError``."""
    finite_real(name, value, InvalidConfigError)
    if above is not None and not value > above:
        raise InvalidConfigError(f"{name} must be > {above:g}, got {value!r}")
    if below is not None and not value < below:
        raise InvalidConfigError(f"{name} must be < {below:g}, got {value!r}")
    return float(value)
