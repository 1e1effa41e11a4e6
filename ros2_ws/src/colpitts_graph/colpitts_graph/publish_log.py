"""What a ring node published, step by step, appended to segment files: the exact source of a run's summary.

Each node that is given a ``publish_log`` path BASE appends one fixed-size
record per message it publishes (the publish time on CLOCK_MONOTONIC, the step
and the values), in blocks, flushed at least every ``FLUSH_PERIOD_S``, to the
segment files BASE.0, BASE.1, ... of ``publish_log_segment`` records each. It
closes a segment before it begins the next, so a reader that sees segment i + 1
has all of segment i. The log's bytes are the records one after the other,
nothing else: segment files are one way to carry them (``SegmentSource``);
``RecordReader`` takes them from any ``ByteSource``.

With ``publish_log_consumed`` (the launcher sets it: it reads each segment as it
grows and deletes it once the next one has begun) the node keeps at most two
segment files: before it begins segment i + 1 it waits until segment i - 1 is
gone. The log then takes at most 2 x ``publish_log_segment`` records of disk (and
one block more at shutdown, when the node does not wait), however long the run.
The node's memory stays flat either way.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import BinaryIO, Protocol

import numpy as np
from rclpy.node import Node

from colpitts_graph.descriptors import declare_described

STATE_RECORD = np.dtype(
    [("published", "f8"), ("deadline", "f8"), ("step", "i8"), ("x", "f8"), ("y", "f8"), ("z", "f8")]
)
"""An oscillator state as published. ``deadline``: when the step this state starts must be finished (S_{k+1}
published), on the pacer's clock; NaN where the node does not pace the run (the slave, or as fast as possible)."""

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
READER_POLL_S = 0.005  # how often a node waiting for its log's reader looks again


def segment_path(base: str | Path, index: int) -> Path:
    """Segment ``index`` of the publish log ``base``."""
    return Path(f"{base}.{index}")


class PublishLog:
    """Appends records of ``dtype`` to the segments of the node's ``publish_log`` ('' = not kept)."""

    def __init__(self, node: Node, dtype: np.dtype) -> None:
        base = declare_described(
            node,
            "publish_log",
            "",
            "Path BASE of the files BASE.0, BASE.1, ... to append a record of every published message to (the "
            "launcher's source of the run summary); empty: not kept.",
        )
        self._segment_records = declare_described(
            node,
            "publish_log_segment",
            SEGMENT_RECORDS,
            "Records per publish log segment file.",
            value_range=(BLOCK_RECORDS, MAX_SEGMENT_RECORDS),
        )
        self._consumed = declare_described(
            node,
            "publish_log_consumed",
            False,
            "Whether a reader deletes each segment of the publish log once it has read it (the launcher does): "
            "then the node keeps at most two segment files, and waits for the reader before it begins a third.",
        )
        self._logger = node.get_logger()
        self._base = base
        self._index, self._in_segment = 0, 0
        self._file: BinaryIO | None = open(segment_path(base, 0), "wb") if base else None  # noqa: SIM115
        self._block = np.zeros(BLOCK_RECORDS, dtype=dtype)
        self._count = 0
        self._flushed_at = time.perf_counter()

    def append(self, published: float, *values: float) -> None:
        """Record a message published at ``published`` (perf_counter s) with ``values`` (the other fields)."""
        if self._file is None:
            return
        self._block[self._count] = (published, *values)
        self._count += 1
        if self._count == BLOCK_RECORDS or published - self._flushed_at >= FLUSH_PERIOD_S:
            self.flush()

    def flush(self, *, wait_for_reader: bool = True) -> None:
        """Write the records held so far, beginning the next segment where one is full."""
        if self._file is None:
            return
        records = self._block[: self._count]
        while len(records):
            if self._in_segment == self._segment_records:
                self._begin_next_segment(wait_for_reader=wait_for_reader)
            part = records[: self._segment_records - self._in_segment]
            self._file.write(part.tobytes())
            self._in_segment += len(part)
            records = records[len(part) :]
        self._file.flush()
        self._count = 0
        self._flushed_at = time.perf_counter()

    def _begin_next_segment(self, *, wait_for_reader: bool) -> None:
        """Close the full segment, then (a consumed log) wait until the one before it was read, then begin the
        next: once a segment exists, the one before it is complete."""
        self._file.close()
        self._index += 1
        older = segment_path(self._base, self._index - 2)
        if self._consumed and wait_for_reader and older.exists():
            self._logger.warning(f"publish log: waiting for its reader to take {older.name} (at most two files)")
            while older.exists():
                time.sleep(READER_POLL_S)
        self._file = open(segment_path(self._base, self._index), "wb")  # noqa: SIM115 - until the next segment
        self._in_segment = 0

    def close(self) -> None:
        """Flush and close (at shutdown: the last block is written without waiting, the reader may be gone)."""
        if self._file is not None:
            self.flush(wait_for_reader=False)
            self._file.close()
            self._file = None


class ByteSource(Protocol):
    """Where the bytes of a publish log come from: ``read`` returns those that came since the last call, in
    order (b'' if none); ``wants_reading`` says whether it holds what a read would free (its writer may be
    waiting for that)."""

    def read(self) -> bytes: ...

    def wants_reading(self) -> bool: ...


class SegmentSource:
    """The bytes of the publish log ``base`` as its node writes them, across its segment files; each segment is
    deleted once it has been read to its end and the next one has begun (the node closed it first)."""

    def __init__(self, base: str | Path) -> None:
        self._base = base
        self._index = 0
        self._file: BinaryIO | None = None

    def wants_reading(self) -> bool:
        """Whether the segment being read has ended (the next one has begun): a read would delete it, and the node
        waits for that before it begins another."""
        return segment_path(self._base, self._index + 1).exists()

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
