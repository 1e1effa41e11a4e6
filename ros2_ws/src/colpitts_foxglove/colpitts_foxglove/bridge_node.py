"""The live view's node /colpitts_foxglove: the graph's topics on a Foxglove WebSocket server (foxglove-sdk).

It subscribes to ``VIEWED_TOPICS`` (the states, the control input, the sync error) with raw, best-effort
subscriptions (``VIEWER_QOS``: a ring writer never waits for it or repairs samples to it), and forwards the
serialized CDR bytes as they came, never decoded and re-encoded, to one Foxglove channel per topic: message encoding
``cdr``, schema ``ros2msg`` with the type's full definition (the one the bags hold), so Foxglove's Plot, Raw
Messages and State Transitions panels decode them as they decode a bag. Each topic is decimated on its stamps: the
first message of every 1 / ``forward_rate_hz`` of sim time is forwarded (steps 0, 10, 20, ... at 1 kHz and 100 Hz,
the same steps on every topic), with its stamp as the log time, as in the bags. The loop sleeps
``BATCH_S`` after each wake-up, so that one wake-up takes a batch rather than one message.

Parameters (read-only): ``port`` (0: any free port), ``host`` (the address to bind), ``forward_rate_hz``.
A port that cannot be bound is a bad parameter: one line, exit 2.
"""

from __future__ import annotations

import errno
import socket

import foxglove
from rclpy.node import Node

from colpitts_graph.descriptors import declare_described
from colpitts_graph.node_support import spin_nodes
from colpitts_graph.topics import FOXGLOVE_NODE, VIEWED_TOPICS, VIEWER_QOS
from colpitts_recorder.message_definitions import leading_time_ns, message_class, message_definition

DEFAULT_PORT = 8765
DEFAULT_HOST = "127.0.0.1"
DEFAULT_RATE_HZ = 100.0
# 10 ms: ten samples a topic per wake-up at 1 kHz, well inside VIEWER_DEPTH; a browser sees no difference.
BATCH_S = 0.01


def check_port_free(host: str, port: int) -> None:
    """ValueError, one line, unless a server could bind ``host``:``port`` now: what a launcher checks before it
    starts any process (the bridge, started later, would only fail then)."""
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except socket.gaierror as error:
        raise ValueError(f"--foxglove-host: cannot resolve {host!r}: {error.strerror}") from None
    with socket.socket(family, kind, proto) as probe:
        # As the server binds: a closed server's connections in TIME_WAIT do not hold the port, a listener does.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                raise ValueError(
                    f"--foxglove: port {port} on {host} is in use (another run's live view?); choose another port: "
                    "--foxglove PORT"
                ) from None
            raise ValueError(f"--foxglove: cannot bind {host}:{port}: {error.strerror}") from None


class Forwarder:
    """One topic's Foxglove channel and its decimation: forwards the first message of each period of sim time."""

    def __init__(self, channel: foxglove.Channel, period_ns: int) -> None:
        self.channel, self._period_ns = channel, period_ns
        self._last_period = -1

    def forward(self, data: bytes) -> None:
        stamp = leading_time_ns(data)
        period = stamp // self._period_ns
        if period > self._last_period:
            self._last_period = period
            self.channel.log(data, log_time=stamp)


class FoxgloveBridge(Node):
    """Forwards the graph's viewed topics, decimated, to a Foxglove WebSocket server it runs."""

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
        # The node's own context (not "_context": rclpy's), so that several bridges can live in one process.
        self._foxglove = foxglove.Context()
        period_ns = max(1, round(1e9 / rate_hz))
        self.forwarders: dict[str, Forwarder] = {}
        types = {self.resolve_topic_name(name): type_name for name, type_name in VIEWED_TOPICS.items()}
        # Every channel before the server: a client that connects at once is advertised all of them in one go.
        for topic, type_name in types.items():
            definition = message_definition(type_name)
            schema = foxglove.Schema(name=type_name, encoding=definition.encoding, data=definition.text.encode())
            channel = foxglove.Channel(topic, schema=schema, message_encoding="cdr", context=self._foxglove)
            self.forwarders[topic] = Forwarder(channel, period_ns)
        try:
            self._server = foxglove.start_server(
                name=self.get_fully_qualified_name(), host=host, port=port, context=self._foxglove
            )
        except RuntimeError as error:  # foxglove's FoxgloveError: the port is in use, the host is not this machine's
            raise ValueError(f"cannot serve Foxglove on {host}:{port}: {error}") from None
        self.port = self._server.port
        for topic, type_name in types.items():
            self.create_subscription(
                message_class(type_name), topic, self.forwarders[topic].forward, VIEWER_QOS, raw=True
            )
        self.get_logger().info(
            f"Foxglove WebSocket on ws://{host}:{self.port}: {', '.join(self.forwarders)}, "
            f"{rate_hz:g} messages per second of sim time each"
        )

    def destroy_node(self) -> None:
        """Stop the server before going."""
        self._server.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return spin_nodes([FoxgloveBridge], args, batch_s=BATCH_S)


if __name__ == "__main__":
    raise SystemExit(main())
