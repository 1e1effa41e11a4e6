"""A minimal Foxglove WebSocket protocol client for the tests: advertised channels, subscribe, decoded messages."""

from __future__ import annotations

import contextlib
import json
import struct
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from rclpy.serialization import deserialize_message
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from colpitts_recorder.message_definitions import message_class

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # binary opcode: u8 opcode, u32 subscription id, u64 log time (ns), payload


@dataclass(frozen=True)
class Received:
    topic: str
    log_time_ns: int
    message: object


@contextlib.contextmanager
def foxglove_client(
    port: int, *, topics: Iterable[str], timeout_s: float
) -> Iterator[tuple[ClientConnection, dict[int, dict]]]:
    """A client of ``ws://127.0.0.1:port`` (waiting until the server is up) and the channels it advertised
    (id -> channel as the server describes it), once ``topics`` are all among them: a server may advertise its
    channels over several messages. A server that answers but refuses raises websockets' ``InvalidStatus``."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            # No keepalive pings: a client that stops reading (max_queue frames unread) would time itself out; and
            # such a client's close waits for a closing handshake it cannot read: 1 s, not 10.
            client = connect(
                f"ws://127.0.0.1:{port}",
                subprotocols=[SUBPROTOCOL],
                open_timeout=timeout_s,
                ping_interval=None,
                close_timeout=1.0,
            )
            break
        except OSError:  # nothing listens yet (each try is one connection: no probe that takes a client's place)
            assert time.monotonic() < deadline, f"no Foxglove server on port {port}"
            time.sleep(0.1)
    with client:
        channels: dict[int, dict] = {}
        while not set(topics) <= {channel["topic"] for channel in channels.values()}:
            message = json.loads(client.recv(timeout=timeout_s))
            if message["op"] == "advertise":
                channels |= {channel["id"]: channel for channel in message["channels"]}
        yield client, channels


def subscribe(client: ClientConnection, channels: dict[int, dict]) -> None:
    """Subscribe to every channel, subscription id = channel id."""
    subscriptions = [{"id": channel_id, "channelId": channel_id} for channel_id in channels]
    client.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))


def decode(frame: str | bytes, channels: dict[int, dict]) -> Received | None:
    """A message-data frame decoded with rclpy by its channel's schema name; None for any other frame."""
    if not (isinstance(frame, bytes) and frame[0] == MESSAGE_DATA):
        return None
    subscription, log_time = struct.unpack_from("<IQ", frame, 1)
    channel = channels[subscription]
    return Received(channel["topic"], log_time, deserialize_message(frame[13:], message_class(channel["schemaName"])))


def receive(client: ClientConnection, channels: dict[int, dict], *, quiet_s: float) -> list[Received]:
    """Every message until none came for ``quiet_s`` (or the server went), decoded with rclpy by its schema name."""
    received = []
    while True:
        try:
            frame = client.recv(timeout=quiet_s)
        except (TimeoutError, ConnectionClosed):
            return received
        if (message := decode(frame, channels)) is not None:
            received.append(message)
