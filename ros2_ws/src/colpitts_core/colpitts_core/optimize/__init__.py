"""Population optimisers over a vectorised objective, ROS-free.

``shark_smell`` (SSO, Abedinia et al., the paper's eqs. 9-13) and
``particle_swarm`` (global-best PSO with inertia weight, the paper's baseline)
share the shape of ``scipy.optimize.differential_evolution``: a thin function
over a solver class, box ``Bounds``, one seeded ``numpy.random.Generator``, a
callback, and an ``OptimizeResult``. The objective maps a population (S, D) to
costs (S,) (``colpitts_core.batch.BatchEvaluator``); both optimisers only ever
evaluate whole populations.
"""

from colpitts_core.optimize.bounds import Bounds, InvalidBoundsError, gain_bounds
from colpitts_core.optimize.config import InvalidConfigError
from colpitts_core.optimize.pso import ParticleSwarmSolver, PSOConfig, particle_swarm
from colpitts_core.optimize.result import OptimizeResult
from colpitts_core.optimize.sso import SharkSmellSolver, SSOConfig, shark_smell

__all__ = [
    "Bounds",
    "InvalidBoundsError",
    "InvalidConfigError",
    "OptimizeResult",
    "PSOConfig",
    "ParticleSwarmSolver",
    "SSOConfig",
    "SharkSmellSolver",
    "gain_bounds",
    "particle_swarm",
    "shark_smell",
]
