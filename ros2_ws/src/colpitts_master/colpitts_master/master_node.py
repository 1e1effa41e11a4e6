"""The master oscillator node /colpitts_master: the pacer of the lockstep ring.

It advances the free oscillator (u = 0) one RK4 step of h = 1 / rate_hz per
step, publishes M_k on /master/state and t_k on /clock. It depends on nobody,
so it runs ahead of the slave by at most ``window`` steps (pipelining), gated
by the slave states it receives. With rtf > 0, step k is released at
t0 + (k - lead) h / rtf (the spinner wakes the node then): ``lead`` steps
early, so that the ring has lead + 1 periods to finish step k (publish
S_{k+1}) by its deadline t0 + (k + 1) h / rtf; with rtf = 0 as soon as the
window allows. Each M_k goes to the publish log with its publish time and
that deadline, and the time S_{k+1} arrived (step k finished), all on the
master's clock: M_k's record waits for S_{k+1} (at most ``window`` records
wait), so the run's lateness and latency never compare two hosts' clocks. The
heartbeat reports the last step published.
"""

from __future__ import annotations

import math
import time
from collections import deque

from diagnostic_msgs.msg import DiagnosticStatus
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from colpitts_core.model import MASTER_X0, PAPER_PARAMS
from colpitts_core.stepper import rk4_step
from colpitts_graph.cdr import OSCILLATOR_STATE, encode_clock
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
from colpitts_graph.publish_log import MASTER_RECORD
from colpitts_graph.ring_node import RingNode
from colpitts_graph.topics import (
    CLOCK_QOS,
    CLOCK_TOPIC,
    DEFAULT_LEAD,
    DEFAULT_WINDOW,
    LEAD_RANGE,
    MASTER_NODE,
    MASTER_STATE_TOPIC,
    RING_QOS,
    SLAVE_NODE,
    SLAVE_STATE_TOPIC,
    WINDOW_RANGE,
    lead_window_admissible,
)
from colpitts_msgs.msg import OscillatorState

_MAX_STEPS = 2**40


