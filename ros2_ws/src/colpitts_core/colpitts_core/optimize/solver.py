"""What a run of a population optimiser is, whatever the algorithm: the part PSO and SSO share.

As scipy's ``DifferentialEvolutionSolver``: the solver holds the objective, the box, one seeded generator and a
callback; ``solve()`` evaluates the initial population, runs the iterations, offers the intermediate result to the
callback after each (it may stop the run) and returns an ``OptimizeResult``; ``minimise`` is the thin function over
it (``particle_swarm``, ``shark_smell``). An algorithm (``ParticleSwarmSolver``, ``SharkSmellSolver``) writes only
its iterations, as a generator, and its settings beyond the two sizes of ``PopulationConfig``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from colpitts_core.optimize.bounds import Bounds
from colpitts_core.optimize.config import check_int
from colpitts_core.optimize.result import OptimizeResult
from colpitts_core.optimize.tracking import Callback, Objective, Tracker


@dataclass(frozen=True)
class PopulationConfig:
    """The settings every population optimiser has, validated at construction; the base of each one's settings.

    Parameters
    ----------
    population : int
        Number of candidates NP (>= 2). Default 50, the paper's.
    iterations : int
        Number of iterations (>= 1). Default 30, the paper's.
    """

    population: int = 50
    iterations: int = 30

    def __post_init__(self) -> None:
        object.__setattr__(self, "population", check_int("population", self.population, minimum=2))
        object.__setattr__(self, "iterations", check_int("iterations", self.iterations, minimum=1))

    def check_bounds(self, bounds: Bounds) -> None:
        """``InvalidConfigError`` if these settings cannot search ``bounds``; the two sizes search any box."""


class PopulationSolver(ABC):
    """One run of a population optimiser; ``solve()`` performs it. Use ``minimise`` unless you need the solver object.

    Parameters
    ----------
    objective : callable
        Vectorised cost, points (S, D) -> costs (S,), minimised.
    bounds : Bounds or sequence of (lower, upper)
        The search box; every evaluated point lies in it.
    config : PopulationConfig
        Algorithm settings, of the subclass's ``config_class``.
    rng : numpy.random.Generator or int or None
        The one source of randomness (an int seeds ``numpy.random.default_rng``).
    callback : callable, optional
        ``callback(result)`` after each iteration with the intermediate ``OptimizeResult``; returning True stops the
        run.

    Notes
    -----
    An algorithm is a subclass that names its settings and its iterations in its class statement, e.g.
    ``class SharkSmellSolver(PopulationSolver, config_class=SSOConfig, iteration_name="stages")``, and implements
    ``_iterations``.
    """

    config_class: type[PopulationConfig]
    iteration_name: str

    def __init_subclass__(cls, *, config_class: type[PopulationConfig], iteration_name: str, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        cls.config_class = config_class  # minimise's default settings: its defaults
        cls.iteration_name = iteration_name  # for the result's message

    def __init__(
        self,
        objective: Objective,
        bounds: Bounds | Sequence[tuple[float, float]],
        *,
        config: PopulationConfig,
        rng: np.random.Generator | int | None = None,
        callback: Callback | None = None,
    ) -> None:
        self.bounds = Bounds.from_pairs(bounds)
        config.check_bounds(self.bounds)
        self.objective = objective
        self.config = config
        self.rng = np.random.default_rng(rng)
        self.callback = callback

    @classmethod
    def minimise(
        cls,
        objective: Objective,
        bounds: Bounds | Sequence[tuple[float, float]],
        *,
        config: PopulationConfig | None = None,
        rng: np.random.Generator | int | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult:
        """Minimise a vectorised ``objective`` (S, D) -> (S,) over ``bounds`` by this algorithm.

        Parameters as for the class; ``config`` None: the defaults of ``config_class``. The same ``rng`` seed gives
        the same result bit for bit.
        """
        return cls(objective, bounds, config=config or cls.config_class(), rng=rng, callback=callback).solve()

    def solve(self) -> OptimizeResult:
        """Run the iterations and return the best-so-far result."""
        track = Tracker(self.objective, self.bounds)
        x = self.bounds.sample(self.rng, self.config.population)
        iterations = self._iterations(track, x, track(x))
        track.end_iteration()
        for _ in iterations:
            if track.end_iteration(self.callback):
                return track.result("stopped by the callback")
        return track.result(f"completed {self.config.iterations} {self.iteration_name}")

    @abstractmethod
    def _iterations(self, track: Tracker, x: np.ndarray, f_x: np.ndarray) -> Iterator[None]:
        """The algorithm from the initial population ``x`` (NP, D) with costs ``f_x`` (NP,): a generator.

        It runs ``config.iterations`` iterations, evaluating every point through ``track``, and yields after each;
        ``solve`` records the iteration then, and stops iterating it if the callback asks.
        """
