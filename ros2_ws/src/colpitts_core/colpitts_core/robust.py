"""A robust tuning objective: the mean or the worst TSS of a candidate over a set of loop conditions.

The paper tunes (k1, k3) for the ideal loop. A robust objective asks instead how a candidate does over a set of
C conditions (``colpitts_core.conditions``), e.g. transport delays 0..D and slaves whose parameters are off by up to
a tolerance:

    J_mean(k)  = (1 / C) * sum_c TSS_c(k),        J_worst(k) = max_c TSS_c(k),

with TSS_c the TSS (eq. 14) of the gains k = (k1, k3) under condition c. ``ConditionSet`` describes such a set as
the product of a delay axis and a slave axis; ``RobustObjective`` evaluates J for a whole population in one call of
the batch evaluator (``ConditionsEvaluator``, candidates x conditions), so it serves ``shark_smell`` and
``particle_swarm`` exactly as a ``BatchEvaluator`` does: one kernel call per objective call, whatever C.

A candidate whose loop diverges under any condition has J = inf: the optimisers count it in ``ndiverged`` and never
select it, as in the ideal loop.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from colpitts_core.batch import ConditionsEvaluator
from colpitts_core.conditions import InvalidConditionsError, non_negative_number, whole_number, with_mismatch
from colpitts_core.model import ColpittsParams
from colpitts_core.scenario import Scenario

REDUCTIONS = ("mean", "worst")
"""How a robust objective reduces a candidate's C TSS values: their mean, or their maximum."""

PARAMETER_COUNT = 5
"""The slave parameters a mismatch sample draws: a, b, c, d, e."""


def unit_deviations(*, samples: int, seed: int) -> np.ndarray:
    """Relative deviations of ``samples`` slaves for a unit tolerance, from ``seed``.

    Returns
    -------
    ndarray, shape (samples, 5)
        Row i holds u_i = (u_a, u_b, u_c, u_d, u_e), each uniform in [-1, 1), drawn in that order by
        ``np.random.default_rng(seed).uniform(-1, 1, (samples, 5))``. The slave of sample i within a tolerance
        ``tol`` has the parameters (1 + tol * u_ij) * p_j (``with_mismatch``); scaling the same u by several
        tolerances gives common random numbers, so a sweep over the tolerance is smooth.
    """
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (samples, PARAMETER_COUNT))


@dataclass(frozen=True)
class ConditionSet:
    """A set of loop conditions, the product of a delay axis and a slave axis, validated at construction.

    Attributes
    ----------
    delays : tuple of int
        Transport delays d >= 0 in steps, distinct; empty: the base scenario's delay.
    mismatch : float
        Tolerance 0 <= tol < 1 of the slave's parameters; 0: the base scenario's slave.
    samples : int
        Number N of mismatched slaves, each of a..e uniform within +-tol of the nominal (master's) value
        (``unit_deviations``); >= 1 exactly when ``mismatch`` > 0.
    seed : int
        Seed >= 0 of those samples.

    Notes
    -----
    ``scenarios(base)`` is every (delay, slave) pair, delays outer: C = max(1, len(delays)) * max(1, N) scenarios,
    each ``base`` with its delay and/or slave replaced (its noise kept). The cost of a robust objective is C times
    that of ``base`` alone: the batch kernel's work is linear in candidates x conditions.
    """

    delays: tuple[int, ...] = ()
    mismatch: float = 0.0
    samples: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        delays = tuple(whole_number("delay", d) for d in self.delays)
        if len(set(delays)) != len(delays):
            raise InvalidConditionsError(f"delays must be distinct, got {list(delays)}")
        mismatch = non_negative_number("mismatch tolerance", self.mismatch)
        if not mismatch < 1.0:
            raise InvalidConditionsError(
                f"mismatch tolerance must lie in [0, 1) (parameters stay > 0), got {mismatch!r}"
            )
        samples = whole_number("samples", self.samples)
        if (mismatch > 0.0) != (samples > 0):
            raise InvalidConditionsError(
                f"a mismatch tolerance needs samples >= 1 and samples need a tolerance > 0, got tolerance "
                f"{mismatch!r} with {samples} samples"
            )
        if not delays and not samples:
            raise InvalidConditionsError("a condition set needs delays, or a mismatch tolerance with samples")
        object.__setattr__(self, "delays", delays)
        object.__setattr__(self, "mismatch", mismatch)
        object.__setattr__(self, "samples", samples)
        object.__setattr__(self, "seed", whole_number("seed", self.seed))

    @property
    def size(self) -> int:
        """Number C of conditions in the set."""
        return max(1, len(self.delays)) * max(1, self.samples)

    def slaves(self, params: ColpittsParams) -> tuple[ColpittsParams, ...]:
        """The N mismatched slaves' parameters around the nominal ``params`` (empty without a tolerance)."""
        if not self.samples:
            return ()
        deviations = self.mismatch * unit_deviations(samples=self.samples, seed=self.seed)
        return tuple(with_mismatch(params, tuple(row.tolist())) for row in deviations)

    def scenarios(self, base: Scenario) -> tuple[Scenario, ...]:
        """The C scenarios: ``base`` under each (delay, slave) pair of the set, delays outer.

        Raises ``InvalidScenarioError`` (a ``ValueError``) if a delay is as long as the run.
        """
        delays = self.delays or (base.conditions.delay_steps,)
        slaves = self.slaves(base.params) or (base.conditions.slave_params,)
        return tuple(
            dataclasses.replace(
                base, conditions=dataclasses.replace(base.conditions, delay_steps=d, slave_params=slave)
            )
            for d in delays
            for slave in slaves
        )

    def record(self) -> dict[str, object]:
        """The set as JSON: delays (steps), tolerance, samples, seed and the number of conditions."""
        return {
            "delays_steps": list(self.delays),
            "mismatch_tolerance": self.mismatch,
            "mismatch_samples": self.samples,
            "mismatch_seed": self.seed,
            "count": self.size,
        }


