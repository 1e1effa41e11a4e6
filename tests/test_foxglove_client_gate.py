"""The live view's client gate (colpitts_foxglove.client_gate) in front of a foxglove-sdk server in this process."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import foxglove
import pytest
from foxglove_client import foxglove_client
from websockets.exceptions import InvalidStatus

from colpitts_foxglove.client_gate import ClientGate, listening_socket

TIMEOUT_S = 30.0
HANDSHAKE_S = 0.5


@pytest.fixture
def gate() -> Iterator[ClientGate]:
    """A gate of one place, in front of a server with no channels, closing a connection left without a
    handshake after HANDSHAKE_S."""
    server = foxglove.start_server(host="127.0.0.1", port=0, context=foxglove.Context())
    gate = ClientGate(
        listening_socket("127.0.0.1", 0), upstream_port=server.port, max_clients=1, log=print, handshake_s=HANDSHAKE_S
    )
    try:
        yield gate
    finally:
        gate.close()
        server.stop()


def _wait_for_clients(gate: ClientGate, count: int) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while gate.clients != count:
        assert time.monotonic() < deadline, f"{gate.clients} clients, not {count}"
        time.sleep(0.01)


def test_a_connection_that_sends_no_handshake_loses_its_place_and_one_that_does_keeps_it(gate):
    with socket.create_connection(("127.0.0.1", gate.port)) as idle:
        _wait_for_clients(gate, 1)
        with pytest.raises(InvalidStatus), foxglove_client(gate.port, topics=(), timeout_s=TIMEOUT_S):
            pass  # the place is taken
        idle.settimeout(TIMEOUT_S)
        assert idle.recv(1) == b""  # closed by the gate, never answered
    _wait_for_clients(gate, 0)
    with foxglove_client(gate.port, topics=(), timeout_s=TIMEOUT_S):
        time.sleep(2 * HANDSHAKE_S)
        assert gate.clients == 1  # past the handshake: no deadline
