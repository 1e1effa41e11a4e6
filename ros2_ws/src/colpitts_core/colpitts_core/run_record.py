"""A run of the sampled-data scheme as the graph published it, and the facts every reader of a run takes from it.

The analysis makes one from a bag (``colpitts_analysis.run``) and summarises it with these functions: the enable
step, the gains and enable timelines, the TSS after enabling (``cost.tss``, as the offline simulator's), where it
diverged. The launcher, which reads a run's publish logs as they grow (``colpitts_bringup.run_logs``), gets the
same facts, to the bit, from ``StreamingRunFacts``, without holding the run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from colpitts_core.checks import integer, is_finite_real
from colpitts_core.cost import StreamingTSS, divergence_step, squared_error_norms, tss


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


def _gains_entry(step: int, dt: float, gains: np.ndarray) -> dict:
    """A gains timeline's entry: the gains (k1, k2, k3) in force from ``step``."""
    return {"step": step, "t": float(step * dt), **dict(zip(("k1", "k2", "k3"), map(float, gains)))}


def _enable_entry(step: int, dt: float, enabled: np.ndarray) -> dict:
    """An enable timeline's entry: the controller on or off from ``step``."""
    return {"step": step, "t": float(step * dt), "enabled": bool(enabled)}


def gains_timeline(record: RunRecord) -> list[dict]:
    """The gains in force from each step where they changed: [{step, t, k1, k2, k3}, ...]."""
    return [_gains_entry(int(record.control_steps[i]), record.dt, record.gains[i]) for i in changes(record.gains)]


def enable_timeline(record: RunRecord) -> list[dict]:
    """The controller state from each step where it changed: [{step, t, enabled}, ...]."""
    return [_enable_entry(int(record.control_steps[i]), record.dt, record.enabled[i]) for i in changes(record.enabled)]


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


@dataclass(frozen=True)
class RunFacts:
    """The facts of a whole run that its summary states, as ``RunRecord``'s functions give them.

    ``enable_step``, ``diverged_at_step``, ``tss_after_enable`` (None without an enable step before the last
    state), ``final_error_norm`` (|e_N|, not finite after a divergence), the gains and enable timelines, the
    initial states of master and slave (step 0's).
    """

    n_steps: int
    dt: float
    enable_step: int | None
    diverged_at_step: int | None
    tss_after_enable: float | None
    final_error_norm: float
    gains: list[dict]
    enable: list[dict]
    master_x0: tuple[float, ...]
    slave_x0: tuple[float, ...]


