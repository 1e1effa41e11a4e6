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

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from colpitts_core.optimize.config import check_real
from colpitts_core.optimize.solver import PopulationConfig, PopulationSolver
from colpitts_core.optimize.tracking import Tracker


@dataclass(frozen=True)
class PSOConfig(PopulationConfig):
    """Settings of global-best PSO, validated at construction.

    Parameters
    ----------
    population, iterations : int
        Numbers of particles NP (>= 2) and of iterations (>= 1) (``PopulationConfig``). Defaults 50 and 30, the paper's.
    inertia : float
        Inertia weight w, in (0, 1). Default 0.7298 (Clerc's constriction written as an inertia weight).
    cognitive, social : float
        Acceleration constants c1, c2 (> 0). Default 1.49618 each (the same source).
    velocity_limit : float
        v_max as a fraction of the box width, in (0, 1]. Default 0.2.
    """

    inertia: float = 0.7298
    cognitive: float = 1.49618
    social: float = 1.49618
    velocity_limit: float = 0.2

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "inertia", check_real("inertia", self.inertia, above=0.0, below=1.0))
        object.__setattr__(self, "cognitive", check_real("cognitive", self.cognitive, above=0.0))
        object.__setattr__(self, "social", check_real("social", self.social, above=0.0))
        limit = check_real("velocity_limit", self.velocity_limit, above=0.0, below=1.0 + 1e-12)
        object.__setattr__(self, "velocity_limit", limit)

    def evaluations(self, dim: int) -> int:
        """Evaluations of a full run: NP (1 + iterations); ``dim`` is accepted for symmetry with SSO."""
        return self.population * (1 + self.iterations)


class ParticleSwarmSolver(PopulationSolver, config_class=PSOConfig, iteration_name="iterations"):
    """One PSO run; ``solve()`` performs it. Parameters as for ``PopulationSolver``, with a ``PSOConfig``."""

    config: PSOConfig

    def _iterations(self, track: Tracker, x: np.ndarray, f_x: np.ndarray) -> Iterator[None]:
        cfg, bounds, rng = self.config, self.bounds, self.rng
        v_max = cfg.velocity_limit * bounds.width
        velocity = np.zeros_like(x)
        personal, f_personal = x.copy(), f_x.copy()
        for _iteration in range(cfg.iterations):
            social = personal[np.argmin(f_personal)]
            r1 = rng.random(x.shape)
            r2 = rng.random(x.shape)
            velocity = cfg.inertia * velocity + cfg.cognitive * r1 * (personal - x) + cfg.social * r2 * (social - x)
            x, velocity = bounds.move(x, np.clip(velocity, -v_max, v_max))
            f_x = track(x)
            improved = f_x < f_personal
            personal[improved], f_personal[improved] = x[improved], f_x[improved]
            yield


# particle_swarm(objective, bounds, *, config=None, rng=None, callback=None): the thin function over the solver.
particle_swarm = ParticleSwarmSolver.minimise
