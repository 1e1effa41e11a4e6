"""Delay margin: the largest transport delay at which the loop still synchronises.

Criterion. The loop synchronises under a delay of d steps if the run of the base scenario with
``delay_steps = d`` (its other conditions kept) has a finite TSS and ends synchronised: the RMS error

    sqrt( integral over the last window of |e(t)|^2 dt / window )

over its last second (``window_steps``; the whole controlled part if that is shorter) is at most ``threshold``
(default 1e-3, the settling threshold of ``colpitts_analysis report``). The margin is the largest d <= max_delay_steps
such that every delay 0, 1, ..., d synchronises, so a band of delays that synchronises again beyond a failing one is
not counted; None if d = 0 fails already. Under slave mismatch or measurement noise the error settles at a floor
rather than at zero (``final_rms[0]`` shows it): choose a threshold above it.

All delays 0..max_delay_steps are evaluated in one call of the batch evaluator (one condition each).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from colpitts_core.batch import ConditionsEvaluator
from colpitts_core.checks import finite_real, integer
from colpitts_core.gains import Gains
from colpitts_core.scenario import Scenario

DEFAULT_THRESHOLD = 1e-3
"""RMS error (dimensionless state units) below which a run's last second counts as synchronised."""


@dataclass(frozen=True)
class DelayMargin:
    """The delay margin of one pair of gains, with the evaluations it was found from.

    Attributes
    ----------
    delay_steps : int or None
        Largest d such that every delay 0..d synchronises; None if d = 0 does not.
    dt : float
        Step size h in s.
    max_delay_steps : int
        The delays searched are 0..max_delay_steps.
    threshold : float
        RMS error over the last window below which a run counts as synchronised.
    tss : ndarray, shape (max_delay_steps + 1,)
        TSS (eq. 14) at each delay d = 0..max_delay_steps.
    final_rms : ndarray, shape (max_delay_steps + 1,)
        RMS error over the run's last window at each delay.
    synchronised : ndarray of bool, shape (max_delay_steps + 1,)
        Whether the loop synchronises at each delay: finite TSS and ``final_rms <= threshold``.
    """

    delay_steps: int | None
    dt: float
    max_delay_steps: int
    threshold: float
    tss: np.ndarray
    final_rms: np.ndarray
    synchronised: np.ndarray

    @property
    def delay_ms(self) -> float | None:
        """The margin in milliseconds, d * h * 1000; None if there is none."""
        return None if self.delay_steps is None else self.delay_steps * (self.dt * 1000.0)

    @property
    def at_search_limit(self) -> bool:
        """True if every searched delay synchronises: the true margin may be larger than ``max_delay_steps``."""
        return self.delay_steps == self.max_delay_steps


def delay_margin(
    gains: Gains,
    scenario: Scenario,
    *,
    max_delay_steps: int,
    threshold: float = DEFAULT_THRESHOLD,
    window_steps: int | None = None,
) -> DelayMargin:
    """The delay margin of ``gains`` under ``scenario`` (its delay replaced by 0..max_delay_steps).

    Parameters
    ----------
    gains : Gains
        The gains, checked against the scenario's nominal b.
    scenario : Scenario
        The base scenario; its other conditions (mismatch, noise) hold at every delay.
    max_delay_steps : int
        Largest delay searched, 0 <= max_delay_steps < n_steps.
    threshold : float
        RMS error over the last window at or below which a run counts as synchronised, > 0.
    window_steps : int or None
        Length of that window in steps; None: one second, or the whole controlled part if shorter.

    Returns
    -------
    DelayMargin
        The margin by the criterion of this module's docstring.
    """
    if gains.b != scenario.params.b:
        raise ValueError(f"gains were checked against b = {gains.b}, the scenario has b = {scenario.params.b}")
    max_delay_steps = integer("max_delay_steps", max_delay_steps, minimum=0, maximum=scenario.n_steps - 1)
    finite_real("threshold", threshold)
    if not threshold > 0.0:
        raise ValueError(f"threshold must be > 0, got {threshold!r}")
    if window_steps is None:
        window_steps = min(round(1.0 / scenario.dt), scenario.n_steps - scenario.enable_step)
    scenarios = [
        dataclasses.replace(scenario, conditions=dataclasses.replace(scenario.conditions, delay_steps=d))
        for d in range(max_delay_steps + 1)
    ]
    tss, final_rms = ConditionsEvaluator(scenarios).tss_and_final_rms(
        np.array([[gains.k1, gains.k3]]), window_steps=window_steps
    )
    tss, final_rms = tss[0], final_rms[0]
    synchronised = np.isfinite(tss) & (final_rms <= threshold)
    failing = np.flatnonzero(~synchronised)
    first_failure = int(failing[0]) if failing.size else max_delay_steps + 1
    for array in (tss, final_rms, synchronised):
        array.setflags(write=False)
    return DelayMargin(
        delay_steps=first_failure - 1 if first_failure > 0 else None,
        dt=scenario.dt,
        max_delay_steps=max_delay_steps,
        threshold=float(threshold),
        tss=tss,
        final_rms=final_rms,
        synchronised=synchronised,
    )
