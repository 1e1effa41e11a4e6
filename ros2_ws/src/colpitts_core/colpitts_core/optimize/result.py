"""What an optimiser returns, in the shape of ``scipy.optimize.OptimizeResult``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OptimizeResult:
    """The outcome of one optimiser run.

    Attributes
    ----------
    x : ndarray, shape (D,)
        Best point found (the best-so-far over every evaluation of the run).
    fun : float
        Objective value at ``x``.
    nfev : int
        Number of candidates evaluated, every gradient probe included.
    ndiverged : int
        How many of them diverged (a non-finite cost: treated as infeasible, never selected).
    nit : int
        Number of iterations (SSO stages) completed.
    history : ndarray, shape (nit + 1,)
        Best-so-far objective value after the initial population (entry 0) and after each iteration.
    history_nfev : ndarray, shape (nit + 1,)
        ``nfev`` at the same moments, to compare algorithms per evaluation as well as per iteration.
    wall_s : float
        Wall-clock time of the run in seconds.
    message : str
        Why the run stopped.
    """

    x: np.ndarray
    fun: float
    nfev: int
    ndiverged: int
    nit: int
    history: np.ndarray
    history_nfev: np.ndarray
    wall_s: float
    message: str
