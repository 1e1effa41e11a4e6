"""One tuning run of the backstepping gains (k1, k3), ROS-free: what ``tune``, ``experiments`` and the node share.

The objective is the TSS of eq. (14) under a ``Scenario``, evaluated a population at a time by
``colpitts_core.batch.BatchEvaluator``; k2 = 0 is fixed (section 3, step 3), so the search is over (k1, k3) in a
box inside the admissible set (``colpitts_core.optimize.gain_bounds``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from colpitts_core.batch import BatchEvaluator
from colpitts_core.optimize import (
    Bounds,
    InvalidBoundsError,
    OptimizeResult,
    PSOConfig,
    SSOConfig,
    gain_bounds,
    particle_swarm,
    shark_smell,
)
from colpitts_core.optimize.config import InvalidConfigError, check_int
from colpitts_core.optimize.tracking import Callback
from colpitts_core.scenario import Scenario

# Algorithm name -> (configuration class, optimiser function).
ALGORITHMS = {"sso": (SSOConfig, shark_smell), "pso": (PSOConfig, particle_swarm)}


@dataclass(frozen=True)
class TuningSetup:
    """What one tuning run is, validated at construction.

    Parameters
    ----------
    algorithm : str
        ``"sso"`` or ``"pso"``.
    seed : int
        Seed (>= 0) of the run's one ``numpy.random.Generator``.
    population, iterations : int
        Population size (>= 2) and iterations / SSO stages (>= 1); the other settings are the configs' defaults.
    scenario : Scenario
        The simulated scenario the TSS is computed over (default: the paper's tuning protocol, controller on from 0).
    bounds : Bounds
        The (k1, k3) search box (default ``gain_bounds``); must lie inside the admissible set of the scenario's b.

    Attributes
    ----------
    config : SSOConfig or PSOConfig
        The algorithm's configuration: its defaults with this population and number of iterations.
    """

    algorithm: str = "sso"
    seed: int = 0
    population: int = 50
    iterations: int = 30
    scenario: Scenario = field(default_factory=Scenario)
    bounds: Bounds | None = None
    config: SSOConfig | PSOConfig = field(init=False)

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise InvalidConfigError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {self.algorithm!r}")
        check_int("seed", self.seed, minimum=0)
        bounds = self.bounds or gain_bounds(b=self.scenario.params.b)
        if bounds.names != ("k1", "k3"):
            raise InvalidBoundsError(f"tuning bounds must be over (k1, k3), got {bounds.names}")
        gain_bounds(
            k1=(bounds.lower[0], bounds.upper[0]), k3=(bounds.lower[1], bounds.upper[1]), b=self.scenario.params.b
        )
        object.__setattr__(self, "bounds", bounds)
        config_class, _ = ALGORITHMS[self.algorithm]
        object.__setattr__(self, "config", config_class(population=self.population, iterations=self.iterations))


def tune(
    setup: TuningSetup, *, evaluator: BatchEvaluator | None = None, callback: Callback | None = None
) -> OptimizeResult:
    """Run ``setup``'s optimiser on the TSS; ``evaluator`` (of ``setup.scenario``) is built if not given."""
    if evaluator is None:
        evaluator = BatchEvaluator(setup.scenario)
    elif evaluator.scenario != setup.scenario:
        raise ValueError("the evaluator was built for another scenario than the setup's")
    _, optimiser = ALGORITHMS[setup.algorithm]
    return optimiser(evaluator, setup.bounds, config=setup.config, rng=setup.seed, callback=callback)


def result_record(setup: TuningSetup, result: OptimizeResult) -> dict[str, object]:
    """The JSON object of a tuning run: gains, TSS, nfev, wall time, history, and what was run."""
    scenario = setup.scenario
    return {
        "algorithm": setup.algorithm,
        "seed": setup.seed,
        "population": setup.population,
        "iterations": setup.iterations,
        "k1": float(result.x[0]),
        "k2": 0.0,
        "k3": float(result.x[1]),
        "tss": float(result.fun),
        "nfev": int(result.nfev),
        "ndiverged": int(result.ndiverged),
        "nit": int(result.nit),
        "wall_s": float(result.wall_s),
        "history": [float(v) for v in result.history],
        "history_nfev": [int(v) for v in result.history_nfev],
        "dt": scenario.dt,
        "t_final": scenario.t_final,
        "enable_at": scenario.enable_at,
        "bounds": {
            "k1": [setup.bounds.lower[0], setup.bounds.upper[0]],
            "k3": [setup.bounds.lower[1], setup.bounds.upper[1]],
        },
    }
