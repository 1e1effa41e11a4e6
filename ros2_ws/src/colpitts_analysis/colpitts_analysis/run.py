"""A recorded run as arrays: the states per step, the control inputs, the enable step, the gains timeline.

The step index in the messages, not the log time, places every sample: log
times follow /clock as the recorder saw it and may lag a state by a step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from colpitts_analysis.bag import Bag, BagError
from colpitts_graph.topics import (
    CONTROL_INPUT_TYPE,
    CONTROL_TOPIC,
    CONTROLLER_NODE,
    MASTER_STATE_TOPIC,
    OSCILLATOR_STATE_TYPE,
    PARAMETER_EVENTS_TOPIC,
    SLAVE_STATE_TOPIC,
)

# rcl_interfaces/msg/ParameterType: which field of ParameterValue holds the value.
_VALUE_FIELDS = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value"}


@dataclass(frozen=True)
class GainEvent:
    """A parameter of the controller node declared or set during the run (from /parameter_events)."""

    log_time_ns: int
    node: str
    name: str
    value: Any
    kind: str  # "new" or "changed"


@dataclass(frozen=True)
class Run:
    """The synchronisation run of a bag.

    ``steps``, ``t`` have shape (N+1,); ``master``, ``slave`` (N+1, 3): the
    contiguous steps both oscillators have from the first one. ``control_*``
    have shape (M,), ``gains`` (M, 3): one row per /controller/u message.
    """

    dt: float
    steps: np.ndarray
    t: np.ndarray
    master: np.ndarray
    slave: np.ndarray
    control_steps: np.ndarray
    u: np.ndarray
    enabled: np.ndarray
    gains: np.ndarray
    gain_events: list[GainEvent]
    notes: list[str] = field(default_factory=list)

    @property
    def n_steps(self) -> int:
        """Steps N covered by the states (their count minus one)."""
        return len(self.steps) - 1

    @property
    def error(self) -> np.ndarray:
        """e = master - slave, shape (N+1, 3)."""
        return self.master - self.slave

    @property
    def enable_step(self) -> int | None:
        """First step the controller computed with ``enabled`` true, or None."""
        on = np.flatnonzero(self.enabled)
        return int(self.control_steps[on[0]]) if on.size else None

    def gain_changes(self) -> list[dict[str, float]]:
        """Steps at which the (k1, k2, k3) used by the controller differ from the step before."""
        changes = []
        for i in range(len(self.gains)):
            if i == 0 or not np.array_equal(self.gains[i], self.gains[i - 1]):
                k1, k2, k3 = (float(v) for v in self.gains[i])
                changes.append({"step": int(self.control_steps[i]), "k1": k1, "k2": k2, "k3": k3})
        return changes


def _states(bag: Bag, topic: str) -> dict[int, tuple[float, float, float, float]]:
    bag.require_type(topic, OSCILLATOR_STATE_TYPE)
    return {int(m.step): (m.t, m.x, m.y, m.z) for _, m in bag.decoded(topic)}


def gain_events(bag: Bag, node: str = f"/{CONTROLLER_NODE}") -> list[GainEvent]:
    """Parameters of ``node`` declared (``new``) or set (``changed``) during the run, in log-time order."""
    if PARAMETER_EVENTS_TOPIC not in bag.topics or bag.topics[PARAMETER_EVENTS_TOPIC].count == 0:
        return []
    events = []
    for raw, event in bag.decoded(PARAMETER_EVENTS_TOPIC):
        if event.node != node:
            continue
        for kind, parameters in (("new", event.new_parameters), ("changed", event.changed_parameters)):
            for parameter in parameters:
                value_field = _VALUE_FIELDS.get(parameter.value.type)
                value = getattr(parameter.value, value_field) if value_field else None
                events.append(GainEvent(raw.log_time_ns, event.node, parameter.name, value, kind))
    return events


def extract_run(bag: Bag) -> Run:
    """The run of ``bag``; ``BagError`` if it has no usable master and slave states."""
    master, slave = _states(bag, MASTER_STATE_TOPIC), _states(bag, SLAVE_STATE_TOPIC)
    notes = []
    common = sorted(set(master) & set(slave))
    if len(common) < 2:
        raise BagError(f"{bag.path}: fewer than 2 steps with both master and slave states")
    first = common[0]
    contiguous = [k for i, k in enumerate(common) if k == first + i]
    if len(contiguous) < len(common):
        notes.append(f"steps missing after step {contiguous[-1]}: using steps {first}..{contiguous[-1]}")
    if first != 0:
        notes.append(f"the states start at step {first}, not 0")
    steps = np.array(contiguous, dtype=np.int64)
    t = np.array([master[k][0] for k in contiguous])
    dt = float((t[-1] - t[0]) / (steps[-1] - steps[0]))
    control: list[tuple[int, float, bool, float, float, float]] = []
    if CONTROL_TOPIC in bag.topics and bag.topics[CONTROL_TOPIC].count:
        bag.require_type(CONTROL_TOPIC, CONTROL_INPUT_TYPE)
        control = sorted((int(m.step), m.u, bool(m.enabled), m.k1, m.k2, m.k3) for _, m in bag.decoded(CONTROL_TOPIC))
    else:
        notes.append(f"no {CONTROL_TOPIC} messages: the controller's schedule is unknown")
    columns = list(zip(*control, strict=True)) if control else [[]] * 6
    return Run(
        dt=dt,
        steps=steps,
        t=t,
        master=np.array([master[k][1:] for k in contiguous]),
        slave=np.array([slave[k][1:] for k in contiguous]),
        control_steps=np.array(columns[0], dtype=np.int64),
        u=np.array(columns[1], dtype=float),
        enabled=np.array(columns[2], dtype=bool),
        gains=np.array(list(zip(columns[3], columns[4], columns[5], strict=True)), dtype=float).reshape(-1, 3),
        gain_events=gain_events(bag),
        notes=notes,
    )
