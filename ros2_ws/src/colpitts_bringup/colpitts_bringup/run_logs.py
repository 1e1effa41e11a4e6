"""The run's publish logs (``colpitts_graph.publish_log``): where each node's is, reading them live and at the end.

The master's and the slave's logs hold every state they published, the
controller's every input with its gains; one directory per run holds the three
files. Read at the end they give the ``RunRecord`` and the timing figures of
the summary; read live (only what was appended since the last look) they give
the status line its count of late steps, with no message of the ring
received by the launcher.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from colpitts_bringup.summary import late_steps, timing_stats
from colpitts_core.run_record import RunRecord
from colpitts_graph.publish_log import CONTROL_RECORD, STATE_RECORD, read_records
from colpitts_graph.topics import CONTROLLER_NODE, MASTER_NODE, SLAVE_NODE

LOG_RECORDS = {MASTER_NODE: STATE_RECORD, SLAVE_NODE: STATE_RECORD, CONTROLLER_NODE: CONTROL_RECORD}


class IncompleteLogError(RuntimeError):
    """A node's publish log holds fewer steps than the run had; the message says whose and how many."""


def log_path(log_dir: Path, node: str) -> Path:
    """Where ``node`` appends its publish log during a run whose logs go to ``log_dir``."""
    return log_dir / f"{node}.bin"


def _read_all(log_dir: Path, node: str, expected: int) -> np.ndarray:
    records = read_records(log_path(log_dir, node), LOG_RECORDS[node])
    if len(records) < expected:
        raise IncompleteLogError(f"node {node} logged {len(records)} of the run's {expected} messages")
    records = records[:expected]
    if not np.array_equal(records["step"], np.arange(expected)):
        raise IncompleteLogError(f"node {node} did not log its steps 0..{expected - 1} in order, once each")
    return records


def read_run(log_dir: Path, *, n_steps: int, dt: float, rtf: float) -> tuple[RunRecord, dict]:
    """The run of ``n_steps`` steps as published, and its timing figures (``timing_stats``)."""
    master = _read_all(log_dir, MASTER_NODE, n_steps + 1)
    slave = _read_all(log_dir, SLAVE_NODE, n_steps + 1)
    control = _read_all(log_dir, CONTROLLER_NODE, n_steps)
    measured = control[control["measured"] >= 0]
    delays = np.unique(measured["step"] - measured["measured"])
    if len(delays) > 1:
        raise IncompleteLogError(f"node {CONTROLLER_NODE} logged inputs with several delays ({delays.tolist()})")
    states = ("x", "y", "z")
    record = RunRecord(
        dt=dt,
        delay_steps=int(delays[0]) if len(delays) else 0,
        master=np.stack([master[c] for c in states], axis=1),
        slave=np.stack([slave[c] for c in states], axis=1),
        u=control["u"].copy(),
        enabled=control["enabled"].copy(),
        gains=np.stack([control[g] for g in ("k1", "k2", "k3")], axis=1),
    )
    stats = timing_stats(
        released=master["published"][:-1],
        deadline=master["deadline"][:-1],
        finished=slave["published"][1:],
        rtf=rtf,
    )
    return record, stats


class LateStepCounter:
    """Steps finished late so far, from the logs as they grow: each look reads only the new records."""

    def __init__(self, log_dir: Path) -> None:
        self._master, self._slave = log_path(log_dir, MASTER_NODE), log_path(log_dir, SLAVE_NODE)
        self._next_finish = 1  # the next slave state to look at: S_{k+1} finishes step k
        self.late = 0

    def update(self) -> int:
        """Count the steps finished since the last call; the total so far."""
        if not (self._master.exists() and self._slave.exists()):
            return self.late
        slave = read_records(self._slave, STATE_RECORD, first=self._next_finish)
        master = read_records(self._master, STATE_RECORD, first=self._next_finish - 1, count=len(slave))
        n = len(master)  # the master is ahead, but its last block may not be flushed yet
        if n:
            late = late_steps(finished=slave["published"][:n], deadline=master["deadline"][:n])
            self.late += int(np.count_nonzero(late))
            self._next_finish += n
        return self.late
