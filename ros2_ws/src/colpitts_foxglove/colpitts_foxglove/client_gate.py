"""The live view's door: at most ``max_clients`` connections at once, the others refused with an HTTP 503.

foxglove-sdk's WebSocket server (0.30) has no client limit and no hook on a connection (its listener hears of
a client only when it subscribes), so the bridge serves it on a loopback port of its own and ``ClientGate``
listens on the address users connect to. An admitted connection is relayed to the server byte for byte, in both
directions, by two threads of its own that block in ``recv`` and ``poll`` (the GIL is free meanwhile): a client
that stops reading blocks only its own relay, the server's queue for that client fills and drops its oldest
messages (``message_backlog_size``), and nothing else waits. The server gives each client its own queue and send
task: with a silent client's sockets full, a reader's stayed empty, the server's workers idle, and each message
logged reached the reader at once (issue 17, measured behind this gate under load; the reader that seemed held
up there had subscribed after the first messages were logged, and its test waited for a count it could not
reach). A connection beyond the limit gets
``503 Service Unavailable`` naming the limit, after its request is read (so that closing sends no reset over
the answer), and is closed; it never reaches the server. An admitted connection whose handshake the server has
not answered within ``HANDSHAKE_S`` is closed, so that idle connections cannot hold every place, and so is one
that took nothing for ``STALL_S`` while messages waited for it, counted from the last byte it took.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
import time
from collections.abc import Callable

RELAY_CHUNK = 65536
# The kernel's buffers of a relay (the server's side in, the client's side out), fixed rather than grown up to
# megabytes: what a client that does not read leaves queued between the server and itself. 60 kB/s go to a
# client at the default rate.
SOCKET_BUFFER = 65536
# A refused client's request is read for at most this long (and this much) before the answer; a client that
# sends nothing holds a refusal thread no longer, and at most MAX_REFUSING of them run at once.
REFUSAL_READ_S = 1.0
REFUSAL_READ_BYTES = 16384
MAX_REFUSING = 16
# A flood of refused connections is logged as one line per this many seconds at most.
REFUSAL_LOG_PERIOD_S = 10.0
# An admitted connection whose WebSocket handshake the server has not answered by then (the client sent no
# complete request) is closed: the server itself waits for ever, and idle connections would hold every place.
HANDSHAKE_S = 10.0
# A client that has taken nothing for this long (since the last byte it took) while the view waited to be sent to
# it (its socket full) is disconnected: it has stopped reading, and would go on costing the server a send attempt
# per message and a place. A browser, even in a background tab, reads what comes.
STALL_S = 10.0


def listening_socket(host: str, port: int) -> socket.socket:
    """A TCP socket listening on ``host``:``port`` (0: any free port), as a server binds it; OSError if it cannot."""
    family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    listener = socket.socket(family, kind, proto)
    try:
        # A closed server's connections in TIME_WAIT do not hold the port, a listener does.
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind(address)
        listener.listen(128)
    except OSError:
        listener.close()
        raise
    return listener


def refusal_response(max_clients: int) -> bytes:
    """The HTTP answer to a connection beyond the limit."""
    body = (
        f"colpitts_foxglove: {max_clients} clients are connected, the most this live view serves at once "
        "(parameter max_clients, --foxglove-max-clients); try again when one has left\n"
    ).encode()
    head = (
        "HTTP/1.1 503 Service Unavailable\r\nContent-Type: text/plain; charset=utf-8\r\n"
        f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n"
    )
    return head.encode() + body


def _end(*sockets: socket.socket) -> None:
    """Shut both directions of each socket down (wakes a thread blocked on it), ignoring one already gone."""
    for sock in sockets:
        with contextlib.suppress(OSError):
            sock.shutdown(socket.SHUT_RDWR)


def _send_within(sink: socket.socket, data: memoryview, stall_s: float) -> bool:
    """Send all of ``data`` to ``sink``; False once ``sink`` has taken nothing for ``stall_s`` (its reader has
    stopped), counted from the last byte it took.

    Each send is non-blocking (``MSG_DONTWAIT``: the socket itself stays blocking for the relay that reads from it)
    and a full socket is waited for with ``poll`` until that deadline. (A kernel send timeout, ``SO_SNDTIMEO``,
    counts per call: a call that sent a little when it timed out returned the count, and the next call waited the
    whole timeout again, so a client cut off 20.3-20.6 s after the last byte it took, not 10.)
    """
    writable = select.poll()
    writable.register(sink, select.POLLOUT)
    taken_at = time.monotonic()
    while data:
        try:
            sent = sink.send(data, socket.MSG_DONTWAIT)
        except BlockingIOError:
            wait_s = taken_at + stall_s - time.monotonic()
            if wait_s <= 0:
                return False
            writable.poll(math.ceil(wait_s * 1000))
            continue
        data = data[sent:]
        taken_at = time.monotonic()
    return True


def _relay(
    source: socket.socket, sink: socket.socket, *, stall_s: float | None = None, timed_first: bool = False
) -> bool:
    """Copy what ``source`` sends to ``sink`` until either side ends; then end both (the other relay with them).
    Whether it ended because ``sink`` took nothing for ``stall_s`` (None: no limit) while bytes waited for it.

    ``timed_first``: ``source`` has a timeout for its first bytes (set before the relays started: a socket that
    turns non-blocking under a thread blocked on it fails that thread), lifted once they came.
    """
    buffer = bytearray(RELAY_CHUNK)
    view = memoryview(buffer)
    try:
        count = source.recv_into(buffer)
        if timed_first:
            source.settimeout(None)
        while count:
            if stall_s is None:
                sink.sendall(view[:count])
            elif not _send_within(sink, view[:count], stall_s):
                return True
            count = source.recv_into(buffer)
    except OSError:  # TimeoutError (no handshake) among them
        pass
    finally:
        _end(source, sink)
    return False


class ClientGate:
    """Accepts connections on ``listener`` for the server on ``127.0.0.1:upstream_port``, ``max_clients`` at once.

    ``log(text)`` hears of each admitted and each departed client, and of refusals (the first, then at most
    one line per ``REFUSAL_LOG_PERIOD_S`` with their count). A connection whose handshake the server has not
    answered within ``handshake_s`` is closed. ``close()`` stops accepting and ends every connection.
    """

    def __init__(
        self,
        listener: socket.socket,
        *,
        upstream_port: int,
        max_clients: int,
        log: Callable[[str], None],
        handshake_s: float = HANDSHAKE_S,
        stall_s: float = STALL_S,
    ) -> None:
        self._listener, self._upstream_port, self.max_clients = listener, upstream_port, max_clients
        self._log, self._handshake_s, self._stall_s = log, handshake_s, stall_s
        self._lock = threading.Lock()
        self._connections: set[socket.socket] = set()
        self._refusing = threading.BoundedSemaphore(MAX_REFUSING)
        self._refusal = refusal_response(max_clients)
        self.refused = 0
        self._refusal_logged_at: float | None = None
        self._closed = False
        self._acceptor = threading.Thread(target=self._accept, name="foxglove-gate", daemon=True)
        self._acceptor.start()

    @property
    def port(self) -> int:
        return self._listener.getsockname()[1]

    @property
    def clients(self) -> int:
        """Connections admitted and still open."""
        with self._lock:
            return len(self._connections)

    def close(self) -> None:
        """Stop accepting, end every admitted connection, and wait for the acceptor."""
        with self._lock:
            self._closed = True
            connections = list(self._connections)
        _end(self._listener)
        self._listener.close()
        _end(*connections)
        self._acceptor.join()

    def _accept(self) -> None:
        while True:
            try:
                client, address = self._listener.accept()
            except OSError:  # closed
                return
            with self._lock:
                admitted = not self._closed and len(self._connections) < self.max_clients
                if admitted:
                    self._connections.add(client)
                    count = len(self._connections)
            if admitted:
                self._log(f"client {_name(address)} connected ({count} of at most {self.max_clients})")
                threading.Thread(target=self._serve, args=(client, address), daemon=True).start()
            else:
                self._refuse(client, address)

    def _serve(self, client: socket.socket, address: tuple) -> None:
        upstream = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            upstream.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, SOCKET_BUFFER)  # before connect: the window
            upstream.connect(("127.0.0.1", self._upstream_port))
            client.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SOCKET_BUFFER)
        except OSError as error:
            self._log(f"client {_name(address)} not served: the Foxglove server refused it ({error.strerror})")
            why = ""
        else:
            upstream.settimeout(self._handshake_s)  # the server's first bytes are its answer to the handshake
            stalled: list[bool] = []
            back = threading.Thread(
                target=lambda: stalled.append(_relay(upstream, client, stall_s=self._stall_s, timed_first=True)),
                daemon=True,
            )
            back.start()
            _relay(client, upstream)
            back.join()
            why = f", disconnected: it read nothing for {self._stall_s:g} s" if any(stalled) else ""
        upstream.close()
        with self._lock:
            self._connections.discard(client)
            count = len(self._connections)
        client.close()
        self._log(f"client {_name(address)} left{why} ({count} connected)")

    def _refuse(self, client: socket.socket, address: tuple) -> None:
        self.refused += 1
        now = time.monotonic()
        if self._refusal_logged_at is None or now - self._refusal_logged_at >= REFUSAL_LOG_PERIOD_S:
            self._log(
                f"client {_name(address)} refused: {self.max_clients} clients connected, the most allowed "
                f"(max_clients); {self.refused} refused in all"
            )
            self._refusal_logged_at = now
        if self._refusing.acquire(blocking=False):
            threading.Thread(target=self._answer_refused, args=(client,), daemon=True).start()
        else:  # too many refusals at once: no answer, just the close
            client.close()

    def _answer_refused(self, client: socket.socket) -> None:
        try:
            client.settimeout(REFUSAL_READ_S)
            request = b""
            with contextlib.suppress(OSError):
                while b"\r\n\r\n" not in request and len(request) < REFUSAL_READ_BYTES:
                    if not (chunk := client.recv(REFUSAL_READ_BYTES)):
                        break
                    request += chunk
            with contextlib.suppress(OSError):
                client.sendall(self._refusal)
                client.shutdown(socket.SHUT_WR)
        finally:
            client.close()
            self._refusing.release()


def _name(address: tuple) -> str:
    host, port = address[:2]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
