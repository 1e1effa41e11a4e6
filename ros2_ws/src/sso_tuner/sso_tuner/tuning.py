"""One tuning run of the backstepping gains (k1, k3), ROS-free: what ``tune``, ``experiments`` and the node share.

The objective is the TSS of eq. (14) under a ``Scenario``, evaluated a population at a time by
``colpitts_core.batch.BatchEvaluator``; or, with a ``ConditionSet``, the robust objective J = the mean (or the worst)
TSS over the set's conditions around that scenario (``colpitts_core.robust.RobustObjective``, candidates x
conditions in one batch call). k2 = 0 is fixed (section 3, step 3), so the search is over (k1, k3) in a box inside
the admissible set (``colpitts_core.optimize.gain_bounds``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from colpitts_core.batch import BatchEvaluator, evaluate_conditions
from colpitts_core.condition_options import conditions_record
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
from colpitts_core.robust import REDUCTIONS, ConditionSet, RobustObjective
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
    conditions : ConditionSet or None
        None: the objective is the TSS under ``scenario`` (its own conditions). A set: the robust objective over
        ``conditions.scenarios(scenario)``.
    reduce : {"mean", "worst"}
        How the robust objective reduces the TSS over the set; "worst" needs a set.

    Attributes
    ----------
    config : SSOConfig or PSOConfig
        The algorithm's configuration: its defaults with this population and number of iterations.
    scenarios : tuple of Scenario
        The C scenarios the objective evaluates: ``(scenario,)``, or the set's.
    """

    algorithm: str = "sso"
    seed: int = 0
    population: int = 50
    iterations: int = 30
    scenario: Scenario = field(default_factory=Scenario)
    bounds: Bounds | None = None
    conditions: ConditionSet | None = None
    reduce: str = "mean"
    config: SSOConfig | PSOConfig = field(init=False)
    scenarios: tuple[Scenario, ...] = field(init=False)

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise InvalidConfigError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {self.algorithm!r}")
        object.__setattr__(self, "seed", check_int("seed", self.seed, minimum=0))
        bounds = self.bounds or gain_bounds(b=self.scenario.params.b)
        if bounds.names != ("k1", "k3"):
            raise InvalidBoundsError(f"tuning bounds must be over (k1, k3), got {bounds.names}")
        gain_bounds(
            k1=(bounds.lower[0], bounds.upper[0]), k3=(bounds.lower[1], bounds.upper[1]), b=self.scenario.params.b
        )
        object.__setattr__(self, "bounds", bounds)
        config_class, _ = ALGORITHMS[self.algorithm]
        config = config_class(population=self.population, iterations=self.iterations)
        object.__setattr__(self, "config", config)
        object.__setattr__(self, "population", config.population)  # as checked: a Python int
        object.__setattr__(self, "iterations", config.iterations)
        if self.reduce not in REDUCTIONS:
            raise InvalidConfigError(f"reduce must be one of {', '.join(REDUCTIONS)}, got {self.reduce!r}")
        if self.conditions is None:
            if self.reduce != "mean":
                raise InvalidConfigError(f"a {self.reduce!r} objective needs a set of conditions")
            object.__setattr__(self, "scenarios", (self.scenario,))
        elif isinstance(self.conditions, ConditionSet):
            object.__setattr__(self, "scenarios", self.conditions.scenarios(self.scenario))
        else:
            raise InvalidConfigError(f"conditions must be a ConditionSet or None, got {type(self.conditions).__name__}")

    @property
    def objective_name(self) -> str:
        """``"tss"``, or ``"mean tss"`` / ``"worst tss"`` over the set of conditions."""
        return "tss" if self.conditions is None else f"{self.reduce} tss"

    def objective(self) -> BatchEvaluator | RobustObjective:
        """A new evaluator of this setup's objective, (S, 2) -> (S,)."""
        if self.conditions is None:
            return BatchEvaluator(self.scenario)
        return RobustObjective(self.scenarios, reduce=self.reduce)

    def evaluates(self, evaluator: BatchEvaluator | RobustObjective) -> bool:
        """Whether ``evaluator`` computes this setup's objective (as one from ``objective()`` would)."""
        if isinstance(evaluator, RobustObjective):
            return self.conditions is not None and (evaluator.scenarios, evaluator.reduce) == (
                self.scenarios,
                self.reduce,
            )
        return self.conditions is None and isinstance(evaluator, BatchEvaluator) and evaluator.scenario == self.scenario


def tune(
    setup: TuningSetup,
    *,
    evaluator: BatchEvaluator | RobustObjective | None = None,
    callback: Callback | None = None,
) -> OptimizeResult:
    """Run ``setup``'s optimiser on its objective; ``evaluator`` (``setup.objective()``) is built if not given."""
    if evaluator is None:
        evaluator = setup.objective()
    elif not setup.evaluates(evaluator):
        raise ValueError("the evaluator was built for another objective than the setup's")
    _, optimiser = ALGORITHMS[setup.algorithm]
    return optimiser(evaluator, setup.bounds, config=setup.config, rng=setup.seed, callback=callback)


def progress_callback(on_iteration: Callable[[], object] | None) -> Callback | None:
    """An optimiser callback that calls ``on_iteration()`` after every iteration and never stops the run."""
    if on_iteration is None:
        return None

    def callback(_result: OptimizeResult) -> None:
        # Returns None whatever on_iteration returns (tqdm's update returns True at a refresh): never a stop.
        on_iteration()

    return callback


def result_record(setup: TuningSetup, result: OptimizeResult) -> dict[str, object]:
    """The JSON object of a tuning run: gains, objective value, nfev, wall time, history, and what was run.

    ``tss`` is the objective's value at the gains (``objective`` says which: ``"tss"``, ``"mean tss"`` or
    ``"worst tss"``); ``conditions`` are the scenario's own; ``robust`` (None for the TSS) states the set, its
    reduction, each of its C conditions and the TSS of the gains under each (shape (C,)).
    """
    scenario = setup.scenario
    robust = None
    if setup.conditions is not None:
        found = np.isfinite(result.x).all()  # not when every candidate diverged
        robust = {
            **setup.conditions.record(),
            "reduce": setup.reduce,
            "conditions": [conditions_record(s.conditions, dt=scenario.dt) for s in setup.scenarios],
            "tss_per_condition": evaluate_conditions(result.x[None, :], setup.scenarios)[0].tolist() if found else None,
        }
    return {
        "algorithm": setup.algorithm,
        "seed": setup.seed,
        "population": setup.population,
        "iterations": setup.iterations,
        "k1": float(result.x[0]),
        "k2": 0.0,
        "k3": float(result.x[1]),
        "objective": setup.objective_name,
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
        "conditions": conditions_record(scenario.conditions, dt=scenario.dt),
        "law": scenario.law.record(),
        "robust": robust,
        "bounds": {
            "k1": [setup.bounds.lower[0], setup.bounds.upper[0]],
            "k3": [setup.bounds.lower[1], setup.bounds.upper[1]],
        },
    }
