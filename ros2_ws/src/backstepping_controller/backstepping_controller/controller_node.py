"""The backstepping controller node /backstepping_controller.

It pairs M_k and S_k by step index (the master runs ahead, so master states
wait in a buffer), computes U_k with the core's control law and the current
gains (0 while disabled) and publishes it on /controller/u, and the error
e_k = M_k - S_k on sync_error (while it has subscribers). Enabling (service
``~/enable``, std_srvs/SetBool) and gain changes (parameters k1, k2, k3,
validated together by the core's ``check_gains``) take effect from the next
step the controller computes; both run on the executor thread between steps,
so "next step" is exact.

A run that must switch on at one exact step k_on sets the ``enable_step``
parameter to k_on: an enable request made before k_on then takes effect at
k_on, and the controller does not compute U_{k_on} until a request has come,
so the step is exact however late the caller is. Each U_k goes to the publish
log with the gains it was computed with; the heartbeat reports the next step,
whether the controller is enabled, |e_k| and whether it waits at k_on.

Networked loop (``colpitts_core.conditions``, read-only parameters set at
start): with a transport delay of d = ``delay_steps``, the states measured at
step j give the input of step j + d, U_{j+d} = law(M~_j, S~_j) once j >= k_on
(U_0 .. U_{d-1} are 0), so the slave may run up to d steps ahead of the
controller's measurements: the ring pipelines. With ``noise_std`` > 0 the law
sees M_j, S_j plus the core's seeded measurement noise of step j. "Steps" of
enabling and of the heartbeat are measurement steps j.

The law (read-only parameter ``law``: ``paper``, the default, or ``adaptive``; docs/adaptive-law.md): under the
adaptive law the controller runs the core's ``AdaptiveLoop``, as ``simulate`` does, so that the estimates are
part of the loop's state, updated once per active step from the input applied over the slave's last step, and
publishes the estimates each U_k was computed with on controller/estimates (one message per U_k, while the topic
has subscribers). Its identifier gain ``adaptation_gain`` is live, validated by the core's ``Law`` as the gains
are by ``check_gains`` (under the paper's law it must stay 0). While the controller is off the estimates hold.
"""

from __future__ import annotations

import math
import time
from collections import deque

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from std_srvs.srv import SetBool

from colpitts_core.adaptive import DEFAULT_ADAPTATION_GAIN, LAWS, AdaptiveLoop, InvalidLawError, Law
from colpitts_core.conditions import NOISE_BLOCK, Conditions, measurement_noise
from colpitts_core.control import control_input
from colpitts_core.gains import PAPER_GAINS, InvalidGainsError, check_gains, gain_ranges
from colpitts_core.model import PAPER_PARAMS
from colpitts_graph.cdr import CONTROL_INPUT, OSCILLATOR_STATE, PARAMETER_ESTIMATES, SYNC_ERROR
from colpitts_graph.descriptors import declare_described
from colpitts_graph.heartbeat import Status
from colpitts_graph.node_support import (
    check_finite,
    connection_gap,
    declare_min_subscribers,
    serialized_publish,
    spin_nodes,
    stamp,
    steady_timer,
)
from colpitts_graph.publish_log import CONTROL_RECORD
from colpitts_graph.ring_node import RingNode
from colpitts_graph.topics import (
    CONTROL_TOPIC,
    CONTROLLER_NODE,
    ESTIMATES_TOPIC,
    MASTER_NODE,
    MASTER_STATE_TOPIC,
    RING_DEPTH,
    RING_QOS,
    SLAVE_NODE,
    SLAVE_STATE_TOPIC,
    SYNC_ERROR_TOPIC,
)
from colpitts_msgs.msg import ControlInput, OscillatorState, ParameterEstimates, SyncError

# An upper end for k3's and the adaptation gain's advertised ranges: FloatingPointRange needs one; the law itself
# only needs k3 >= 0 and gamma >= 0.
K3_MAX = 1e6
ADAPTATION_GAIN_MAX = 1e6
CONNECT_POLL_S = 0.005
# How often the controller looks whether sync_error has subscribers: publishing it costs 8 us a step with nobody
# listening (most of it rclpy's message conversion), 8 % of a step as fast as possible; looking costs 1 us.
LISTENER_CHECK_PERIOD_S = 0.1

