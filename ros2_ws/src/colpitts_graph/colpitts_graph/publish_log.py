"""What a ring node published, step by step, appended to segment files on its own host, served to whoever drives
the run: the exact source of a run's summary.

Each ring node appends one fixed-size record per message it publishes (the
publish time on its CLOCK_MONOTONIC, the step and the values), in blocks,
flushed at least every ``FLUSH_PERIOD_S``, to the segment files BASE.0,
BASE.1, ... of ``publish_log_segment`` records each. BASE is its
``publish_log`` parameter, or (by default) a file in a temporary directory of
its own on its own host, made where the log fits and removed when the node
goes. The log's bytes are the records one after the other, nothing else:
segment files are one way to carry them (``SegmentSource``); ``RecordReader``
takes them from any ``ByteSource``.

``PublishLog.serve`` answers the node's ``~/publish_log`` service
(colpitts_msgs/srv/PublishLogChunk): the bytes from an offset on, at most a
chunk, with the count and SHA-256 of every byte written so far, so that the
caller (the launcher, on any host) can tell a whole log from a truncated one.
A request from offset X says that the caller holds every byte before X: the
node deletes the segments wholly before it. The launcher pulls once a second
while the run goes, so a node keeps about two segments on disk however long
the run (more only while nobody pulls); the node's memory stays flat either way.
"""

from __future__ import annotations

import array
import hashlib
import shutil
import time
from pathlib import Path
from typing import BinaryIO, Protocol

import numpy as np
from rclpy.node import Node

from colpitts_core.scratch import make_scratch_dir
from colpitts_graph.descriptors import declare_described
from colpitts_msgs.srv import PublishLogChunk

STATE_RECORD = np.dtype(
    [("published", "f8"), ("deadline", "f8"), ("step", "i8"), ("x", "f8"), ("y", "f8"), ("z", "f8")]
)
"""An oscillator state as the slave published it (``deadline`` NaN: the slave does not pace the run)."""

MASTER_RECORD = np.dtype(
    [
        ("published", "f8"),
        ("deadline", "f8"),
        ("finished", "f8"),
        ("step", "i8"),
        ("x", "f8"),
        ("y", "f8"),
        ("z", "f8"),
    ]
)
"""A master state M_k as published, with the times of step k on the master's clock alone: ``published`` (step k
released), ``deadline`` (when S_{k+1} must be there, NaN as fast as possible) and ``finished`` (when S_{k+1}
arrived at the master; NaN for the last step's state, which no S follows)."""

CONTROL_RECORD = np.dtype(
    [
        ("published", "f8"),
        ("step", "i8"),
        ("measured", "i8"),
        ("u", "f8"),
        ("enabled", "?"),
        ("k1", "f8"),
        ("k2", "f8"),
        ("k3", "f8"),
    ]
)
"""A control input U_k as published: the step j of the states it was computed from (k - j is the transport delay;
-1 for the zeros sent before anything was measured), and the gains it was computed with."""

BLOCK_RECORDS = 1024
FLUSH_PERIOD_S = 0.1
SEGMENT_RECORDS = 65536  # 3 MiB of states, 3.6 MiB of inputs per segment file
MAX_SEGMENT_RECORDS = 2**31 - 1
LOG_DIR_PREFIX = "colpitts_log_"
LOG_MARGIN_BYTES = 1 << 16  # the filesystem's own


def segment_path(base: str | Path, index: int) -> Path:
    """Segment ``index`` of the publish log ``base``."""
    return Path(f"{base}.{index}")


def log_bytes(record: np.dtype, *, segment_records: int = SEGMENT_RECORDS, n_steps: int | None = None) -> int:
    """The most a publish log of ``record``s takes on disk at once while its reader pulls: two segments and a block
    (fewer for a run of ``n_steps`` steps)."""
    records = 2 * segment_records + BLOCK_RECORDS
    return (records if n_steps is None else min(n_steps + 1, records)) * record.itemsize


