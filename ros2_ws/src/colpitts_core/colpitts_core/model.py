"""The Colpitts oscillator of the paper, eqs. (1)-(3).

One definition of each function serves three callers: numpy arrays of any shape
(broadcasting), plain floats in the nodes, and compiled code in the batch
evaluator (``register_jitable`` compiles them when called from a numba kernel and
leaves them plain Python everywhere else). No numpy call on the scalar path: on a
Python float ``np.maximum`` alone made a node's RK4 step about 3x slower.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass

import numpy as np
from numba.extending import register_jitable

from colpitts_core.checks import finite_real


@dataclass(frozen=True)
class ColpittsParams:
    """Dimensionless parameters of eq. (1); the defaults are the paper's (section 2)."""

    a: float = 30.0
    b: float = 0.8
    c: float = 20.0
    d: float = 0.08
    e: float = 10.0

    def __post_init__(self) -> None:
        for name, value in zip("abcde", astuple(self)):
            finite_real(f"Colpitts parameter {name}", value)
        if self.b <= 0.0:
            raise ValueError(f"Colpitts parameter b must be > 0 (it bounds the gain k1), got {self.b!r}")

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        """``(a, b, c, d, e)`` as floats, the argument order of the compiled functions."""
        return tuple(float(v) for v in astuple(self))  # type: ignore[return-value]


PAPER_PARAMS = ColpittsParams()

# Initial conditions of section 6: state (x, y, z).
MASTER_X0 = (10.45, 0.718, 8.89)
SLAVE_X0 = (8.0, 2.0, 3.0)


@register_jitable
def nonlinearity(z, e):
    """F(z) = e - 1 - z for z < e - 1, else 0 (section 2): max(e - 1 - z, 0), bit for bit ``np.maximum``.

    One rule in two forms, which a test holds equal bit for bit (the signed zeros, the infinities, NaN, the knee):
    on a number, here and in compiled callers, the conditional ``0.0 if v < 0.0 else v``, which gives NaN for NaN
    as ``np.maximum`` does, costs a Python float no numpy call, and compiles to one max instruction that LLVM
    vectorises over the batch kernel's candidates; on an array, ``np.maximum`` itself.
    """
    v = e - 1.0 - z
    if isinstance(v, float):
        return 0.0 if v < 0.0 else v
    return np.maximum(v, 0.0)


@register_jitable
def derivatives(x, y, z, u, a, b, c, d, e):
    """Right-hand side of eq. (2): (dx/dt, dy/dt, dz/dt) with control ``u`` on dx/dt.

    With ``u = 0`` this is the free oscillator, eqs. (1) and (3).
    """
    dx = y - a * nonlinearity(z, e) + u
    dy = c - x - b * y - z
    dz = y - d * z
    return dx, dy, dz


def vector_field(t: float, state: np.ndarray, args: tuple[ColpittsParams, float]) -> np.ndarray:
    """The model as a pure function ``f(t, y, args)`` of shape (..., 3) -> (..., 3).

    ``args = (params, u)`` with ``u`` a scalar or an array broadcasting against
    ``state[..., 0]``. The oscillator is autonomous, so ``t`` is unused; it is
    there for integrators (``scipy.integrate.solve_ivp`` passes ``(t, y)``).
    """
    params, u = args
    state = np.asarray(state, dtype=float)
    dx, dy, dz = derivatives(state[..., 0], state[..., 1], state[..., 2], u, *params.as_tuple())
    return np.stack(np.broadcast_arrays(dx, dy, dz), axis=-1)