_DESCRIPTIONS = {
    "k1": f"Backstepping gain k1 (section 3), 0 <= k1 < b = {PAPER_PARAMS.b}; applied from the next step.",
    "k2": "Backstepping gain k2; the law requires k2 = 0 (section 3, step 3).",
    "k3": "Backstepping gain k3 >= 0 on w3 = e1 (section 3); applied from the next step.",
}
_RANGES = gain_ranges(b=PAPER_PARAMS.b, k3_max=K3_MAX)
GAINS = ("k1", "k2", "k3")


def enable_response(*, enable: bool, enabled_from: int | None, next_step: int, dt: float) -> tuple[int | None, str]:
    """(enabled_from after the request, message) of an enable/disable request at the moment ``next_step`` is the
    next step computed, the controller being enabled from step ``enabled_from`` (None: disabled). Every request
    succeeds.

    Asking for the state the controller already has succeeds and changes nothing, as ROS services that set a
    state usually answer (a script that enables twice is not failing); the message says so, and since when: after
    an earlier request (someone's before the launcher's) the step it took effect at is that request's.
    """
    verb = "enabled" if enable else "disabled"
    if enable == (enabled_from is not None):
        since = (
            f"enabled from step {enabled_from}, t = {enabled_from * dt:.6f} s" if enable else f"next step {next_step}"
        )
        return enabled_from, f"already {verb}; nothing changed ({since})"
    return (next_step if enable else None), f"{verb} from step {next_step} (t = {next_step * dt:.6f} s)"