class StreamingRunFacts:
    """The ``RunFacts`` of a whole run (``first_step`` 0) from its states and inputs given in step order, in chunks
    of any size and in any interleaving of the two: equal to those of the ``RunRecord`` of the same arrays, to the
    bit (the TSS by ``cost.StreamingTSS``).

    Memory stays bounded: the last state and input, the timelines (one entry per change), and the |e|^2 of the
    states past the inputs given so far (until the inputs tell whether the controller was on by then). A run's
    slave cannot publish a state before the input of its step, so in a run's logs those are a few blocks.

    Parameters
    ----------
    dt : float
        Step size h.
    n_steps : int
        N: the run has the states of steps 0..N and the inputs of steps 0..N-1.
    delay_steps : int
        The transport delay d: an input of step k was computed from the states of step k - d.
    """

    def __init__(self, *, dt: float, n_steps: int, delay_steps: int) -> None:
        self.dt, self.n_steps, self.delay_steps = dt, n_steps, delay_steps
        self._states = 0  # states given so far (steps 0.._states-1)
        self._inputs = 0
        self._last_error = np.full(3, np.nan)
        self._x0: tuple[tuple[float, ...], tuple[float, ...]] = ((), ())
        self._diverged_at: int | None = None
        self._enable_step: int | None = None
        self._tss: StreamingTSS | None = None
        self._undecided = [np.zeros(0)]  # the |e|^2 of the states from _undecided_from on
        self._undecided_from = 0
        self._last_gains: np.ndarray | None = None
        self._last_enabled: np.ndarray | None = None
        self._gains: list[dict] = []
        self._enable: list[dict] = []

    def add_states(self, master: np.ndarray, slave: np.ndarray) -> None:
        """The next states, shape (m, 3) each."""
        with np.errstate(over="ignore", invalid="ignore"):
            q = squared_error_norms(master, slave)
        bad = np.flatnonzero(~np.isfinite(q))
        if self._diverged_at is None and bad.size:
            self._diverged_at = self._states + int(bad[0])
        if len(q):
            self._last_error = np.asarray(master[-1], dtype=float) - np.asarray(slave[-1], dtype=float)
        if len(q) and self._states == 0:
            self._x0 = tuple(map(float, master[0])), tuple(map(float, slave[0]))
        self._states += len(q)
        self._undecided.append(q)
        self._decide()

    def add_inputs(self, enabled: np.ndarray, gains: np.ndarray) -> None:
        """The next inputs: whether each was the law's, shape (m,), and the gains it was computed with, (m, 3)."""
        first = self._inputs
        self._inputs += len(enabled)
        self._extend_timeline(self._gains, gains, self._last_gains, first, _gains_entry)
        self._extend_timeline(self._enable, enabled, self._last_enabled, first, _enable_entry)
        if len(enabled):
            self._last_gains, self._last_enabled = gains[-1:], enabled[-1:]
        on = np.flatnonzero(enabled)
        if self._enable_step is None and on.size:
            self._enable_step = first + int(on[0]) - self.delay_steps
            if 0 <= self._enable_step < self.n_steps:
                self._tss = StreamingTSS(dt=self.dt, n_states=self.n_steps + 1 - self._enable_step)
        self._decide()

    def _extend_timeline(
        self,
        timeline: list[dict],
        values: np.ndarray,
        last: np.ndarray | None,
        first: int,
        entry: Callable[[int, float, np.ndarray], dict],
    ) -> None:
        """Append to ``timeline`` an entry for each of ``values`` (inputs ``first``, ...) that differs from the one
        before it (``last``: the input before ``first``; the first input of the run always has one)."""
        with_last = values if last is None else np.concatenate((last, values))
        offset = first - (0 if last is None else 1)
        for i in changes(with_last):
            if last is None or i > 0:
                timeline.append(entry(offset + int(i), self.dt, with_last[i]))

    def _decide(self) -> None:
        """Pass on (to the TSS) or drop the |e|^2 of the states the inputs given so far decide: state k counts
        once the controller is known to be on from step k or before, and never if the inputs up to step k + d
        were all off."""
        q = np.concatenate(self._undecided)
        first = self._undecided_from
        if self._enable_step is not None:
            if self._tss is not None:
                self._tss.add(q[max(self._enable_step - first, 0) :])
            decided = len(q)
        else:
            decided = min(max(self._inputs - self.delay_steps - first, 0), len(q))
        self._undecided = [q[decided:]]
        self._undecided_from = first + decided

    def facts(self) -> RunFacts:
        """The run's facts, once all its states and inputs were given (ValueError before)."""
        if (self._states, self._inputs) != (self.n_steps + 1, self.n_steps):
            raise ValueError(
                f"a run of {self.n_steps} steps has {self.n_steps + 1} states and {self.n_steps} inputs, "
                f"given {self._states} and {self._inputs}"
            )
        return RunFacts(
            n_steps=self.n_steps,
            dt=self.dt,
            enable_step=self._enable_step,
            diverged_at_step=self._diverged_at,
            tss_after_enable=None if self._tss is None else self._tss.total,
            final_error_norm=float(np.linalg.norm(self._last_error)),
            gains=self._gains,
            enable=self._enable,
            master_x0=self._x0[0],
            slave_x0=self._x0[1],
        )
