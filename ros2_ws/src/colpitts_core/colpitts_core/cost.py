"""The cost of section 5: total sum of squares, eq. (14).

TSS = sum_i integral |e_i(t)|^2 dt over the controlled part of the run, by the
trapezoid rule over the step points from the first active step k0 to t_f:

    TSS = sum_{k=k0}^{N-1} h/2 * (|e_k|^2 + |e_{k+1}|^2)
"""

from __future__ import annotations

import numpy as np


def squared_error_norms(master: np.ndarray, slave: np.ndarray) -> np.ndarray:
    """|e_k|^2 for e = master - slave; shapes (N+1, 3) -> (N+1,)."""
    error = np.asarray(master, dtype=float) - np.asarray(slave, dtype=float)
    return np.einsum("ki,ki->k", error, error)


def tss(master: np.ndarray, slave: np.ndarray, *, dt: float, start_step: int = 0) -> float:
    """TSS of eq. (14) from step ``start_step`` to the last step.

    Parameters
    ----------
    master, slave : ndarray, shape (N+1, 3)
        States at the step points t_k = k * dt.
    dt : float
        Step size h.
    start_step : int
        First controlled step k0; the integral runs over [t_k0, t_N].
    """
    q = squared_error_norms(master, slave)[start_step:]
    return float(0.5 * dt * np.sum(q[:-1] + q[1:]))


def divergence_step(master: np.ndarray, slave: np.ndarray) -> int | None:
    """The first step k whose |e_k|^2 is not finite (the run diverged there), or None; shapes (N+1, 3)."""
    with np.errstate(over="ignore", invalid="ignore"):
        bad = np.flatnonzero(~np.isfinite(squared_error_norms(master, slave)))
    return int(bad[0]) if bad.size else None


def divergence_message(step: int, dt: float) -> str:
    """How a diverged run is reported, everywhere: ``diverged at step N (t = ... s)``."""
    return f"diverged at step {step} (t = {step * dt:.6f} s)"
