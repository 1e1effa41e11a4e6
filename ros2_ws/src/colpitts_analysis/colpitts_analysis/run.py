"""A recorded run as arrays (a ``colpitts_core.run_record.RunRecord``, as the launcher's), from a bag: the states
per step, the control inputs, the gains, the conditions and the law the nodes ran under, and the adaptive law's
estimates.

The step index in the messages, not the log time, places every sample: log
times follow /clock as the recorder saw it and may lag a state by a step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from colpitts_analysis.bag import Bag, BagError
from colpitts_core.adaptive import PAPER_LAW, Law
from colpitts_core.conditions import IDEAL, Conditions
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.run_record import RunRecord, changes, gains_timeline
from colpitts_graph.condition_parameters import conditions_from_parameters, law_from_parameters
from colpitts_graph.topics import (
    CONTROL_INPUT_TYPE,
    CONTROL_TOPIC,
    CONTROLLER_NODE,
    ESTIMATES_TOPIC,
    MASTER_NODE,
    MASTER_STATE_TOPIC,
    OSCILLATOR_STATE_TYPE,
    PARAMETER_ESTIMATES_TYPE,
    PARAMETER_EVENTS_TOPIC,
    RECORDED_PUBLISHERS_CHANNEL,
    RUN_PARAMETERS_TOPIC,
    SLAVE_NODE,
    SLAVE_STATE_TOPIC,
    absolute_name,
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
class BagRun(RunRecord):
    """The synchronisation run of a bag: its ``RunRecord`` and what else the bag says about it.

    The record holds the contiguous steps both oscillators have from the first one (``first_step``, ``t`` as
    recorded) and one input per /controller/u message (``control_steps``). ``conditions``: the loop's, from the
    nodes' parameters as the run started (``run_parameters``); the record's delay is theirs. ``stated_steps``: the
    last step N the master was to publish (its ``steps`` parameter there), None if the bag does not say or it was
    0 (run until stopped). ``law``: the controller's, from its parameters as the run started; under the adaptive
    law ``estimates`` (M', 4) are the (a^, b^, c^, d^) the input of each of ``estimate_steps`` (M',) was computed
    with, and ``adaptation_gains`` (M',) the identifier gain in force then (empty without estimates messages).
    """

    delay_steps: int = field(init=False)  # conditions.delay_steps
    gain_events: list[GainEvent] = field(default_factory=list)
    conditions: Conditions = IDEAL
    notes: list[str] = field(default_factory=list)
    duplicates: dict[str, int] = field(default_factory=dict)  # topic -> messages that repeated a step
    stated_steps: int | None = None
    law: Law = PAPER_LAW
    estimate_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    estimates: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    adaptation_gains: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # Publishers whose messages the bag may hold besides the run's own (the recorder's publishers channel), and
    # run_parameters events that cannot be told to be their node's own: one line each.
    foreign_publishers: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay_steps", self.conditions.delay_steps)
        super().__post_init__()

    def gain_changes(self) -> list[dict[str, float]]:
        """Steps at which the (k1, k2, k3) used by the controller differ from the input before: [{step, k1, k2,
        k3}, ...]."""
        return [{key: change[key] for key in ("step", "k1", "k2", "k3")} for change in gains_timeline(self)]

    def adaptation_gain_changes(self) -> list[dict[str, float]]:
        """Steps at which the adaptation gain of the estimates differs from the step before: [{step,
        adaptation_gain}, ...] (empty without estimates)."""
        gains = self.adaptation_gains
        return [{"step": int(self.estimate_steps[i]), "adaptation_gain": float(gains[i])} for i in changes(gains)]


def _parameter_events(raw_log_time: int, event: Any, node: str) -> list[GainEvent]:
    if event.node != node:
        return []
    events = []
    for kind, parameters in (("new", event.new_parameters), ("changed", event.changed_parameters)):
        for parameter in parameters:
            value_field = _VALUE_FIELDS.get(parameter.value.type)
            value = getattr(parameter.value, value_field) if value_field else None
            events.append(GainEvent(raw_log_time, event.node, parameter.name, value, kind))
    return events


def graph_namespace(bag: Bag) -> str:
    """The ROS namespace the bag's graph ran in (``/`` for the root): where its master state topic is.

    Raises
    ------
    BagError
        If the bag holds the master states of graphs in several namespaces.
    """
    suffix = "/" + MASTER_STATE_TOPIC
    found = sorted(topic[: -len(suffix)] or "/" for topic in bag.topics if topic.endswith(suffix))
    if len(found) > 1:
        raise BagError(f"{bag.path}: holds the graphs of several namespaces ({', '.join(found)}); one per bag")
    return found[0] if found else "/"


def graph_topic(bag: Bag, name: str) -> str:
    """The bag's name of the graph topic ``name`` (a ``colpitts_graph.topics`` constant)."""
    return absolute_name(name, graph_namespace(bag))


def gain_events(bag: Bag) -> list[GainEvent]:
    """Parameters of the bag's controller declared (``new``) or set (``changed``) during the run, in log-time
    order."""
    if not _has_messages(bag, PARAMETER_EVENTS_TOPIC):
        return []
    controller = graph_topic(bag, CONTROLLER_NODE)
    events = []
    for raw, event in bag.decoded(PARAMETER_EVENTS_TOPIC):
        events += _parameter_events(raw.log_time_ns, event, controller)
    return events


def run_conditions(parameters: dict[str, dict[str, Any]], namespace: str) -> Conditions:
    """The loop's conditions from the ring nodes' parameters (full node name -> {name: value}) as they started:
    the controller's delay and noise, the slave's oscillator parameters (None if the master's, the nominal ones).

    Raises
    ------
    BagError
        If the recorded values are not admissible conditions.
    """
    controller = parameters.get(absolute_name(CONTROLLER_NODE, namespace), {})
    slave = parameters.get(absolute_name(SLAVE_NODE, namespace), {})
    try:
        return conditions_from_parameters(controller, slave, nominal=PAPER_PARAMS)
    except ValueError as error:  # InvalidConditionsError, or a ColpittsParams refusal
        raise BagError(f"the recorded node parameters are not a loop's conditions: {error}") from None


def run_law(parameters: dict[str, dict[str, Any]], namespace: str) -> Law:
    """The controller's law from its parameters as it started (the paper's if the bag does not say).

    Raises
    ------
    BagError
        If the recorded values are not a law.
    """
    try:
        return law_from_parameters(parameters.get(absolute_name(CONTROLLER_NODE, namespace), {}))
    except ValueError as error:  # InvalidLawError
        raise BagError(f"the recorded controller parameters are not a law: {error}") from None


def _level(value: Any) -> int:
    """A DiagnosticStatus level as a number (rclpy's ``byte`` is ``bytes``, a schema decoder's an int)."""
    return value[0] if isinstance(value, (bytes, bytearray)) else int(value)


def run_parameters_of_own_nodes(
    events: dict[str, list[dict[str, Any]]], own_publishers: set[str] | None
) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """Each node's parameters from its own latched ``run_parameters`` event, and why any event was not taken.

    ``events``: node named in the event -> the parameters of each event naming it; ``own_publishers``: the nodes
    the recorder saw as the run's own publishers of run_parameters (None: a bag without the publishers channel).
    A message does not say who sent it: an event is its node's own when it is the only one naming that node, and
    that node published there.
    """
    taken, refused = {}, []
    for node, claims in events.items():
        if len(claims) > 1:
            refused.append(f"{len(claims)} run_parameters events name {node}: its conditions are not taken")
        elif own_publishers is not None and node not in own_publishers:
            refused.append(f"a run_parameters event names {node}, which the recorder did not see publish there")
        else:
            taken[node] = claims[0]
    return taken, refused


def _has_messages(bag: Bag, topic: str) -> bool:
    return topic in bag.topics and bag.topics[topic].count > 0


def extract_run(bag: Bag) -> BagRun:
    """The run of ``bag`` (one pass over the file); ``BagError`` if it has no usable master and slave states."""
    master_topic, slave_topic, control_topic, estimates_topic, controller = (
        graph_topic(bag, name)
        for name in (MASTER_STATE_TOPIC, SLAVE_STATE_TOPIC, CONTROL_TOPIC, ESTIMATES_TOPIC, CONTROLLER_NODE)
    )
    bag.require_type(master_topic, OSCILLATOR_STATE_TYPE)
    bag.require_type(slave_topic, OSCILLATOR_STATE_TYPE)
    notes = []
    topics = [master_topic, slave_topic]
    if _has_messages(bag, control_topic):
        bag.require_type(control_topic, CONTROL_INPUT_TYPE)
        topics.append(control_topic)
    else:
        notes.append(f"no {control_topic} messages: the controller's schedule is unknown")
    if _has_messages(bag, estimates_topic):
        bag.require_type(estimates_topic, PARAMETER_ESTIMATES_TYPE)
        topics.append(estimates_topic)
    if _has_messages(bag, PARAMETER_EVENTS_TOPIC):
        topics.append(PARAMETER_EVENTS_TOPIC)
    run_parameters_topic = graph_topic(bag, RUN_PARAMETERS_TOPIC)
    if _has_messages(bag, run_parameters_topic):
        topics.append(run_parameters_topic)
    else:
        notes.append(f"no {run_parameters_topic} messages: the loop's conditions are taken as ideal")
    publishers_channel = graph_topic(bag, RECORDED_PUBLISHERS_CHANNEL)
    recorded_publishers = _has_messages(bag, publishers_channel)
    if recorded_publishers:
        topics.append(publishers_channel)
    parameters: dict[str, list[dict[str, Any]]] = {}
    foreign: list[str] = []
    own_run_parameters: set[str] = set()
    states: dict[str, dict[int, tuple[float, float, float, float]]] = {master_topic: {}, slave_topic: {}}
    control: list[tuple[int, float, bool, float, float, float]] = []
    estimates: dict[int, tuple[float, float, float, float, float]] = {}
    events: list[GainEvent] = []
    duplicates: dict[str, int] = {}
    control_seen: set[int] = set()
    for raw, m in bag.decoded(topics):
        if raw.topic == PARAMETER_EVENTS_TOPIC:
            events += _parameter_events(raw.log_time_ns, m, controller)
            continue
        if raw.topic == run_parameters_topic:
            events = _parameter_events(raw.log_time_ns, m, m.node)
            parameters.setdefault(m.node, []).append({e.name: e.value for e in events})
            continue
        if raw.topic == publishers_channel:
            for status in m.status:
                if _level(status.level) != 0:
                    foreign.append(status.message)
                elif status.name == run_parameters_topic:
                    own_run_parameters.update(kv.value for kv in status.values if kv.key == "node")
            continue
        step = int(m.step)
        if raw.topic == estimates_topic:
            if step in estimates:
                duplicates[raw.topic] = duplicates.get(raw.topic, 0) + 1
            estimates[step] = (m.a_hat, m.b_hat, m.c_hat, m.d_hat, m.adaptation_gain)
            continue
        if raw.topic == control_topic:
            if step in control_seen:
                duplicates[raw.topic] = duplicates.get(raw.topic, 0) + 1
            control_seen.add(step)
            control.append((step, m.u, bool(m.enabled), m.k1, m.k2, m.k3))
        else:
            if step in states[raw.topic]:
                duplicates[raw.topic] = duplicates.get(raw.topic, 0) + 1
            states[raw.topic][step] = (m.t, m.x, m.y, m.z)
    own_parameters, refused = run_parameters_of_own_nodes(
        parameters, own_run_parameters if recorded_publishers else None
    )
    foreign += refused
    if not recorded_publishers:
        notes.append(f"no {publishers_channel} messages: the publishers of the run's topics were not recorded")
    master, slave = states[master_topic], states[slave_topic]
    common = sorted(set(master) & set(slave))
    if len(common) < 2:
        raise BagError(f"{bag.path}: fewer than 2 steps with both master and slave states")
    first = common[0]
    contiguous = [k for i, k in enumerate(common) if k == first + i]
    if len(contiguous) < len(common):
        notes.append(f"steps missing after step {contiguous[-1]}: using steps {first}..{contiguous[-1]}")
    if first != 0:
        notes.append(f"the states start at step {first}, not 0")
    t = np.array([master[k][0] for k in contiguous])
    control.sort()
    columns = list(zip(*control, strict=True)) if control else [[]] * 6
    estimate_steps = np.array(sorted(estimates), dtype=np.int64)
    estimate_rows = np.array([estimates[k] for k in estimate_steps], dtype=float).reshape(-1, 5)
    return BagRun(
        dt=float((t[-1] - t[0]) / (contiguous[-1] - first)),
        first_step=first,
        t=t,
        master=np.array([master[k][1:] for k in contiguous]),
        slave=np.array([slave[k][1:] for k in contiguous]),
        control_steps=np.array(columns[0], dtype=np.int64),
        u=np.array(columns[1], dtype=float),
        enabled=np.array(columns[2], dtype=bool),
        gains=np.array(list(zip(columns[3], columns[4], columns[5], strict=True)), dtype=float).reshape(-1, 3),
        gain_events=events,
        conditions=run_conditions(own_parameters, graph_namespace(bag)),
        notes=notes,
        duplicates=duplicates,
        stated_steps=stated_steps(own_parameters, graph_namespace(bag)),
        foreign_publishers=foreign,
        law=run_law(own_parameters, graph_namespace(bag)),
        estimate_steps=estimate_steps,
        estimates=estimate_rows[:, :4],
        adaptation_gains=estimate_rows[:, 4],
    )


def stated_steps(parameters: dict[str, dict[str, Any]], namespace: str) -> int | None:
    """The last step N of the run as its master stated it (``steps`` in run_parameters), None if not stated or
    0 (run until stopped)."""
    steps = parameters.get(absolute_name(MASTER_NODE, namespace), {}).get("steps")
    return steps if isinstance(steps, int) and not isinstance(steps, bool) and steps > 0 else None
