"""The slave oscillator node /colpitts_slave.

It holds S_k and advances it only with U_k, the control input computed for
step k (held over [t_k, t_k+1], one RK4 step of the core), then publishes
S_{k+1}. S_0 is published by the start service once the ring is connected.
Each S_k goes to the publish log with its publish time; the heartbeat
reports the last step published. The slave circuit has its own parameters
a, b, c, d, e (read-only, default the paper's): a slave off its nominal
values by the components' tolerances (``colpitts_core.conditions``).
"""

from __future__ import annotations

import math
import time
from dataclasses import astuple

from diagnostic_msgs.msg import DiagnosticStatus
from std_srvs.srv import Trigger

from colpitts_core.conditions import Conditions
from colpitts_core.model import PAPER_PARAMS, SLAVE_X0, ColpittsParams
from colpitts_core.stepper import rk4_step
from colpitts_graph.cdr import CONTROL_INPUT, OSCILLATOR_STATE
from colpitts_graph.descriptors import declare_described
from colpitts_graph.heartbeat import Status
from colpitts_graph.node_support import (
    check_finite,
    connection_gap,
    declare_initial_state,
    serialized_publish,
    spin_nodes,
    stamp,
)
from colpitts_graph.publish_log import STATE_RECORD
from colpitts_graph.ring_node import RingNode
from colpitts_graph.topics import CONTROL_TOPIC, CONTROLLER_NODE, RING_QOS, SLAVE_NODE, SLAVE_STATE_TOPIC
from colpitts_msgs.msg import ControlInput, OscillatorState


class SlaveNode(RingNode):
    """Publishes S_0 on start, then S_{k+1} = RK4(S_k, U_k) for each U_k received."""

    def __init__(self) -> None:
        super().__init__(
            SLAVE_NODE, STATE_RECORD, output_topic=SLAVE_STATE_TOPIC, inputs={CONTROL_TOPIC: CONTROLLER_NODE}
        )
        self._state = declare_initial_state(self, SLAVE_X0, who="Slave")
        self._step = 0
        self._started = False
        self._ignored = 0  # control inputs not for the current step (logged at most once a second)
        self._params = self._declare_oscillator_parameters().as_tuple()
        self._pub = self.create_publisher(OscillatorState, SLAVE_STATE_TOPIC, RING_QOS)
        # Serialized both ways (colpitts_graph.cdr): the same messages on the wire, without rclpy's conversions.
        self._sub = self.create_subscription(ControlInput, CONTROL_TOPIC, self.on_control, RING_QOS, raw=True)
        self.create_service(Trigger, "~/start", self.on_start)
        self._encode_state = OSCILLATOR_STATE.encoder("slave")
        self._publish_state = serialized_publish(self._pub)

    def _declare_oscillator_parameters(self) -> ColpittsParams:
        """Declare a, b, c, d, e (read-only) and return them, validated as a slave's (each > 0)."""
        params = ColpittsParams(
            *(
                declare_described(
                    self,
                    name,
                    default,
                    f"Slave oscillator parameter {name} of eq. (1), > 0 (the paper's: {default}); the "
                    "controller's law keeps the nominal ones.",
                    value_range=(0.0, 1e6),
                )
                for name, default in zip("abcde", astuple(PAPER_PARAMS))
            )
        )
        return Conditions(slave_params=params).slave_params

    def on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Publish S_0 once every subscriber of /slave/state is matched; a clear refusal otherwise."""
        gap = connection_gap(self, self._pub, min_subscribers=self._min_subscribers, subscription=self._sub)
        if self._started:
            response.success, response.message = False, f"already started, at step {self._step}"
        elif gap is not None:
            response.success, response.message = False, f"not connected: {gap}"
        else:
            self._started = True
            check_finite(self, "slave state", 0, self._state)
            self._publish()
            response.success, response.message = True, "started: published S_0"
            self._heartbeat.publish()
        return response

    def status(self) -> Status:
        """The heartbeat: the last step published (-1 before the start)."""
        if not self._started:
            return DiagnosticStatus.OK, "waiting for ~/start", {"step": -1}
        return DiagnosticStatus.OK, f"waiting for U_{self._step}", {"step": self._step}

    def on_control(self, data: bytes) -> None:
        """U_k (serialized) for the current step k: advance to S_{k+1} and publish it; others are not ours."""
        step, _, u, *_ = CONTROL_INPUT.decode_fields(data)
        if not self._started or step != self._step:
            self._ignored += 1
            self.get_logger().warning(
                f"ignored control input for step {step}, slave is at step {self._step} "
                f"({self._ignored} ignored so far)",
                throttle_duration_sec=1.0,
            )
            return
        check_finite(self, "control input", step, (u,), received=(CONTROL_TOPIC, CONTROLLER_NODE))
        self._state = rk4_step(*self._state, u, self._h, self._params)
        self._step += 1
        check_finite(self, "slave state", self._step, self._state)
        self._publish()

    def _publish(self) -> None:
        t = self._step * self._h
        # Logged before publishing: a run counts as complete once its messages were received.
        self._log.append(time.perf_counter(), math.nan, self._step, *self._state)
        self._publish_state(self._encode_state(*stamp(t), self._step, t, *self._state))


def main(args: list[str] | None = None) -> int:
    return spin_nodes([SlaveNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
