"""The run's publish logs (``colpitts_graph.publish_log``), consumed while the run goes: the summary as they grow.

The master's and the slave's logs hold every state they published, the
controller's every input with its gains; the master's also the times of each
step on its own clock (released, due, finished: S_{k+1} arrived), the only
clock the timing figures read, so that they mean the same on one host or
several. Each node keeps its log on its own host; ``RunLogs`` takes what each
log has gained since the last look (the launcher looks once a second, and until
every log is whole after the run), checks it, folds it into the running figures
(``StreamingRunFacts``, ``StreamingTiming``, and the states for
``--save-states`` if asked). No ring message is received by the launcher, and
its memory stays flat however long the run.

``RunLogs`` reads ``ByteSource``s: the launcher's are ``LogTransfer``s, one per
node, over the nodes' ``~/publish_log`` services, wherever the nodes run.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

import numpy as np

from colpitts_bringup.summary import StatesFile, StreamingTiming
from colpitts_core.run_record import RunFacts, StreamingRunFacts
from colpitts_graph.publish_log import CONTROL_RECORD, MASTER_RECORD, STATE_RECORD, ByteSource, RecordReader
from colpitts_graph.topics import CONTROLLER_NODE, MASTER_NODE, SLAVE_NODE

LOG_RECORDS = {MASTER_NODE: MASTER_RECORD, SLAVE_NODE: STATE_RECORD, CONTROLLER_NODE: CONTROL_RECORD}
STATE_FIELDS = ("x", "y", "z")
GAIN_FIELDS = ("k1", "k2", "k3")
# How often the launcher takes what the logs gained while the run goes: the status line's period (each look is one
# request to each node; a node deletes the segments the launcher has taken).
CONSUME_PERIOD_S = 1.0


class IncompleteLogError(RuntimeError):
    """A node's publish log is not the run's: fewer steps than the run had, steps out of order, inputs of another
    delay; the message says whose and what."""


def expected_records(n_steps: int) -> dict[str, int]:
    """Node -> the records its log holds in a run of ``n_steps`` steps: states 0..N, inputs 0..N-1."""
    return {MASTER_NODE: n_steps + 1, SLAVE_NODE: n_steps + 1, CONTROLLER_NODE: n_steps}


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
        self._expected = expected_records(n_steps)
        self._logged = dict.fromkeys(LOG_RECORDS, 0)
        self._delay = delay_steps
        # The states logged by one of master and slave and not yet by the other (the master runs up to its window
        # ahead, and either's last block may not be flushed yet): from step self._paired on.
        self._unpaired = {node: np.zeros(0, LOG_RECORDS[node]) for node in (MASTER_NODE, SLAVE_NODE)}
        self._paired = 0
        self._n_steps = n_steps
        self.facts = StreamingRunFacts(dt=dt, n_steps=n_steps, delay_steps=delay_steps)
        self.timing = StreamingTiming(rtf=rtf)
        self.states = states
        self._error: IncompleteLogError | None = None
        self._consumed_at = -float("inf")

    @property
    def sources(self) -> dict[str, ByteSource]:
        """Node -> the source of its log."""
        return {node: reader.source for node, reader in self._readers.items()}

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
        """The run's facts and timing (``StreamingTiming.stats``), from everything logged (call ``consume`` until
        every source has it all); IncompleteLogError if a log is not the run's whole, or did not come whole."""
        if self._error is not None:
            raise self._error
        for reader in self._readers.values():
            if (problem := reader.source.problem()) is not None:
                raise IncompleteLogError(problem)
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
            return
        if node == MASTER_NODE:
            timed = records[records["step"] < self._n_steps]  # M_N releases no step
            if np.isnan(timed["finished"]).any():  # the run stopped first
                k = int(timed["step"][np.isnan(timed["finished"])][0])
                raise IncompleteLogError(f"node {MASTER_NODE} logged step {k} unfinished: S_{k + 1} never reached it")
            self.timing.add(released=timed["published"], deadline=timed["deadline"], finished=timed["finished"])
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
        """Take the states both master and slave have logged: M_k and S_k give e_k."""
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
        self._paired += n