@dataclass(frozen=True)
class RobustObjective:
    """The robust objective J over C scenarios, a population at a time, validated at construction.

    Parameters
    ----------
    scenarios : sequence of Scenario, length C >= 1
        The conditions, sharing dt, n_steps and enable_step (``ConditionsEvaluator``); e.g.
        ``ConditionSet.scenarios(base)``.
    reduce : {"mean", "worst"}
        J_mean = the mean of the C TSS values, J_worst = their maximum.

    Attributes
    ----------
    evaluator : ConditionsEvaluator
        The batch evaluator of the scenarios, built here (master trajectories and noises computed once).

    Notes
    -----
    ``objective(gains)`` maps gains (S, 2), columns (k1, k3), to J (S,) in one call of the evaluator, which
    simulates S x C runs. A candidate with a non-finite TSS under any scenario gets J = inf. ``nfev`` counts
    candidates, as ``BatchEvaluator.nfev`` does (``evaluator.nfev`` = nfev x C simulated runs).
    """

    scenarios: tuple[Scenario, ...]
    reduce: str = "mean"
    evaluator: ConditionsEvaluator = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        scenarios = tuple(self.scenarios)
        if self.reduce not in REDUCTIONS:
            raise ValueError(f"reduce must be one of {', '.join(REDUCTIONS)}, got {self.reduce!r}")
        object.__setattr__(self, "scenarios", scenarios)
        object.__setattr__(self, "evaluator", ConditionsEvaluator(scenarios))

    @property
    def nfev(self) -> int:
        """Candidates evaluated so far (each under all C scenarios)."""
        return self.evaluator.nfev // len(self.scenarios)

    def per_condition(self, gains: np.ndarray) -> np.ndarray:
        """TSS (S, C) of each candidate of ``gains`` (S, 2) under each scenario, in one call."""
        return self.evaluator(gains)

    def __call__(self, gains: np.ndarray) -> np.ndarray:
        """J (S,) of each candidate of ``gains`` (S, 2): the mean or the maximum over the scenarios."""
        return reduce_tss(self.per_condition(gains), self.reduce)


def reduce_tss(tss: np.ndarray, reduce: str) -> np.ndarray:
    """J (S,) from TSS values (S, C): their mean or maximum per row, inf where any entry is not finite."""
    reduced = tss.mean(axis=1) if reduce == "mean" else tss.max(axis=1)
    return np.where(np.isfinite(tss).all(axis=1), reduced, np.inf)
