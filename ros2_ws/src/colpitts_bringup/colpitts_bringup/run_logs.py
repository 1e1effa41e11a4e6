"""The run's publish logs (``colpitts_graph.publish_log``), consumed while the run goes: the summary as they grow.

The master's and the slave's logs hold every state they published, the
controller's every input with its gains; one directory per run holds their
segment files. ``RunLogs`` takes what each log has gained since the last look
(the launcher looks once a second, and once more after the run), checks it, folds
it into the running figures (``StreamingRunFacts``, ``StreamingTiming``, and the
states for ``--save-states`` if asked) and lets the source delete what was read.
No ring message is received by the launcher, the logs take bounded disk, and the
launcher's memory stays flat however long the run.

``RunLogs`` reads ``ByteSource``s: segment files on this host today, any other
source of the same bytes (a node on another host streaming its log) tomorrow.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from colpitts_bringup.summary import StatesFile, StreamingTiming
from colpitts_core.run_record import RunFacts, StreamingRunFacts
from colpitts_graph.publish_log import CONTROL_RECORD, STATE_RECORD, ByteSource, RecordReader, SegmentSource
from colpitts_graph.topics import CONTROLLER_NODE, MASTER_NODE, SLAVE_NODE

LOG_RECORDS = {MASTER_NODE: STATE_RECORD, SLAVE_NODE: STATE_RECORD, CONTROLLER_NODE: CONTROL_RECORD}
STATE_FIELDS = ("x", "y", "z")
GAIN_FIELDS = ("k1", "k2", "k3")
# How often the launcher takes what the logs gained while the run goes: the status line's period (each look costs
# about a millisecond whatever it takes). It looks at once, at its next poll, when a log has ended a segment: a node
# waits for that segment's deletion only if it fills the next one within a poll (65,536 records in 0.1 s).
CONSUME_PERIOD_S = 1.0


class IncompleteLogError(RuntimeError):
    """A node's publish log is not the run's: fewer steps than the run had, steps out of order, inputs of another
    delay; the message says whose and what."""


def log_path(log_dir: Path, node: str) -> Path:
    """The ``publish_log`` base of ``node`` in a run whose logs go to ``log_dir`` (its segments: BASE.0, ...)."""
    return log_dir / f"{node}.bin"


def _columns(records: np.ndarray, fields: tuple[str, ...]) -> np.ndarray:
    """Fields of structured ``records`` as the columns of an (m, len(fields)) float array."""
    return np.stack([records[field] for field in fields], axis=1)


class RunLogs:
    """The consumer of a run's three publish logs: ``consume`` takes what they gained, ``finish`` gives the run's
    facts and timing once the nodes have closed their logs.

    Parameters
    ----------
    sources : mapping
        Node name -> the ``ByteSource`` of its log, for the master, the slave and the controller.
    n_steps, dt, delay_steps
        The run's: its states are steps 0..N, its inputs 0..N-1, each computed from the states d steps before.
    rtf : float
        Its real-time factor (0: no deadlines).
    states : StatesFile or None
        Where to keep every state and input (``--save-states``), or None.
    """

    def __init__(
        self,
        sources: Mapping[str, ByteSource],
        *,
        n_steps: int,
        dt: float,
        delay_steps: int,
        rtf: float,
        states: StatesFile | None = None,
    ) -> None:
        self._readers = {node: RecordReader(sources[node], LOG_RECORDS[node]) for node in LOG_RECORDS}
        self._expected = {MASTER_NODE: n_steps + 1, SLAVE_NODE: n_steps + 1, CONTROLLER_NODE: n_steps}
        self._logged = dict.fromkeys(LOG_RECORDS, 0)
        self._delay = delay_steps
        # The states logged by one of master and slave and not yet by the other (the master runs up to its window
        # ahead, and either's last block may not be flushed yet): from step self._paired on.
        self._unpaired = {MASTER_NODE: np.zeros(0, STATE_RECORD), SLAVE_NODE: np.zeros(0, STATE_RECORD)}
        self._paired = 0
        self._previous_master = np.zeros(0, STATE_RECORD)  # M_{k-1} for the first state of the next pair: k-1's
        self.facts = StreamingRunFacts(dt=dt, n_steps=n_steps, delay_steps=delay_steps)
        self.timing = StreamingTiming(rtf=rtf)
        self.states = states
        self._error: IncompleteLogError | None = None
        self._consumed_at = -float("inf")

    @classmethod
    def in_directory(cls, log_dir: Path, **run: object) -> RunLogs:
        """The logs of a run whose nodes write their segments in ``log_dir`` (``log_path``)."""
        return cls({node: SegmentSource(log_path(log_dir, node)) for node in LOG_RECORDS}, **run)

    @property
    def late(self) -> int:
        """Steps finished late so far (the status line's)."""
        return self.timing.overruns

    def tick(self) -> None:
        """``consume`` if ``CONSUME_PERIOD_S`` have passed since the last time, or a log wants reading (it ended a
        segment); the driver ticks with every poll."""
        due = time.monotonic() - self._consumed_at >= CONSUME_PERIOD_S
        if due or any(reader.source.wants_reading() for reader in self._readers.values()):
            self.consume()

    def consume(self) -> None:
        """Take what each log gained since the last call. A log that is not the run's is noted (``finish`` raises
        it); its bytes are still taken, so that its source can free them."""
        self._consumed_at = time.monotonic()
        for node, reader in self._readers.items():
            records = reader.read()
            if len(records) and self._error is None:
                try:
                    self._take(node, records)
                except IncompleteLogError as error:
                    self._error = error
                except ValueError as error:  # a value the figures cannot take (a time that is not finite)
                    self._error = IncompleteLogError(f"node {node}'s log: {error}")

    def finish(self) -> tuple[RunFacts, dict]:
        """The run's facts and timing (``StreamingTiming.stats``), from everything logged (call ``consume`` once
        the nodes have closed their logs); IncompleteLogError if a log is not the run's whole."""
        if self._error is not None:
            raise self._error
        for node, expected in self._expected.items():
            if self._logged[node] < expected:
                raise IncompleteLogError(f"node {node} logged {self._logged[node]} of the run's {expected} messages")
        return self.facts.facts(), self.timing.stats()

    def _take(self, node: str, records: np.ndarray) -> None:
        first, expected = self._logged[node], self._expected[node]
        records = records[: expected - first]  # anything past the run's last step is not the run's
        if not np.array_equal(records["step"], np.arange(first, first + len(records))):
            raise IncompleteLogError(f"node {node} did not log its steps 0..{expected - 1} in order, once each")
        self._logged[node] += len(records)
        if node == CONTROLLER_NODE:
            self._take_inputs(first, records)
        else:
            self._unpaired[node] = np.concatenate((self._unpaired[node], records))
            self._pair()

    def _take_inputs(self, first: int, records: np.ndarray) -> None:
        steps = records["step"]
        measured = np.where(steps >= self._delay, steps - self._delay, -1)
        wrong = np.flatnonzero(records["measured"] != measured)
        if wrong.size:
            k, j = int(steps[wrong[0]]), int(records["measured"][wrong[0]])
            raise IncompleteLogError(
                f"node {CONTROLLER_NODE} logged input {k} as computed from step {j}; the run's delay is "
                f"{self._delay} steps"
            )
        gains = _columns(records, GAIN_FIELDS)
        self.facts.add_inputs(records["enabled"], gains)
        if self.states is not None:
            self.states.add_inputs(first, records["u"], records["enabled"], gains)

    def _pair(self) -> None:
        """Take the states both master and slave have logged: M_k and S_k give e_k; M_{k-1} and S_k the timing of
        step k - 1 (released by M_{k-1}, finished by S_k)."""
        n = min(len(self._unpaired[MASTER_NODE]), len(self._unpaired[SLAVE_NODE]))
        if n == 0:
            return
        master, slave = (self._unpaired[node][:n] for node in (MASTER_NODE, SLAVE_NODE))
        for node in (MASTER_NODE, SLAVE_NODE):
            self._unpaired[node] = self._unpaired[node][n:]
        first = self._paired
        master_states, slave_states = _columns(master, STATE_FIELDS), _columns(slave, STATE_FIELDS)
        self.facts.add_states(master_states, slave_states)
        if self.states is not None:
            self.states.add_states(first, master_states, slave_states)
        releases = np.concatenate((self._previous_master, master))
        finished = slave["published"][1:] if first == 0 else slave["published"]  # S_0 finishes no step
        released, deadline = releases["published"][: len(finished)], releases["deadline"][: len(finished)]
        self.timing.add(released=released, deadline=deadline, finished=finished)
        self._previous_master = master[-1:]
        self._paired += n