class PublishLog:
    """Appends records of ``dtype`` to the segments of the node's ``publish_log`` (by default in a temporary
    directory of its own), and serves them (``serve``)."""

    def __init__(self, node: Node, dtype: np.dtype) -> None:
        base = declare_described(
            node,
            "publish_log",
            "",
            "Path BASE of the files BASE.0, BASE.1, ... to append a record of every published message to, on this "
            "host (the source of the run summary, served on ~/publish_log); empty: in a temporary directory of the "
            "node's own, removed when it goes.",
        )
        self._segment_records = declare_described(
            node,
            "publish_log_segment",
            SEGMENT_RECORDS,
            "Records per publish log segment file.",
            value_range=(BLOCK_RECORDS, MAX_SEGMENT_RECORDS),
        )
        self.directory: Path | None = None  # the node's own, removed by close()
        if base:
            if not Path(base).parent.is_dir():
                raise ValueError(f"publish_log = {base!r}: its directory does not exist on this host")
        else:
            needed = log_bytes(dtype, segment_records=self._segment_records) + LOG_MARGIN_BYTES
            what = f"{node.get_name()}'s publish log needs"
            self.directory = make_scratch_dir(f"{LOG_DIR_PREFIX}{node.get_name()}_", needed_bytes=needed, what=what)
            base = str(self.directory / "publish_log.bin")
        self._base = base
        self._index, self._in_segment = 0, 0
        self._file: BinaryIO | None = open(segment_path(base, 0), "wb")  # noqa: SIM115 - until the next segment
        self._block = np.zeros(BLOCK_RECORDS, dtype=dtype)
        self._count = 0
        self._flushed_at = time.perf_counter()
        self._written = 0  # bytes
        self._sha256 = hashlib.sha256()
        self._deleted_below = 0  # segments 0.. this - 1 are gone

    @property
    def records(self) -> int:
        """Records appended so far (written or in the block)."""
        return self._written // self._block.itemsize + self._count

    def append(self, published: float, *values: float) -> None:
        """Record a message published at ``published`` (perf_counter s) with ``values`` (the other fields)."""
        if self._file is None:
            return
        self._block[self._count] = (published, *values)
        self._count += 1
        if self._count == BLOCK_RECORDS or published - self._flushed_at >= FLUSH_PERIOD_S:
            self.flush()

    def flush(self) -> None:
        """Write the records held so far, beginning the next segment where one is full."""
        if self._file is None:
            return
        records = self._block[: self._count]
        while len(records):
            if self._in_segment == self._segment_records:
                self._file.close()
                self._index += 1
                self._file = open(segment_path(self._base, self._index), "wb")  # noqa: SIM115 - until the next
                self._in_segment = 0
            part = records[: self._segment_records - self._in_segment]
            data = part.tobytes()
            self._file.write(data)
            self._sha256.update(data)
            self._written += len(data)
            self._in_segment += len(part)
            records = records[len(part) :]
        self._file.flush()
        self._count = 0
        self._flushed_at = time.perf_counter()

    def serve(self, request: PublishLogChunk.Request, response: PublishLogChunk.Response) -> PublishLogChunk.Response:
        """The ``~/publish_log`` service: the bytes from ``request.offset`` on (at most ``max_bytes``, within one
        segment), once the records held were written; the segments wholly before the offset are deleted."""
        self.flush()
        segment_bytes = self._segment_records * self._block.itemsize
        index = request.offset // segment_bytes
        response.written, response.sha256 = self._written, self._sha256.hexdigest()
        response.complete = request.records > 0 and self.records >= request.records
        if request.offset > self._written or index < self._deleted_below:
            kept = self._deleted_below * segment_bytes
            response.error = f"no byte {request.offset}: it holds bytes {kept} to {self._written} of its log"
            return response
        while self._deleted_below < min(index, self._index):
            segment_path(self._base, self._deleted_below).unlink(missing_ok=True)
            self._deleted_below += 1
        size = min(request.max_bytes, self._written - request.offset, (index + 1) * segment_bytes - request.offset)
        if size > 0:
            with segment_path(self._base, index).open("rb") as file:
                file.seek(request.offset - index * segment_bytes)
                response.data = array.array("B", file.read(size))
        return response

    def close(self) -> None:
        """Flush and close; the node's own directory is removed (the log was served, or the run is over)."""
        if self._file is not None:
            self.flush()
            self._file.close()
            self._file = None
        if self.directory is not None:
            shutil.rmtree(self.directory, ignore_errors=True)
            self.directory = None


class ByteSource(Protocol):
    """Where the bytes of a publish log come from: ``read`` returns those that came since the last call, in
    order (b'' if none); ``wants_reading`` says whether a read would take something now; ``problem`` says why
    the bytes did not all come (a transfer cut short, corrupted), or None."""

    def read(self) -> bytes: ...

    def wants_reading(self) -> bool: ...

    def problem(self) -> str | None: ...


class SegmentSource:
    """The bytes of the publish log ``base`` as its node writes them, read from its segment files on this host
    (a test's look at a node's log); each segment is deleted once it has been read to its end and the next one has
    begun (the node closed it first)."""

    def __init__(self, base: str | Path) -> None:
        self._base = base
        self._index = 0
        self._file: BinaryIO | None = None

    def wants_reading(self) -> bool:
        """Whether the segment being read has ended (the next one has begun): a read would delete it."""
        return segment_path(self._base, self._index + 1).exists()

    def problem(self) -> str | None:
        """None: the files are the log itself."""
        return None

    def read(self) -> bytes:
        """The bytes appended since the last call (b'' while the log has not begun)."""
        chunks = []
        while True:
            following = segment_path(self._base, self._index + 1).exists()  # first: then this segment is whole
            if self._file is None:
                try:
                    self._file = open(segment_path(self._base, self._index), "rb")  # noqa: SIM115 - read as it grows
                except FileNotFoundError:
                    return b"".join(chunks)
            chunks.append(self._file.read())
            if not following:
                return b"".join(chunks)
            self._file.close()
            self._file = None
            segment_path(self._base, self._index).unlink()
            self._index += 1

    def close(self) -> None:
        """Close the segment being read (it stays on disk)."""
        if self._file is not None:
            self._file.close()
            self._file = None


class RecordReader:
    """Records of ``dtype`` from a ``ByteSource``; a record that came in part waits for the rest."""

    def __init__(self, source: ByteSource, dtype: np.dtype) -> None:
        self.source, self.dtype = source, dtype
        self._partial = b""

    def read(self) -> np.ndarray:
        """The whole records that came since the last call, shape (m,)."""
        data = self._partial + self.source.read()
        whole = len(data) - len(data) % self.dtype.itemsize
        self._partial = data[whole:]
        return np.frombuffer(data[:whole], dtype=self.dtype)
