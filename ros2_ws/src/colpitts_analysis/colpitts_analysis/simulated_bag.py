"""Write an offline run (``colpitts_core.simulate`` trajectory) as a bag with the graph's topics and types.

The bag looks like a recording of the node graph for the same schedule:
/clock, /master/state, /slave/state and /controller/u per step (no
/sync_error; under the adaptive law /controller/estimates too), log time = sim time t_k, and on run_parameters
the master's ``steps`` and the controller's and the slave's parameters that state the loop's conditions and law.
It lets the analysis verbs be used on the offline simulator's output, and the tests check them on it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from colpitts_core.simulate import Trajectory
from colpitts_graph.condition_parameters import condition_parameters
from colpitts_graph.topics import (
    CLOCK_QOS,
    CLOCK_TYPE,
    CONTROL_INPUT_TYPE,
    CONTROL_TOPIC,
    CONTROLLER_NODE,
    DIAGNOSTIC_ARRAY_TYPE,
    ESTIMATES_TOPIC,
    MASTER_NODE,
    MASTER_STATE_TOPIC,
    OSCILLATOR_STATE_TYPE,
    PARAMETER_ESTIMATES_TYPE,
    PARAMETER_EVENT_TYPE,
    RECORDED_PUBLISHERS_CHANNEL,
    RING_QOS,
    RUN_PARAMETERS_QOS,
    RUN_PARAMETERS_TOPIC,
    SLAVE_NODE,
    SLAVE_STATE_TOPIC,
    absolute_name,
    clock_topic,
)
from colpitts_msgs.msg import ControlInput, OscillatorState, ParameterEstimates
from colpitts_recorder.bag_writer import BagWriter, WriterOptions
from colpitts_recorder.message_definitions import message_definition
from colpitts_recorder.metadata import BagMetadata, qos_dict

_NS = 1_000_000_000


def _stamp(msg: OscillatorState | ControlInput | ParameterEstimates | Clock, nanoseconds: int) -> None:
    stamp = msg.clock if isinstance(msg, Clock) else msg.header.stamp
    stamp.sec, stamp.nanosec = divmod(nanoseconds, _NS)


def _run_parameters(trajectory: Trajectory, namespace: str) -> list[ParameterEvent]:
    """What the ring nodes would have published on run_parameters for ``trajectory``'s schedule and conditions
    (the master: its last step; the controller and the slave: the loop's conditions)."""
    scenario = trajectory.scenario
    parameters = condition_parameters(scenario)
    master = {"steps": scenario.n_steps}
    controller = parameters[CONTROLLER_NODE] | {"enable_step": scenario.enable_step}
    slave = parameters[SLAVE_NODE]
    return [
        ParameterEvent(
            node=absolute_name(node, namespace),
            new_parameters=[Parameter(name, value=value).to_parameter_msg() for name, value in values.items()],
        )
        for node, values in ((MASTER_NODE, master), (CONTROLLER_NODE, controller), (SLAVE_NODE, slave))
    ]


def write_trajectory_bag(
    bag_dir: Path | str,
    trajectory: Trajectory,
    *,
    options: WriterOptions | None = None,
    last_step: int | None = None,
    repeat_steps: Sequence[int] = (),
    namespace: str = "/",
    extra_run_parameters: Sequence[ParameterEvent] = (),
    publishers: Sequence[DiagnosticStatus] | None = None,
) -> BagMetadata:
    """Write steps 0..``last_step`` (default all) of ``trajectory`` as a bag; return its metadata.

    The states of ``repeat_steps`` are written twice, as a second publisher on the ring topics would have. The
    topics are those of a graph run in ``namespace``. ``extra_run_parameters`` follow the nodes' own events, as
    another publisher's would; ``publishers`` (if given) go on the recorder's publishers channel.
    """
    scenario, gains = trajectory.scenario, trajectory.gains
    n = scenario.n_steps if last_step is None else last_step
    clock = clock_topic(namespace)
    master_topic, slave_topic, control_topic, estimates_topic, run_parameters_topic = (
        absolute_name(name, namespace)
        for name in (MASTER_STATE_TOPIC, SLAVE_STATE_TOPIC, CONTROL_TOPIC, ESTIMATES_TOPIC, RUN_PARAMETERS_TOPIC)
    )
    law = scenario.law
    topics = {
        clock: (CLOCK_TYPE, CLOCK_QOS),
        master_topic: (OSCILLATOR_STATE_TYPE, RING_QOS),
        slave_topic: (OSCILLATOR_STATE_TYPE, RING_QOS),
        control_topic: (CONTROL_INPUT_TYPE, RING_QOS),
        run_parameters_topic: (PARAMETER_EVENT_TYPE, RUN_PARAMETERS_QOS),
    }
    if law.is_adaptive:
        topics[estimates_topic] = (PARAMETER_ESTIMATES_TYPE, RING_QOS)
    with BagWriter(bag_dir, options) as writer:
        for topic, (type_name, qos) in topics.items():
            writer.add_topic(topic, message_definition(type_name), offered_qos_profiles=[qos_dict(qos)])
        for event in [*_run_parameters(trajectory, namespace), *extra_run_parameters]:
            writer.write(run_parameters_topic, serialize_message(event), log_time_ns=0, publish_time_ns=0)
        if publishers is not None:
            channel = absolute_name(RECORDED_PUBLISHERS_CHANNEL, namespace)
            writer.add_topic(channel, message_definition(DIAGNOSTIC_ARRAY_TYPE), offered_qos_profiles=[])
            message = serialize_message(DiagnosticArray(status=list(publishers)))
            writer.write(channel, message, log_time_ns=0, publish_time_ns=0)
        for k in range(n + 1):
            t_ns = round(k * scenario.dt * _NS)
            tick = Clock()
            _stamp(tick, t_ns)
            writer.write(clock, serialize_message(tick), log_time_ns=t_ns, publish_time_ns=t_ns)
            for topic, states, frame in (
                (master_topic, trajectory.master, "master"),
                (slave_topic, trajectory.slave, "slave"),
            ):
                msg = OscillatorState(step=k, t=k * scenario.dt, x=states[k, 0], y=states[k, 1], z=states[k, 2])
                msg.header.frame_id = frame
                _stamp(msg, t_ns)
                for _ in range(2 if k in repeat_steps else 1):
                    writer.write(topic, serialize_message(msg), log_time_ns=t_ns, publish_time_ns=t_ns)
            if k < scenario.n_steps:
                control = ControlInput(
                    step=k,
                    t=k * scenario.dt,
                    u=float(trajectory.u[k]),
                    enabled=k - scenario.conditions.delay_steps >= scenario.enable_step,
                    k1=gains.k1,
                    k2=gains.k2,
                    k3=gains.k3,
                )
                control.header.frame_id = "controller"
                _stamp(control, t_ns)
                writer.write(control_topic, serialize_message(control), log_time_ns=t_ns, publish_time_ns=t_ns)
            if k < scenario.n_steps and law.is_adaptive:
                a_hat, b_hat, c_hat, d_hat = (float(v) for v in trajectory.estimates[k])
                estimates = ParameterEstimates(
                    step=k,
                    t=k * scenario.dt,
                    a_hat=a_hat,
                    b_hat=b_hat,
                    c_hat=c_hat,
                    d_hat=d_hat,
                    adaptation_gain=law.adaptation_gain,
                )
                estimates.header.frame_id = "controller"
                _stamp(estimates, t_ns)
                writer.write(estimates_topic, serialize_message(estimates), log_time_ns=t_ns, publish_time_ns=t_ns)
    return writer.metadata
