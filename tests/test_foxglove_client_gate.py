"""The live view's client gate (colpitts_foxglove.client_gate) in front of a foxglove-sdk server in this process."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable, Iterator

import foxglove
import pytest
from foxglove_client import foxglove_client, subscribe
from websockets.exceptions import InvalidStatus

from colpitts_foxglove.client_gate import ClientGate, listening_socket

TIMEOUT_S = 30.0
DEADLINE_S = 0.5  # the gate's handshake and stall deadlines here


@pytest.fixture
def gate() -> Iterator[tuple[ClientGate, foxglove.Channel, list[str]]]:
    """A gate of one place, with DEADLINE_S for a handshake and for a client that reads nothing, in front of a
    server with one channel; what the gate logged."""
    context = foxglove.Context()
    schema = foxglove.Schema(name="std_msgs/msg/Empty", encoding="ros2msg", data=b"")
    channel = foxglove.Channel("/topic", schema=schema, message_encoding="cdr", context=context)
    server = foxglove.start_server(host="127.0.0.1", port=0, context=context)
    logged: list[str] = []
    gate = ClientGate(
        listening_socket("127.0.0.1", 0),
        upstream_port=server.port,
        max_clients=1,
        log=logged.append,
        handshake_s=DEADLINE_S,
        stall_s=DEADLINE_S,
    )
    try:
        yield gate, channel, logged
    finally:
        gate.close()
        server.stop()


def _wait_for(condition: Callable[[], bool], what: str, *, then: Callable[[], None] = lambda: None) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        then()
        time.sleep(0.01)


def test_a_connection_that_sends_no_handshake_loses_its_place_and_one_that_does_keeps_it(gate):
    gate, _, _ = gate
    with socket.create_connection(("127.0.0.1", gate.port)) as idle:
        _wait_for(lambda: gate.clients == 1, "the idle connection's admission")
        with pytest.raises(InvalidStatus), foxglove_client(gate.port, topics=(), timeout_s=TIMEOUT_S):
            pass  # the place is taken
        idle.settimeout(TIMEOUT_S)
        assert idle.recv(1) == b""  # closed by the gate, never answered
    _wait_for(lambda: gate.clients == 0, "the idle connection to go")
    with foxglove_client(gate.port, topics=(), timeout_s=TIMEOUT_S):
        time.sleep(2 * DEADLINE_S)
        assert gate.clients == 1  # past the handshake: no deadline while nothing waits for it


def test_a_client_that_reads_nothing_while_messages_wait_is_disconnected(gate):
    gate, channel, logged = gate
    payload = bytes(8192)
    with foxglove_client(gate.port, topics=["/topic"], timeout_s=TIMEOUT_S) as (client, channels):
        subscribe(client, channels)  # and never reads
        _wait_for(channel.has_sinks, "the subscription")
        log_times = iter(range(10**9))

        def send() -> None:  # 512 kB a look: its sockets and the server's queue for it fill within a second
            for _ in range(64):
                channel.log(payload, log_time=next(log_times))

        _wait_for(lambda: gate.clients == 0, "the gate to drop it", then=send)
    assert any(f"disconnected: it read nothing for {DEADLINE_S:g} s" in line for line in logged), logged
