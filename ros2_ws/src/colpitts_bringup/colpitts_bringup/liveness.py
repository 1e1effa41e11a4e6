"""Stopped, hung or slow: what a ring node whose heartbeats stopped coming is, and when that ends the run.

A heartbeat comes every 0.1 s, but on a busy machine one may come seconds late (the node's spin loop waits for
a CPU, the launcher's does, or a lost sample waits for its repair), so silence alone says little. The
supervisor asks the kernel about the node's process too (locally, ``/proc``):

- **stopped**: the process is stopped (``/proc/PID/stat`` state ``T``, SIGSTOP; ``t``, held by a debugger) and
  the node sent no heartbeat for ``STOPPED_AFTER_S``: named at once.
- **hung**: no heartbeat for the hang timeout (``--hang-timeout``), and the process's main thread, whose loop
  sends the heartbeats and runs every callback, has neither run nor waited for a CPU over that time (its
  ``/proc/PID/task/PID/schedstat`` time on a CPU is unchanged and it is not runnable): it waits for something
  that does not come. A healthy loop wakes at least every 0.1 s, so no load makes a node hung.
- **slow**: silent, but the main thread runs or waits for a CPU: never ended for it (the launcher says so once
  per silent spell). A loop that spins without progress (a node stuck in a busy loop) looks the same; the ring's
  stall rule (no progress in any heartbeat for ``STALL_TIMEOUT_S``) ends that run.

A process the kernel does not describe here (gone) is hung after the hang timeout of silence: the process state
is a local refinement of the heartbeats.

A ring node on another host (``colpitts_bringup.placement``) is judged there, by the member launcher that started
it, with the same rules on its own kernel's readings; a member that ends the run for it says why on the
launchers' topic. Here, the driver names a remote node *cut off* when neither the node nor its member has been
heard from for ``CUT_OFF_AFTER_S`` (``remote_verdict``): the link or the host is gone. A busy remote host is
still heard from: its member's heartbeats keep coming while its node's are late, and its member's rules apply.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

STOPPED_AFTER_S = 0.5
CUT_OFF_AFTER_S = 1.5
DEFAULT_HANG_TIMEOUT_S = 4.0
HANG_TIMEOUT_RANGE_S = (0.5, 3600.0)

_STOPPED_STATES = {"T": "stopped (SIGSTOP?)", "t": "stopped by a debugger"}


@dataclass(frozen=True)
class ThreadReading:
    """What the kernel says about a process: its state letter and its main thread's time on a CPU (ns)."""

    state: str
    cpu_ns: int


def read_thread(pid: int, *, proc: Path = Path("/proc")) -> ThreadReading | None:
    """``pid``'s state (``/proc/PID/stat``) and its main thread's CPU time (``/proc/PID/task/PID/schedstat``), or
    None if the kernel has no such process."""
    try:
        stat = (proc / str(pid) / "stat").read_text()
        schedstat = (proc / str(pid) / "task" / str(pid) / "schedstat").read_text()
    except OSError:
        return None
    # The command in parentheses may hold spaces and parentheses: the state follows the last ")".
    return ThreadReading(state=stat[stat.rindex(")") + 2], cpu_ns=int(schedstat.split()[0]))


@dataclass(frozen=True)
class WatchedProcess:
    """A process of the run as the liveness watch sees it: how messages name it, its pid, its ring nodes."""

    label: str
    pid: int
    nodes: tuple[str, ...]


class LivenessWatch:
    """Tells stopped, hung and slow ring processes apart from their nodes' silence and the kernel's readings.

    Parameters
    ----------
    processes
        The processes holding ring nodes.
    hang_timeout_s
        Silence after which a node whose main thread does not run is hung.
    read
        ``pid -> ThreadReading | None`` (``read_thread``; tests give readings of their own).
    """

    def __init__(
        self,
        processes: Sequence[WatchedProcess],
        *,
        hang_timeout_s: float = DEFAULT_HANG_TIMEOUT_S,
        read: Callable[[int], ThreadReading | None] = read_thread,
    ) -> None:
        self.processes, self.hang_timeout_s, self._read = list(processes), hang_timeout_s, read
        self._cpu_ns: dict[int, int] = {}
        self._ran_at: dict[int, float] = {}  # pid -> when its main thread was last seen running or runnable
        self._slow: set[int] = set()  # pids already said to be slow in their current silent spell
        self.warnings: list[str] = []  # lines for the user (a slow process), taken by the caller

    def check(self, *, now: float, silent_for: Mapping[str, float]) -> str | None:
        """Why the run must end (a stopped or hung process, named), or None; ``silent_for``: node -> seconds since
        its last heartbeat, at ``now`` (monotonic seconds)."""
        for process in self.processes:
            reading = self._read(process.pid)
            if reading is not None and (reading.state == "R" or reading.cpu_ns != self._cpu_ns.get(process.pid)):
                self._ran_at[process.pid] = now
                self._cpu_ns[process.pid] = reading.cpu_ns
            silent = {node: silent_for[node] for node in process.nodes}
            quiet_s, who = max(silent.values()), f"{process.label}, pid {process.pid}"
            if reading is not None and reading.state in _STOPPED_STATES and quiet_s >= STOPPED_AFTER_S:
                state = _STOPPED_STATES[reading.state]  # every node of a stopped process is stopped
                return f"{who} is {state}: no heartbeat from {', '.join(process.nodes)} for {quiet_s:.1f} s"
            if quiet_s < self.hang_timeout_s:
                self._slow.discard(process.pid)
                continue
            names = ", ".join(node for node, s in silent.items() if s >= self.hang_timeout_s)
            idle_s = now - self._ran_at.get(process.pid, now) if reading is not None else quiet_s
            if idle_s >= self.hang_timeout_s:
                ran = "its main thread has not run since" if reading is not None else "its process is not visible here"
                return f"{who} hung: no heartbeat from {names} for {quiet_s:.1f} s, and {ran}"
            if process.pid not in self._slow:
                self._slow.add(process.pid)
                self.warnings.append(
                    f"no heartbeat from {names} for {quiet_s:.1f} s, but {who} runs: a busy machine? (not ended for it)"
                )
        return None


def remote_verdict(node: str, *, host: str, node_silent_s: float, member_silent_s: float | None) -> str | None:
    """Why the run must end for the ring ``node`` on another host (``host``), or None: neither it nor its member's
    launcher was heard from for ``CUT_OFF_AFTER_S`` (``member_silent_s`` None: no member was ever heard from)."""
    quiet_s = node_silent_s if member_silent_s is None else min(node_silent_s, member_silent_s)
    if quiet_s < CUT_OFF_AFTER_S:
        return None
    return (
        f"node {node} on {host or 'another host'}: no heartbeat from it nor from the launcher that started it for "
        f"{quiet_s:.1f} s: cut off, or its host is down"
    )
