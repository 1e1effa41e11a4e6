"""A ring node's publish log pulled over its ``~/publish_log`` service (colpitts_msgs/srv/PublishLogChunk): the
launcher's one way to every node's log, on this host or another, with no shared disk.

A ``LogTransfer`` asks for the bytes from the offset it has reached, a chunk
(``CHUNK_BYTES``) at a time; each answer carries the count and SHA-256 of all
the bytes the node has written so far, so that once the transfer holds them all
it checks its own digest against the node's. A lost answer is asked for again
from the same offset. The log is whole once the node says it holds the run's
records and the transfer holds every byte, its digest the node's; anything
less is ``problem()``, which the summary turns into a failed run.
"""

from __future__ import annotations

import hashlib
import time

from rclpy.node import Node

from colpitts_msgs.srv import PublishLogChunk

CHUNK_BYTES = 1 << 20  # 1 MiB: the bytes in flight per node, whatever the log's length
REQUEST_TIMEOUT_S = 5.0  # an answer not there by then is asked for again


class LogTransfer:
    """The bytes of ``ring_node``'s publish log (a ``colpitts_graph.publish_log.ByteSource``), pulled by
    ``node``'s client of its service, which must exist before ``node`` is spun: make it first.

    Parameters
    ----------
    node
        The launcher's node, in the run's namespace.
    ring_node
        The node whose log it is (its name in that namespace).
    records
        The records the run's log holds in all.
    """

    def __init__(self, node: Node, ring_node: str, *, records: int) -> None:
        self.ring_node, self.records = ring_node, records
        self._client = node.create_client(PublishLogChunk, f"{ring_node}/publish_log")
        self._offset = 0
        self._sha256 = hashlib.sha256()
        self._future = None
        self._sent_at = 0.0
        self._written: int | None = None  # the node's count at its last answer
        self._caught_up = False  # the last answer ended at the node's end then
        self.finishing = False  # the run is over: ask again at once until the log is whole
        self.whole = False
        self.error: str | None = None

    @property
    def received(self) -> int:
        """Bytes received so far."""
        return self._offset

    def wants_reading(self) -> bool:
        """Whether an answer is waiting."""
        return self._future is not None and self._future.done()

    def read(self) -> bytes:
        """The bytes that came since the last call (b'' if none); asks for the next ones, at once unless the last
        answer caught up with the node while the run goes (then at the next call)."""
        data, answered = b"", False
        if self._future is not None and self._future.done():
            data, answered = self._take(self._future.result()), True
            self._future = None
        elif self._future is not None and time.monotonic() - self._sent_at > REQUEST_TIMEOUT_S:
            self._client.remove_pending_request(self._future)  # asked for again from the same offset
            self._future = None
        idle = answered and self._caught_up and not self.finishing
        wanted = self._future is None and not idle and not self.whole and self.error is None
        if wanted and self._client.service_is_ready():
            request = PublishLogChunk.Request(offset=self._offset, max_bytes=CHUNK_BYTES, records=self.records)
            self._future, self._sent_at = self._client.call_async(request), time.monotonic()
        return data

    def _take(self, response: PublishLogChunk.Response) -> bytes:
        if response.error:
            self.error = f"node {self.ring_node}'s publish log: {response.error}"
            return b""
        data = response.data.tobytes()
        self._offset += len(data)
        self._sha256.update(data)
        self._written = response.written
        self._caught_up = self._offset == response.written
        if self._caught_up and self._sha256.hexdigest() != response.sha256:
            self.error = f"node {self.ring_node}'s publish log came corrupted: its SHA-256 is not the node's"
        elif self._caught_up and response.complete:
            self.whole = True
        return data

    def problem(self) -> str | None:
        """Why the log did not come whole, or None."""
        if self.error is not None or self.whole:
            return self.error
        of = f"of {self._written}" if self._written is not None else "(the node never answered)"
        return f"node {self.ring_node}'s publish log did not come whole: {self._offset} bytes {of}"
