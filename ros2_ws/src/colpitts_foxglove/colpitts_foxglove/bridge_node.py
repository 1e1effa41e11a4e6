"""The live view's node /colpitts_foxglove: the graph's topics on a Foxglove WebSocket server (foxglove-sdk).

It subscribes to ``VIEWED_TOPICS`` (the states, the control input, the sync error) with raw, best-effort
subscriptions (``VIEWER_QOS``: a ring writer never waits for it or repairs samples to it), and forwards the
serialized CDR bytes as they came, never decoded and re-encoded, to one Foxglove channel per topic: message encoding
``cdr``, schema ``ros2msg`` with the type's full definition (the one the bags hold), so Foxglove's Plot, Raw
Messages and State Transitions panels decode them as they decode a bag. Each topic is decimated on its stamps: the
first message of every 1 / ``forward_rate_hz`` of sim time is forwarded (steps 0, 10, 20, ... at 1 kHz and 100 Hz,
the same steps on every topic, unless the first of a period was lost on the way: the subscriptions are best-effort
and keep the last ``VIEWER_DEPTH``), with its stamp as the log time, as in the bags. The loop sleeps
``BATCH_S`` after each wake-up, so that one wake-up takes a batch rather than one message.

No message's content can stop the view. A message whose stamp cannot be read (too short, a negative second),
or that is stamped more than ``STAMP_AHEAD_S`` ahead of the run's latest ``/clock`` (0 before the first: every
run starts at t = 0), is not forwarded; it is counted per topic, the first of each kind logged, the counts logged
as the bridge ends. So a foreign message stamped 2^31 - 1 s cannot move the decimation to a period the run never
reaches; and a run whose clock went back (a new run under a bridge that stayed) is followed at once.

At most ``max_clients`` clients are served at once (``ClientGate``: the others get HTTP 503), each with at most
``MESSAGE_BACKLOG`` messages queued for it; a client that does not read loses its oldest ones.

Parameters (read-only): ``port`` (0: any free port), ``host`` (the address to bind), ``forward_rate_hz``,
``max_clients``. A port that cannot be bound is a bad parameter: one line, exit 2.
"""

from __future__ import annotations

import errno
import ipaddress
import socket
from collections import Counter

import foxglove
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from colpitts_foxglove.client_gate import ClientGate, listening_socket
from colpitts_graph.descriptors import declare_described
from colpitts_graph.node_support import spin_nodes
from colpitts_graph.topics import CLOCK_TOPIC, FOXGLOVE_NODE, VIEWED_TOPICS, VIEWER_QOS
from colpitts_recorder.message_definitions import message_class, message_definition, stamp_ns

DEFAULT_PORT = 8765
DEFAULT_HOST = "127.0.0.1"
DEFAULT_RATE_HZ = 100.0
# A browser or two, a few more watching a demo: each client costs the bridge's process a send of every
# forwarded message, on a machine that runs the ring in real time.
DEFAULT_MAX_CLIENTS = 8
MAX_CLIENTS_RANGE = (1, 1000)
# Per client, as foxglove-sdk's default: 2.5 s of the view at 100 Hz, ~200 kB of small messages.
MESSAGE_BACKLOG = 1024
# 10 ms: ten samples a topic per wake-up at 1 kHz, well inside VIEWER_DEPTH; a browser sees no difference.
BATCH_S = 0.01
# How far a stamp may be ahead of the run's latest /clock. The run's own are a step ahead at most (the master
# publishes /clock t_k with M_k, the others follow M_k), but the bridge takes /clock first in a wake-up and the
# topics after it, by which time a fast run has gone on: 1 s of sim time is 100 ms at 10,000 steps/s.
STAMP_AHEAD_S = 1.0
# The latest /clock is all the bridge needs: one sample, however many came since the last take.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def check_port_free(host: str, port: int) -> None:
    """ValueError, one line, unless a server could bind ``host``:``port`` now: what a launcher checks before it
    starts any process (the bridge, started later, would only fail then)."""
    try:
        listening_socket(host, port).close()
    except socket.gaierror as error:
        raise ValueError(f"--foxglove-host: cannot resolve {host!r}: {error.strerror}") from None
    except OSError as error:
        if error.errno == errno.EADDRINUSE:
            raise ValueError(
                f"--foxglove: port {port} on {host} is in use (another run's live view?); choose another port: "
                "--foxglove PORT"
            ) from None
        raise ValueError(f"--foxglove: cannot bind {host}:{port}: {error.strerror}") from None


def is_loopback(host: str) -> bool:
    """Whether every address ``host`` names is this machine's loopback (so the view is not open to the network);
    False for a name that does not resolve (the bind will say why)."""
    try:
        addresses = {info[4][0] for info in socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)}
    except socket.gaierror:
        return False
    return all(ipaddress.ip_address(address.split("%")[0]).is_loopback for address in addresses)


class RunClock:
    """The run's latest ``/clock`` (sim time, ns; 0 before the first), from its serialized messages."""

    def __init__(self) -> None:
        self.ns = 0

    def update(self, data: bytes) -> None:
        if (stamp := stamp_ns(data)) is not None:
            self.ns = stamp


UNREADABLE = "no readable stamp"
AHEAD = "a stamp ahead of the run's clock"


