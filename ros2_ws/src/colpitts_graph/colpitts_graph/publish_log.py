"""What a ring node published, step by step, appended to a file: the exact source of a run's summary.

Each node that is given a ``publish_log`` path appends one fixed-size record
per message it publishes (the publish time on CLOCK_MONOTONIC, the step and
the values), in blocks, flushed at least every ``FLUSH_PERIOD_S``. The
launcher reads the files live (the status line) and after the run (the
summary: TSS, final error, rate, lateness, latency): the figures come from
what the nodes themselves published, without a subscriber receiving every
message, and the node's memory stays flat however long it runs.

Record k of a file is step k (the nodes publish steps in order, each once),
so a reader can seek to any step.
"""

from __future__ import annotations

import time
from pathlib import Path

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


class PublishLog:
    """Appends records of ``dtype`` to the file named by the node's ``publish_log`` parameter ('' = not kept)."""

    def __init__(self, node: Node, dtype: np.dtype) -> None:
        path = declare_described(
            node,
            "publish_log",
            "",
            "File to append a record of every published message to (the launcher's source of the run summary); "
            "empty: not kept.",
        )
        self._file = open(path, "wb") if path else None  # noqa: SIM115 - open for the node's lifetime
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

    def flush(self) -> None:
        """Write the records held so far."""
        if self._file is not None:
            self._file.write(self._block[: self._count].tobytes())
            self._file.flush()
            self._count = 0
            self._flushed_at = time.perf_counter()

    def close(self) -> None:
        """Flush and close (at shutdown)."""
        if self._file is not None:
            self.flush()
            self._file.close()
            self._file = None


def read_records(path: str | Path, dtype: np.dtype, *, first: int = 0, count: int = -1) -> np.ndarray:
    """Records ``first``, ``first + 1``, ... of a publish log (``count`` of them, -1 = all complete ones there)."""
    with open(path, "rb") as file:
        file.seek(first * dtype.itemsize)
        data = file.read(-1 if count < 0 else count * dtype.itemsize)
    whole = len(data) // dtype.itemsize  # a record being written may be incomplete
    return np.frombuffer(data[: whole * dtype.itemsize], dtype=dtype)