class ControllerNode(RingNode):
    """U_k = control_input(M_k, S_k; k1, k3) when enabled, else 0, published on /controller/u."""

    def __init__(self) -> None:
        super().__init__(
            CONTROLLER_NODE,
            CONTROL_RECORD,
            output_topic=CONTROL_TOPIC,
            inputs={MASTER_STATE_TOPIC: MASTER_NODE, SLAVE_STATE_TOPIC: SLAVE_NODE},
        )
        for name in ("k1", "k2", "k3"):
            declare_described(
                self, name, getattr(PAPER_GAINS, name), _DESCRIPTIONS[name], value_range=_RANGES[name], read_only=False
            )
        self._enable_step = declare_described(
            self,
            "enable_step",
            -1,
            "The run's switch-on step k_on: an enable request made before it takes effect at it, "
            "and U_{k_on} waits for a request to come; -1: requests take effect from the next step.",
            value_range=(-1, 2**40),
        )
        self._conditions = self._declare_conditions()
        self._delay = self._conditions.delay_steps
        self._law = self._declare_law()
        self._noise_block, self._noise_rows = -1, []  # the block of measurement noise in use, as builtin floats
        self._sync_min_subscribers = declare_min_subscribers(
            self, SYNC_ERROR_TOPIC, name="sync_error_min_subscribers", default=0
        )
        self._estimates_min_subscribers = declare_min_subscribers(
            self, ESTIMATES_TOPIC, name="estimates_min_subscribers", default=0
        )
        self._connected = False  # until /controller/u has its subscribers matched
        # While U_0 waits for those matches: when to check again (perf_counter s; None = not waiting). A fixed
        # time, not "now + poll": the spinner calls on_deadline only once the time it was given has passed.
        self._retry_at: float | None = None
        self._b = PAPER_PARAMS.b
        self._params = PAPER_PARAMS.as_tuple()
        try:
            self._gains = check_gains(*(self.get_parameter(n).value for n in GAINS), b=self._b)
        except InvalidGainsError as error:
            raise ValueError(f"invalid initial gains: {error}") from None
        # The adaptive law's state (None under the paper's law) and the inputs U_{j-1} .. U_{j+d-1} published
        # before U_{j+d}: the oldest is the one applied over the slave's last step, from which it learns.
        self._adaptive = (
            AdaptiveLoop(self._law, k1=self._gains[0], k3=self._gains[2], params=self._params, h=self._h)
            if self._law.is_adaptive
            else None
        )
        self._inputs: deque[float] = deque(maxlen=self._delay + 1)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)

        self._enabled_from: int | None = None  # the step from which U is the law's; None: disabled
        self._requested = False  # whether ~/enable was called (the switch-on step waits for it)
        self._next_step = 0  # the next measurement step j (the input computed from it is U_{j+d})
        self._error_norm = math.nan  # |M_j - S_j| of the last step measured
        self._masters: dict[int, tuple[float, float, float]] = {}
        self._slaves: dict[int, tuple[float, float, float]] = {}  # S_j .. S_{j+d}: the slave runs up to d ahead
        self._pub = self.create_publisher(ControlInput, CONTROL_TOPIC, RING_QOS)
        self._sync_pub = self.create_publisher(SyncError, SYNC_ERROR_TOPIC, RING_QOS)
        self._sync_listened = False  # whether sync_error has subscribers (looked at every LISTENER_CHECK_PERIOD_S)
        # Made under either law, so that the graph's endpoints are the same; it publishes under the adaptive law.
        self._estimates_pub = self.create_publisher(ParameterEstimates, ESTIMATES_TOPIC, RING_QOS)
        self._estimates_listened = False
        steady_timer(self, LISTENER_CHECK_PERIOD_S, self._look_for_listeners)
        # Serialized both ways (colpitts_graph.cdr): the same messages on the wire, without rclpy's conversions.
        self.create_subscription(OscillatorState, MASTER_STATE_TOPIC, self.on_master_state, RING_QOS, raw=True)
        self.create_subscription(OscillatorState, SLAVE_STATE_TOPIC, self.on_slave_state, RING_QOS, raw=True)
        self.create_service(SetBool, "~/enable", self.on_enable)
        self._encode_control = CONTROL_INPUT.encoder("controller")
        self._encode_sync_error = SYNC_ERROR.encoder("controller")
        self._encode_estimates = PARAMETER_ESTIMATES.encoder("controller")
        self._publish_control = serialized_publish(self._pub)
        self._publish_sync = serialized_publish(self._sync_pub)
        self._publish_estimates = serialized_publish(self._estimates_pub)

    def _declare_conditions(self) -> Conditions:
        """Declare ``delay_steps``, ``noise_std`` and ``noise_seed`` (read-only: the run's replay needs them fixed)
        and return them as validated core ``Conditions``."""
        return Conditions(
            delay_steps=declare_described(
                self,
                "delay_steps",
                0,
                "Transport delay d in steps: U_{j+d} is computed from the states measured at j.",
                value_range=(0, RING_DEPTH // 2),
            ),
            noise_std=declare_described(
                self,
                "noise_std",
                0.0,
                "Standard deviation of the noise on each measured state component (0: none).",
                value_range=(0.0, 1e6),
            ),
            noise_seed=declare_described(
                self,
                "noise_seed",
                0,
                "Seed of the measurement noise (colpitts_core.conditions.measurement_noise).",
                value_range=(0, 2**62),
            ),
        )

    def _declare_law(self) -> Law:
        """Declare ``law`` (read-only) and ``adaptation_gain`` (live; by default 0 under the paper's law, which adapts
        nothing, ``DEFAULT_ADAPTATION_GAIN`` under the adaptive law) and return them as a validated core ``Law``."""
        name = declare_described(
            self,
            "law",
            "paper",
            f"The control law, one of {', '.join(LAWS)}: the paper's (section 3, step 3) or the adaptive one "
            "(docs/adaptive-law.md), whose estimates go to controller/estimates.",
        )
        gain = declare_described(
            self,
            "adaptation_gain",
            DEFAULT_ADAPTATION_GAIN if name == "adaptive" else 0.0,
            "The adaptive law's identifier gain gamma >= 0 (0 under the paper's law); applied from the next step.",
            value_range=(0.0, ADAPTATION_GAIN_MAX),
            read_only=False,
        )
        try:
            return Law(name=name, adaptation_gain=gain)
        except InvalidLawError as error:
            raise ValueError(f"invalid law: {error}") from None

    def on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Accept a set of gains only if, together with the unchanged ones, they are admissible, and an adaptation
        gain only if the law takes it."""
        gains = dict(zip(GAINS, self._gains))
        for parameter in parameters:
            if parameter.name in gains:
                gains[parameter.name] = parameter.value
        try:
            check_gains(gains["k1"], gains["k2"], gains["k3"], b=self._b)
        except InvalidGainsError as error:
            self.get_logger().warning(f"rejected gains: {error}; keeping k1, k2, k3 = {self._gains}")
            return SetParametersResult(successful=False, reason=str(error))
        for parameter in parameters:
            if parameter.name == "adaptation_gain":
                try:
                    Law(name=self._law.name, adaptation_gain=parameter.value)
                except InvalidLawError as error:
                    self.get_logger().warning(f"rejected {error}; keeping {self._law.adaptation_gain}")
                    return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def on_parameters_set(self, parameters: list[Parameter]) -> None:
        """The gains (or the adaptation gain) were accepted: use them from the next step on."""
        if any(p.name in GAINS for p in parameters):
            self._gains = check_gains(*(self.get_parameter(n).value for n in GAINS), b=self._b)
            if self._adaptive is not None:
                self._adaptive.set_gains(self._gains[0], self._gains[2])
            self.get_logger().info(f"gains k1, k2, k3 = {self._gains} from step {self._next_step}")
        if any(p.name == "adaptation_gain" for p in parameters):
            self._law = Law(name=self._law.name, adaptation_gain=self.get_parameter("adaptation_gain").value)
            if self._adaptive is not None:
                self._adaptive.law = self._law
            self.get_logger().info(f"adaptation gain {self._law.adaptation_gain:g} from step {self._next_step}")

    def on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        """Enable (data = true) or disable the controller from the next step it computes (enabling: from
        ``enable_step`` if that is later)."""
        effective = max(self._next_step, self._enable_step) if request.data else self._next_step
        self._enabled_from, response.message = enable_response(
            enable=request.data, enabled_from=self._enabled_from, next_step=effective, dt=self._h
        )
        response.success = True
        self.get_logger().info(response.message)
        waiting = self._waiting_for_request()
        self._requested = True
        if waiting:
            self._compute()
        return response

    def _waiting_for_request(self) -> bool:
        return self._next_step == self._enable_step and not self._requested

    def _enabled_at(self, step: int) -> bool:
        return self._enabled_from is not None and step >= self._enabled_from

    def status(self) -> Status:
        """The heartbeat: the next step, enabled or not, |e| of the last step, waiting for ~/enable or not."""
        values = {
            "step": self._next_step,
            "enabled": self._enabled_at(self._next_step),
            "error_norm": self._error_norm,
            "waiting_for_enable": self._waiting_for_request(),
        }
        if self._waiting_for_request():
            return DiagnosticStatus.WARN, f"waiting for ~/enable at step {self._next_step}", values
        return DiagnosticStatus.OK, "running", values

    def on_master_state(self, data: bytes) -> None:
        # The master runs at most a window (< RING_DEPTH) ahead: anything further is not this ring's, and is
        # not kept, so that a flood of such steps cannot grow the buffer.
        step, _, x, y, z = OSCILLATOR_STATE.decode_fields(data)
        if self._next_step <= step < self._next_step + RING_DEPTH:
            self._masters[step] = (x, y, z)
            self._compute()

    def on_slave_state(self, data: bytes) -> None:
        step, _, x, y, z = OSCILLATOR_STATE.decode_fields(data)
        if self._next_step <= step <= self._next_step + self._delay:
            self._slaves[step] = (x, y, z)
            self._compute()

    def next_deadline(self) -> float | None:
        """While the first U waits for its subscribers to match: when to check again (the spinner calls on_deadline).

        Nothing else would wake the node: once M_0..M_window and S_0 are here, no message comes until U_0 goes.
        """
        return self._retry_at

    def on_deadline(self) -> None:
        self._retry_at = None
        self._compute()

    def _compute(self) -> None:
        """Publish U_{j+d} for each next step j whose M_j and S_j are both here (with U_0 .. U_{d-1} = 0 first)."""
        while self._next_step in self._masters and self._next_step in self._slaves:
            j = self._next_step
            if self._waiting_for_request():
                self._heartbeat.publish()  # at once: the caller may be waiting to hear that the ring is here
                return
            if not self._connected:
                gap = (
                    connection_gap(self, self._pub, min_subscribers=self._min_subscribers)
                    or connection_gap(self, self._sync_pub, min_subscribers=self._sync_min_subscribers)
                    or (
                        connection_gap(self, self._estimates_pub, min_subscribers=self._estimates_min_subscribers)
                        if self._adaptive is not None
                        else None
                    )
                )
                if gap is not None:
                    self._retry_at = time.perf_counter() + CONNECT_POLL_S  # retried from on_deadline
                    return
                self._connected = True
                self._look_for_listeners()
                for k in range(self._delay):  # nothing measured arrives before step d
                    self._publish(k, 0.0, False, measured=-1)
            xm, ym, zm = self._masters.pop(j)
            xs, ys, zs = self._slaves.pop(j)
            check_finite(self, "master state", j, (xm, ym, zm), received=(MASTER_STATE_TOPIC, MASTER_NODE))
            check_finite(self, "slave state", j, (xs, ys, zs), received=(SLAVE_STATE_TOPIC, SLAVE_NODE))
            e1, e2, e3 = xm - xs, ym - ys, zm - zs
            self._error_norm = math.hypot(e1, e2, e3)
            enabled = self._enabled_at(j)
            u = 0.0
            if enabled:
                if self._conditions.noise_std > 0.0:
                    wxm, wym, wzm, wxs, wys, wzs = self._noise(j)
                    xm, ym, zm, xs, ys, zs = xm + wxm, ym + wym, zm + wzm, xs + wxs, ys + wys, zs + wzs
                if self._adaptive is not None:
                    # The input applied over the slave's step j - 1 -> j: U_{j-1}, the oldest of those published.
                    u = self._adaptive.input(xm, ym, zm, xs, ys, zs, self._inputs[0] if j > 0 else 0.0)
                else:
                    k1, _, k3 = self._gains
                    u = control_input(xm, ym, zm, xs, ys, zs, k1, k3, self._params)
                check_finite(self, "control input", j, (u,))
            elif self._adaptive is not None:
                self._adaptive.pause()
            self._next_step = j + 1
            self._publish(j + self._delay, u, enabled, measured=j)
            if self._sync_listened:  # after U: the slave is not kept waiting for it
                self._publish_sync_error(j, e1, e2, e3)

    def _noise(self, j: int) -> list[float]:
        """The measurement noise of step j (the core's, drawn a block at a time)."""
        block, row = divmod(j, NOISE_BLOCK)
        if block != self._noise_block:
            std, seed = self._conditions.noise_std, self._conditions.noise_seed
            noise = measurement_noise(seed=seed, std=std, first_step=block * NOISE_BLOCK, n_steps=NOISE_BLOCK)
            self._noise_block, self._noise_rows = block, noise.tolist()
        return self._noise_rows[row]

    def _publish(self, k: int, u: float, enabled: bool, *, measured: int) -> None:
        """Publish U_k (computed from the states measured at step ``measured``; -1: none) with the gains."""
        k1, k2, k3 = self._gains
        t = k * self._h
        # Logged before publishing: a run counts as complete once its messages were received.
        self._log.append(time.perf_counter(), k, measured, u, enabled, k1, k2, k3)
        self._publish_control(self._encode_control(*stamp(t), k, t, u, enabled, k1, k2, k3))
        if self._adaptive is not None:
            self._inputs.append(u)
            if self._estimates_listened:
                a_hat, b_hat, c_hat, d_hat = self._adaptive.estimates
                gamma = self._adaptive.law.adaptation_gain
                self._publish_estimates(self._encode_estimates(*stamp(t), k, t, a_hat, b_hat, c_hat, d_hat, gamma))

    def _publish_sync_error(self, j: int, e1: float, e2: float, e3: float) -> None:
        t = j * self._h
        self._publish_sync(self._encode_sync_error(*stamp(t), j, t, e1, e2, e3, self._error_norm))

    def _look_for_listeners(self) -> None:
        self._sync_listened = self._sync_pub.get_subscription_count() > 0
        self._estimates_listened = self._estimates_pub.get_subscription_count() > 0


def main(args: list[str] | None = None) -> int:
    return spin_nodes([ControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
