"""Evaluation accounting shared by the optimisers: nfev, best-so-far, history, wall time."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from colpitts_core.optimize.bounds import Bounds
from colpitts_core.optimize.result import OptimizeResult

Objective = Callable[[np.ndarray], np.ndarray]
Callback = Callable[[OptimizeResult], object]


class Tracker:
    """Evaluate whole populations through the objective and keep the run's books.

    Every candidate passed to the objective is counted in ``nfev``; the best
    candidate ever evaluated is the best-so-far (ties keep the earlier one, so
    the result is deterministic). A non-finite cost (a candidate whose loop
    diverged) counts as +inf, so that it is never selected, and is counted in
    ``ndiverged``.

    Parameters
    ----------
    objective : callable
        Vectorised objective, points (S, D) -> costs (S,).
    bounds : Bounds
        The search box; evaluating a point outside it is a bug of the optimiser and raises ``RuntimeError``.
    """

    def __init__(self, objective: Objective, bounds: Bounds) -> None:
        self._objective = objective
        self._bounds = bounds
        self._start = time.perf_counter()
        self.nfev = 0
        self.ndiverged = 0
        self.best_x = np.full(bounds.dim, np.nan)
        self.best_fun = np.inf
        self._history: list[float] = []
        self._history_nfev: list[int] = []

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Costs (S,) of ``points`` (S, D), in one call of the objective."""
        if not self._bounds.contains(points):
            raise RuntimeError("optimiser bug: a candidate outside the bounds was about to be evaluated")
        values = np.asarray(self._objective(points), dtype=float)
        if values.shape != (points.shape[0],):
            raise ValueError(f"the objective must return shape ({points.shape[0]},), got {values.shape}")
        diverged = ~np.isfinite(values)
        values = np.where(diverged, np.inf, values)
        self.nfev += points.shape[0]
        self.ndiverged += int(np.count_nonzero(diverged))
        i = int(np.argmin(values))
        if values[i] < self.best_fun:
            self.best_fun = float(values[i])
            self.best_x = np.array(points[i], dtype=float)
        return values

    def end_iteration(self, callback: Callback | None = None) -> bool:
        """Record the best-so-far value and nfev after the initial population or an iteration.

        Then call ``callback`` (if any) with the intermediate result; return True if it asks to stop.
        """
        self._history.append(self.best_fun)
        self._history_nfev.append(self.nfev)
        return callback is not None and callback(self.result("in progress")) is True

    def result(self, message: str) -> OptimizeResult:
        """The run's ``OptimizeResult`` as of now."""
        return OptimizeResult(
            x=self.best_x.copy(),
            fun=self.best_fun,
            nfev=self.nfev,
            ndiverged=self.ndiverged,
            nit=len(self._history) - 1,
            history=np.array(self._history),
            history_nfev=np.array(self._history_nfev),
            wall_s=time.perf_counter() - self._start,
            message=message,
        )
