"""A run of the sampled-data scheme as the graph published it, and the facts every reader of a run takes from it.

The launcher makes one from the nodes' publish logs (``colpitts_bringup.run_logs``), the analysis from a bag
(``colpitts_analysis.run``); both summarise it with these functions: the enable step, the gains and enable
timelines, the TSS after enabling (``cost.tss``, as the offline simulator's), where it diverged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colpitts_core.checks import integer, is_finite_real
from colpitts_core.cost import divergence_step, tss


@dataclass(frozen=True)
class RunRecord:
    """The states and control inputs of a run, step by step.

    Parameters
    ----------
    dt : float
        Step size h.
    delay_steps : int
        The transport delay d: the input of step k was computed from the states of step k - d.
    master, slave : ndarray, shape (N+1, 3)
        States of the steps ``first_step`` .. ``first_step + N``, contiguous.
    u : ndarray, shape (M,)
        Control inputs U, one per step of ``control_steps``, in step order.
    enabled : ndarray of bool, shape (M,)
        Whether U was the law's (controller on) or 0.
    gains : ndarray, shape (M, 3)
        The (k1, k2, k3) U was computed with.
    first_step : int
        The step of ``master[0]``: 0 for a whole run.
    control_steps : ndarray of int, shape (M,), optional
        The step of each input; default ``first_step``, ``first_step + 1``, ...
    t : ndarray, shape (N+1,), optional
        The time of each state as published; default step * ``dt``.
    """

    dt: float
    delay_steps: int
    master: np.ndarray
    slave: np.ndarray
    u: np.ndarray
    enabled: np.ndarray
    gains: np.ndarray
    first_step: int = 0
    control_steps: np.ndarray | None = None
    t: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not (is_finite_real(self.dt) and self.dt > 0):
            raise ValueError(f"a run's step dt must be finite and > 0, got {self.dt!r}")
        object.__setattr__(self, "dt", float(self.dt))
        object.__setattr__(self, "delay_steps", integer("a run's delay_steps", self.delay_steps, minimum=0))
        states = np.shape(self.master)
        if len(states) != 2 or states[0] < 1 or states[1] != 3 or np.shape(self.slave) != states:
            raise ValueError(
                f"master and slave must be states of shape (N+1, 3), got {states} and {np.shape(self.slave)}"
            )
        n_inputs = len(self.u)
        if self.control_steps is None:
            object.__setattr__(self, "control_steps", self.first_step + np.arange(n_inputs))
        if self.t is None:
            object.__setattr__(self, "t", self.steps * self.dt)
        shapes = {
            "u": (np.shape(self.u), (n_inputs,)),
            "enabled": (np.shape(self.enabled), (n_inputs,)),
            "gains": (np.shape(self.gains), (n_inputs, 3)),
            "control_steps": (np.shape(self.control_steps), (n_inputs,)),
            "t": (np.shape(self.t), (states[0],)),
        }
        for name, (shape, expected) in shapes.items():
            if shape != expected:
                raise ValueError(f"{name} must have shape {expected}, got {shape}")

    @property
    def n_steps(self) -> int:
        """Steps N covered by the states (their count minus one)."""
        return len(self.master) - 1

    @property
    def steps(self) -> np.ndarray:
        """(N+1,) the step of each state."""
        return self.first_step + np.arange(self.n_steps + 1)

    @property
    def error(self) -> np.ndarray:
        """e = master - slave, shape (N+1, 3)."""
        return self.master - self.slave

    @property
    def enable_step(self) -> int | None:
        """The step k_on whose states gave the first input computed with the controller enabled (applied d steps
        later, d the transport delay), or None."""
        on = np.flatnonzero(self.enabled)
        return int(self.control_steps[on[0]]) - self.delay_steps if on.size else None

    @property
    def diverged_at_step(self) -> int | None:
        """The first step whose error is not finite (the run diverged there), or None."""
        index = divergence_step(self.master, self.slave)
        return None if index is None else self.first_step + index


def changes(values: np.ndarray) -> np.ndarray:
    """Indices k where ``values[k]`` differs from ``values[k-1]``, and 0; ``values`` of shape (N, ...)."""
    if len(values) == 0:
        return np.zeros(0, dtype=int)
    flat = values.reshape(len(values), -1)
    return np.concatenate(([0], 1 + np.flatnonzero(np.any(flat[1:] != flat[:-1], axis=1))))


def _changed_inputs(record: RunRecord, values: np.ndarray) -> list[tuple[int, dict]]:
    """Each input where ``values`` (one row per input) changed, the first included: (its index, {step, t})."""
    changed = []
    for i in changes(values):
        step = int(record.control_steps[i])
        changed.append((int(i), {"step": step, "t": float(step * record.dt)}))
    return changed


def gains_timeline(record: RunRecord) -> list[dict]:
    """The gains in force from each step where they changed: [{step, t, k1, k2, k3}, ...]."""
    return [
        at | dict(zip(("k1", "k2", "k3"), map(float, record.gains[i])))
        for i, at in _changed_inputs(record, record.gains)
    ]


def enable_timeline(record: RunRecord) -> list[dict]:
    """The controller state from each step where it changed: [{step, t, enabled}, ...]."""
    return [at | {"enabled": bool(record.enabled[i])} for i, at in _changed_inputs(record, record.enabled)]


def enable_index(record: RunRecord) -> int | None:
    """Index into the states of the enable step, or None (not enabled, or outside the states)."""
    k_on = record.enable_step
    if k_on is None or not record.first_step <= k_on <= record.first_step + record.n_steps:
        return None
    return int(k_on - record.first_step)


def tss_after_enable(record: RunRecord) -> float | None:
    """TSS of eq. (14) from the enable step to the last state, or None (no enable step before the last state)."""
    i = enable_index(record)
    if i is None or i >= record.n_steps:
        return None
    return tss(record.master, record.slave, dt=record.dt, start_step=i)
