"""The admissible backstepping gains: 0 <= k1 < b, k2 = 0, k3 >= 0, all finite.

Section 3: k1 >= 0 (step 1) and k1 < b (step 2) make the (e3, w2) subsystem
stable; step 3 forces k2 = 0; k3 >= 0 is the last virtual-control gain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from colpitts_core.checks import is_real
from colpitts_core.model import PAPER_PARAMS


class InvalidGainsError(ValueError):
    """Gains outside the admissible set; the message names the gain, its value and the bound."""


def k1_admissible(k1, b):
    """Whether 0 <= k1 < b; elementwise on arrays (the one statement of k1's bound, for a gain, a population, a box)."""
    return (k1 >= 0.0) & (k1 < b)


def k3_admissible(k3):
    """Whether k3 >= 0; elementwise on arrays."""
    return k3 >= 0.0


def gain_ranges(*, b: float, k3_max: float) -> dict[str, tuple[float, float]]:
    """Closed ranges [low, high] of k1, k2, k3 that enclose the admissible set, as a parameter range advertises it.

    k1's range ends at b itself (a closed range cannot exclude it; ``check_gains`` rejects k1 = b); k2's is the
    single value 0; k3's is cut at ``k3_max`` because a range needs an upper end.
    """
    return {"k1": (0.0, b), "k2": (0.0, 0.0), "k3": (0.0, k3_max)}


def _real(name: str, value: object) -> float:
    if not is_real(value):
        raise InvalidGainsError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    value = float(value)
    if not math.isfinite(value):
        raise InvalidGainsError(f"{name} must be finite, got {value!r}")
    return value


def check_gains(k1: object, k2: object, k3: object, *, b: float) -> tuple[float, float, float]:
    """Return ``(k1, k2, k3)`` as floats if admissible for the bound ``b``, else raise.

    Raises
    ------
    InvalidGainsError
        Naming the first offending gain, its value and the bound it violates.
    """
    k1, k2, k3 = _real("k1", k1), _real("k2", k2), _real("k3", k3)
    if not k1_admissible(k1, b):
        raise InvalidGainsError(f"k1 = {k1!r} is outside the admissible range 0 <= k1 < b = {b!r}")
    if k2 != 0.0:
        raise InvalidGainsError(f"k2 = {k2!r} is not admissible: the backstepping law needs k2 = 0")
    if not k3_admissible(k3):
        raise InvalidGainsError(f"k3 = {k3!r} is outside the admissible range k3 >= 0")
    return k1, k2, k3


@dataclass(frozen=True)
class Gains:
    """Admissible gains of the backstepping law, checked at construction.

    ``b`` is the oscillator parameter that bounds k1 (the paper's b = 0.8).
    """

    k1: float
    k3: float
    k2: float = 0.0
    b: float = PAPER_PARAMS.b

    def __post_init__(self) -> None:
        k1, k2, k3 = check_gains(self.k1, self.k2, self.k3, b=self.b)
        object.__setattr__(self, "k1", k1)
        object.__setattr__(self, "k2", k2)
        object.__setattr__(self, "k3", k3)


PAPER_GAINS = Gains(k1=1.4077e-07, k3=2.4982)
"""The paper's best SSO gains (Table 1, experiment 2): the controller's defaults and the studies' reference."""