class Forwarder:
    """One topic's Foxglove channel and its decimation: forwards the first message of each period of sim time.

    ``skipped`` counts, by reason (``UNREADABLE``, ``AHEAD``), the messages it did not forward for their stamp;
    the first of each reason is logged.
    """

    def __init__(self, channel: foxglove.Channel, period_ns: int, *, clock: RunClock, logger: RcutilsLogger) -> None:
        self.channel, self._period_ns, self._clock, self._logger = channel, period_ns, clock, logger
        self._last_ns = -1  # the stamp of the message forwarded last
        self.skipped: Counter[str] = Counter()

    def forward(self, data: bytes) -> None:
        stamp = stamp_ns(data)
        limit = self._clock.ns + round(STAMP_AHEAD_S * 1e9)
        if stamp is None or stamp > limit:
            reason = UNREADABLE if stamp is None else AHEAD
            self.skipped[reason] += 1
            if self.skipped[reason] == 1:
                detail = (
                    f"{len(data)} bytes"
                    if stamp is None
                    else f"t = {stamp / 1e9:.9g} s, clock {self._clock.ns / 1e9:.9g} s"
                )
                self._logger.warning(
                    f"{self.channel.topic()}: a message with {reason} ({detail}) is not forwarded; "
                    "such messages are counted, not logged again"
                )
            return
        # A last stamp beyond the limit: the clock went back (a new run), so the decimation starts again.
        if stamp // self._period_ns > self._last_ns // self._period_ns or self._last_ns > limit:
            self._last_ns = stamp
            self.channel.log(data, log_time=stamp)


class FoxgloveBridge(Node):
    """Forwards the graph's viewed topics, decimated, to a Foxglove WebSocket server it runs behind a client gate."""

    def __init__(self) -> None:
        super().__init__(FOXGLOVE_NODE)
        port = declare_described(
            self,
            "port",
            DEFAULT_PORT,
            "TCP port of the Foxglove WebSocket server (0: any free port).",
            value_range=(0, 65535),
        )
        host = declare_described(self, "host", DEFAULT_HOST, "Address the server binds (127.0.0.1: this machine only).")
        rate_hz = declare_described(
            self,
            "forward_rate_hz",
            DEFAULT_RATE_HZ,
            "Messages per second of sim time forwarded per topic.",
            value_range=(1e-3, 1e9),
        )
        max_clients = declare_described(
            self,
            "max_clients",
            DEFAULT_MAX_CLIENTS,
            "Clients served at once; one more is refused (HTTP 503) until one leaves.",
            value_range=MAX_CLIENTS_RANGE,
        )
        try:
            listener = listening_socket(host, port)
        except OSError as error:  # the port is in use, the host is not this machine's or does not resolve
            raise ValueError(f"cannot serve Foxglove on {host}:{port}: {error.strerror}") from None
        # The node's own context (not "_context": rclpy's), so that several bridges can live in one process.
        self._foxglove = foxglove.Context()
        self.clock = RunClock()
        period_ns = max(1, round(1e9 / rate_hz))
        self.forwarders: dict[str, Forwarder] = {}
        types = {self.resolve_topic_name(name): type_name for name, type_name in VIEWED_TOPICS.items()}
        # Every channel before the server: a client that connects at once is advertised all of them in one go.
        for topic, type_name in types.items():
            definition = message_definition(type_name)
            schema = foxglove.Schema(name=type_name, encoding=definition.encoding, data=definition.text.encode())
            channel = foxglove.Channel(topic, schema=schema, message_encoding="cdr", context=self._foxglove)
            self.forwarders[topic] = Forwarder(channel, period_ns, clock=self.clock, logger=self.get_logger())
        try:
            # Reached through the gate only (a loopback port of its own).
            self._server = foxglove.start_server(
                name=self.get_fully_qualified_name(),
                host="127.0.0.1",
                port=0,
                context=self._foxglove,
                message_backlog_size=MESSAGE_BACKLOG,
            )
        except RuntimeError as error:  # foxglove's FoxgloveError
            listener.close()
            raise ValueError(f"cannot serve Foxglove on {host}:{port}: {error}") from None
        self._gate = ClientGate(
            listener, upstream_port=self._server.port, max_clients=max_clients, log=self.get_logger().info
        )
        self.port = self._gate.port
        # The clock first: the spinner takes the subscriptions in this order, so a wake-up's stamps meet the
        # clock of that wake-up.
        self.create_subscription(Clock, CLOCK_TOPIC, self.clock.update, CLOCK_QOS, raw=True)
        for topic, type_name in types.items():
            self.create_subscription(
                message_class(type_name), topic, self.forwarders[topic].forward, VIEWER_QOS, raw=True
            )
        exposure = "this machine only" if is_loopback(host) else "OPEN TO THE NETWORK"
        self.get_logger().info(
            f"Foxglove WebSocket on ws://{host}:{self.port} ({exposure}, at most {max_clients} clients): "
            f"{', '.join(self.forwarders)}, {rate_hz:g} messages per second of sim time each"
        )

    @property
    def viewers(self) -> int:
        """WebSocket clients connected now (``clients`` is rclpy's: the node's service clients)."""
        return self._gate.clients

    @property
    def refused_viewers(self) -> int:
        """WebSocket clients refused so far, for being one too many."""
        return self._gate.refused

    def destroy_node(self) -> None:
        """Close the gate and stop the server before going; say what was not forwarded for its stamp."""
        self._gate.close()
        self._server.stop()
        for topic, forwarder in self.forwarders.items():
            for reason, count in forwarder.skipped.items():
                self.get_logger().warning(f"{topic}: {count} messages with {reason} were not forwarded")
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return spin_nodes([FoxgloveBridge], args, batch_s=BATCH_S)


if __name__ == "__main__":
    raise SystemExit(main())