class MasterNode(RingNode):
    """Publishes M_0, M_1, ... on /master/state and /clock, paced and gated by the slave's progress."""

    def __init__(self) -> None:
        super().__init__(
            MASTER_NODE, MASTER_RECORD, output_topic=MASTER_STATE_TOPIC, inputs={SLAVE_STATE_TOPIC: SLAVE_NODE}
        )
        self._rtf = declare_described(
            self,
            "rtf",
            1.0,
            "Real-time factor: 1 = real time, 2 = twice as fast, 0 = as fast as possible.",
            value_range=(0.0, 1e3),
        )
        self._last = (
            declare_described(
                self,
                "steps",
                0,
                "Last step N to publish (states M_0..M_N); 0 = run until stopped.",
                value_range=(0, _MAX_STEPS),
            )
            or _MAX_STEPS
        )
        self._window = declare_described(
            self,
            "window",
            DEFAULT_WINDOW,
            "How many steps the master may run ahead of the slave (pipelining).",
            value_range=WINDOW_RANGE,
        )
        self._lead = declare_described(
            self,
            "lead",
            DEFAULT_LEAD,
            "With rtf > 0: how many steps ahead of real time M_k (and /clock) are published, "
            "< window; the pipelining slack of the real-time deadline.",
            value_range=LEAD_RANGE,
        )
        self._state = declare_initial_state(self, MASTER_X0, who="Master")
        if not lead_window_admissible(self._lead, self._window):  # the ranges hold, so: lead >= window
            raise ValueError(f"lead = {self._lead} must be < window = {self._window}")
        self._params = PAPER_PARAMS.as_tuple()

        self._state_pub = self.create_publisher(OscillatorState, MASTER_STATE_TOPIC, RING_QOS)
        self._clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS)
        # Serialized both ways, /clock too (colpitts_graph.cdr): the same messages on the wire, without rclpy's
        # conversions.
        self._slave_sub = self.create_subscription(
            OscillatorState, SLAVE_STATE_TOPIC, self.on_slave_state, RING_QOS, raw=True
        )
        self.create_service(Trigger, "~/start", self.on_start)
        self._encode_state = OSCILLATOR_STATE.encoder("master")
        self._publish_state = serialized_publish(self._state_pub)
        self._publish_clock = serialized_publish(self._clock_pub)

        self._next = 0  # next step to publish
        self._slave_step = -1  # last slave step received
        # (published, deadline, step, x, y, z) of each M_k published whose S_{k+1} has not arrived (logged then), and
        # (step, arrival time) of each S_j arrived before M_{j-1} was published: a few steps at most either way.
        self._unfinished: deque[tuple[float, ...]] = deque()
        self._arrivals: deque[tuple[int, float]] = deque()
        self._t0: float | None = None

    def on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Start the run once the ring is connected; a clear refusal otherwise (the caller polls)."""
        if self._t0 is not None:
            response.success, response.message = False, "already running"
            return response
        gap = connection_gap(self, self._state_pub, min_subscribers=self._min_subscribers, subscription=self._slave_sub)
        # /clock too (e.g. a recorder's subscription): volatile, so a /clock not yet matched never gets t_0.
        gap = gap or connection_gap(self, self._clock_pub, min_subscribers=0)
        if gap is not None:
            response.success, response.message = False, f"not connected: {gap}"
            return response
        response.success = True
        response.message = f"started: h = {self._h} s, rtf = {self._rtf}, window = {self._window}, lead = {self._lead}"
        self.get_logger().info(response.message)  # before t0: a log line costs up to a millisecond
        self._t0 = time.perf_counter()
        self._publish_due()
        self._heartbeat.publish()
        return response

    def status(self) -> Status:
        """The heartbeat: the last step published (-1 before the start)."""
        message = "running" if self._t0 is not None else "waiting for ~/start"
        return DiagnosticStatus.OK, message, {"step": self._next - 1}

    def on_slave_state(self, data: bytes) -> None:
        """S_k arrived (serialized): step k - 1 is finished, on this node's clock; the window moves on."""
        arrived = time.perf_counter()
        self._slave_step = OSCILLATOR_STATE.decode_fields(data)[0]
        self._arrivals.append((self._slave_step, arrived))
        self._log_finished()
        self._publish_due()

    def _log_finished(self) -> None:
        """Log each M_k published whose step is finished (S_{k+1} arrived: under a transport delay that may be
        before M_k was published) with that finish time, in order; the last step's state (no S follows it) once the
        step before it is logged."""
        while self._unfinished:
            published, deadline, k, *state = self._unfinished[0]
            if k == self._last:
                finished = math.nan
            else:
                while self._arrivals and self._arrivals[0][0] <= k:  # S_0, which finishes no step
                    self._arrivals.popleft()
                if not self._arrivals or self._arrivals[0][0] != k + 1:
                    return
                finished = self._arrivals.popleft()[1]
            self._unfinished.popleft()
            self._log.append(published, deadline, finished, k, *state)

    def _publish_due(self) -> None:
        """Publish every step that is due (its deadline passed, or at once with rtf = 0) and inside the window."""
        if self._t0 is None:
            return
        limit = self._window_end()
        if self._rtf > 0.0:
            due = int((time.perf_counter() - self._t0) * self._rtf / self._h) + self._lead
            limit = min(limit, due)
        period = self._h / self._rtf if self._rtf > 0.0 else math.nan
        while self._next <= limit:
            k = self._next
            t = k * self._h
            sec, nanosec = stamp(t)
            self._publish_clock(encode_clock(sec, nanosec))
            self._unfinished.append((time.perf_counter(), self._t0 + (k + 1) * period, k, *self._state))
            self._log_finished()
            self._publish_state(self._encode_state(sec, nanosec, k, t, *self._state))
            self._next = k + 1
            if k < self._last:
                self._state = rk4_step(*self._state, 0.0, self._h, self._params)
                check_finite(self, "master state", k + 1, self._state)

    def _window_end(self) -> int:
        """The last step the master may publish now: ``window`` steps past the slave, at most N."""
        return min(self._last, self._slave_step + self._window)

    def next_deadline(self) -> float | None:
        """When the next step is due in real time (perf_counter seconds); None if not paced or not waiting on time."""
        if self._t0 is None or self._rtf == 0.0 or self._next > self._window_end():
            return None
        return self._t0 + (self._next - self._lead) * self._h / self._rtf

    def on_deadline(self) -> None:
        """The spinner's wakeup at a step's deadline."""
        self._publish_due()

    def destroy_node(self) -> None:
        """Log the states whose step never finished (the run was stopped), then close."""
        while self._unfinished:
            published, deadline, k, *state = self._unfinished.popleft()
            self._log.append(published, deadline, math.nan, k, *state)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return spin_nodes([MasterNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
