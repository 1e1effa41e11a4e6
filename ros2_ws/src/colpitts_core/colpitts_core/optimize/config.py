"""Validation shared by the optimisers' frozen configuration dataclasses."""

from __future__ import annotations

from colpitts_core.checks import finite_real, integer


class InvalidConfigError(ValueError):
    """An optimiser setting out of range; the message names the setting."""


def check_int(name: str, value: object, *, minimum: int) -> int:
    """``value`` as an int if it is an integer (not a bool) >= ``minimum``, else ``InvalidConfigError``."""
    return integer(name, value, InvalidConfigError, minimum=minimum)


def check_real(name: str, value: object, *, above: float | None = None, below: float | None = None) -> float:
    """``value`` as a float if finite and strictly inside (``above``, ``below``), else ``InvalidConfigError``."""
    finite_real(name, value, InvalidConfigError)
    if above is not None and not value > above:
        raise InvalidConfigError(f"{name} must be > {above:g}, got {value!r}")
    if below is not None and not value < below:
        raise InvalidConfigError(f"{name} must be < {below:g}, got {value!r}")
    return float(value)
