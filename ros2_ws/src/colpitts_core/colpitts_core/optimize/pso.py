r"""Global-best particle swarm optimisation with an inertia weight: the paper's PSO baseline.

Each of NP particles at x_i with velocity v_i, personal best p_i and the swarm's best g::

    v_i <- w v_i + c1 r1 (p_i - x_i) + c2 r2 (g - x_i),   r1, r2 ~ U[0, 1)^D per particle and iteration
    v_i <- clip(v_i, -v_max, v_max),                        v_max = velocity_limit * (upper - lower)
    x_i <- x_i + v_i

Initial positions uniform in the box, initial velocities zero. Out-of-bound moves are handled as in SSO
(``Bounds.move``: projection onto the box, velocity = displacement travelled). Cost: NP evaluations per iteration
in one call, plus NP for the initial swarm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from colpitts_core.optimize.bounds import Bounds
from colpitts_core.optimize.config import check_int, check_real
from colpitts_core.optimize.result import OptimizeResult
from colpitts_core.optimize.tracking import Callback, Objective, Tracker


@dataclass(frozen=True)
class PSOConfig:
    """Settings of global-best PSO, validated at construction.

    Parameters
    ----------
    population : int
        Number of particles NP (>= 2). Default 50, the paper's.
    iterations : int
        Number of iterations (>= 1). Default 30, the paper's.
    inertia : float
        Inertia weight w, in (0, 1). Default 0.7298 (Clerc's constriction written as an inertia weight).
    cognitive, social : float
        Acceleration constants c1, c2 (> 0). Default 1.49618 each (the same source).
    velocity_limit : float
        v_max as a fraction of the box width, in (0, 1]. Default 0.2.
    """

    population: int = 50
    iterations: int = 30
    inertia: float = 0.7298
    cognitive: float = 1.49618
    social: float = 1.49618
    velocity_limit: float = 0.2

    def __post_init__(self) -> None:
        object.__setattr__(self, "population", check_int("population", self.population, minimum=2))
        object.__setattr__(self, "iterations", check_int("iterations", self.iterations, minimum=1))
        object.__setattr__(self, "inertia", check_real("inertia", self.inertia, above=0.0, below=1.0))
        object.__setattr__(self, "cognitive", check_real("cognitive", self.cognitive, above=0.0))
        object.__setattr__(self, "social", check_real("social", self.social, above=0.0))
        limit = check_real("velocity_limit", self.velocity_limit, above=0.0, below=1.0 + 1e-12)
        object.__setattr__(self, "velocity_limit", limit)

    def evaluations(self, dim: int) -> int:
        """Evaluations of a full run: NP (1 + iterations); ``dim`` is accepted for symmetry with SSO."""
        return self.population * (1 + self.iterations)


class ParticleSwarmSolver:
    """One PSO run; ``solve()`` performs it. Parameters as for ``SharkSmellSolver``, with a ``PSOConfig``."""

    def __init__(
        self,
        objective: Objective,
        bounds: Bounds | Sequence[tuple[float, float]],
        *,
        config: PSOConfig,
        rng: np.random.Generator | int | None = None,
        callback: Callback | None = None,
    ) -> None:
        self.bounds = Bounds.from_pairs(bounds)
        self.objective = objective
        self.config = config
        self.rng = np.random.default_rng(rng)
        self.callback = callback

    def solve(self) -> OptimizeResult:
        """Run the iterations and return the best-so-far result."""
        cfg, bounds, rng = self.config, self.bounds, self.rng
        n, dim = cfg.population, bounds.dim
        v_max = cfg.velocity_limit * bounds.width
        track = Tracker(self.objective, bounds)
        x = bounds.sample(rng, n)
        f_x = track(x)
        velocity = np.zeros((n, dim))
        personal, f_personal = x.copy(), f_x.copy()
        track.end_iteration()
        for _iteration in range(cfg.iterations):
            social = personal[np.argmin(f_personal)]
            r1 = rng.random((n, dim))
            r2 = rng.random((n, dim))
            velocity = cfg.inertia * velocity + cfg.cognitive * r1 * (personal - x) + cfg.social * r2 * (social - x)
            x, velocity = bounds.move(x, np.clip(velocity, -v_max, v_max))
            f_x = track(x)
            improved = f_x < f_personal
            personal[improved], f_personal[improved] = x[improved], f_x[improved]
            if track.end_iteration(self.callback):
                return track.result("stopped by the callback")
        return track.result(f"completed {cfg.iterations} iterations")


def particle_swarm(
    objective: Objective,
    bounds: Bounds | Sequence[tuple[float, float]],
    *,
    config: PSOConfig | None = None,
    rng: np.random.Generator | int | None = None,
    callback: Callback | None = None,
) -> OptimizeResult:
    """Minimise a vectorised ``objective`` (S, D) -> (S,) over ``bounds`` by global-best PSO.

    The same ``rng`` seed gives the same result bit for bit.
    """
    return ParticleSwarmSolver(objective, bounds, config=config or PSOConfig(), rng=rng, callback=callback).solve()
