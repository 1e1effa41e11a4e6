"""The search box of the optimisers and how moves that leave it are handled.

Both optimisers handle an out-of-bound move the same way: the new position is
projected onto the box (each coordinate clipped to [lower, upper]) and the
stored velocity becomes the displacement actually travelled, so a coordinate
that hit a wall has its velocity truncated at the wall. Projection is the
natural choice for a gradient method: a minimum on the boundary (here k1 = 0)
is reached exactly instead of being approached by reflections.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colpitts_core.checks import is_finite_real
from colpitts_core.gains import k1_admissible, k3_admissible

# Default gain search box: k1 in [0, 0.79] (strictly below b = 0.8 of the paper, section 5), k3 in [0, 10].
DEFAULT_K1_BOUNDS = (0.0, 0.79)
DEFAULT_K3_BOUNDS = (0.0, 10.0)


class InvalidBoundsError(ValueError):
    """A search box that is empty, non-finite or outside the admissible set; the message names the coordinate.

    ``name`` is that coordinate's name (None if the error concerns the shape of the bounds).
    """

    def __init__(self, message: str, name: str | None = None) -> None:
        super().__init__(message)
        self.name = name


@dataclass(frozen=True)
class Bounds:
    """A box lower <= x <= upper in D dimensions, validated at construction.

    Parameters
    ----------
    lower, upper : tuple of float, length D
        Finite, with lower[j] < upper[j] for every j.
    names : tuple of str, length D
        Coordinate names for messages (default x0, x1, ...).
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        lower, upper = tuple(self.lower), tuple(self.upper)
        names = tuple(self.names) or tuple(f"x{j}" for j in range(len(lower)))
        if not lower or len(upper) != len(lower) or len(names) != len(lower):
            raise InvalidBoundsError(
                f"bounds need as many upper values and names as lower values (>= 1), got "
                f"{len(lower)} lower, {len(upper)} upper, {len(names)} names"
            )
        for name, lo, hi in zip(names, lower, upper, strict=True):
            for value in (lo, hi):
                if not is_finite_real(value):
                    raise InvalidBoundsError(f"bounds of {name} must be finite numbers, got [{lo!r}, {hi!r}]", name)
            if not lo < hi:
                raise InvalidBoundsError(f"bounds of {name} must satisfy lower < upper, got [{lo!r}, {hi!r}]", name)
        object.__setattr__(self, "lower", tuple(float(v) for v in lower))
        object.__setattr__(self, "upper", tuple(float(v) for v in upper))
        object.__setattr__(self, "names", names)

    @classmethod
    def from_pairs(cls, pairs, names: tuple[str, ...] = ()) -> Bounds:
        """Bounds from a sequence of (lower, upper) pairs, as ``scipy.optimize`` takes them."""
        if isinstance(pairs, Bounds):
            return pairs
        pairs = [tuple(pair) for pair in pairs]
        if any(len(pair) != 2 for pair in pairs):
            raise InvalidBoundsError(f"bounds must be (lower, upper) pairs, got {pairs!r}")
        return cls(lower=tuple(p[0] for p in pairs), upper=tuple(p[1] for p in pairs), names=names)

    @property
    def dim(self) -> int:
        """Number of dimensions D."""
        return len(self.lower)

    @property
    def width(self) -> np.ndarray:
        """upper - lower, shape (D,)."""
        return np.subtract(self.upper, self.lower)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` points drawn uniformly in the box, shape (n, D)."""
        return np.asarray(self.lower) + rng.random((n, self.dim)) * self.width

    def clip(self, x: np.ndarray) -> np.ndarray:
        """The projection of points ``x`` (..., D) onto the box."""
        return np.clip(x, self.lower, self.upper)

    def move(self, x: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Move points ``x`` (S, D) by ``velocity`` (S, D), projected onto the box.

        Returns the new points (S, D) and the velocity actually travelled, ``new - x`` (S, D).
        """
        new = self.clip(x + velocity)
        return new, new - x

    def contains(self, x: np.ndarray) -> bool:
        """Whether every point of ``x`` (..., D) lies in the box."""
        return bool(np.all((x >= np.asarray(self.lower)) & (x <= np.asarray(self.upper))))


def gain_bounds(
    *, k1: tuple[float, float] = DEFAULT_K1_BOUNDS, k3: tuple[float, float] = DEFAULT_K3_BOUNDS, b: float
) -> Bounds:
    """The search box of (k1, k3) inside the admissible set 0 <= k1 < b, k3 >= 0 (k2 = 0 is not searched).

    Raises
    ------
    InvalidBoundsError
        Naming k1 or k3 if its interval is empty, non-finite or leaves the admissible set.
    """
    bounds = Bounds.from_pairs([k1, k3], names=("k1", "k3"))
    (k1_lo, k3_lo), (k1_hi, k3_hi) = bounds.lower, bounds.upper
    if not (k1_admissible(k1_lo, b) and k1_admissible(k1_hi, b)):
        raise InvalidBoundsError(
            f"bounds of k1 [{k1_lo!r}, {k1_hi!r}] leave the admissible set 0 <= k1 < b = {b!r}", "k1"
        )
    if not k3_admissible(k3_lo):
        raise InvalidBoundsError(f"bounds of k3 [{k3_lo!r}, {k3_hi!r}] leave the admissible set k3 >= 0", "k3")
    return bounds
