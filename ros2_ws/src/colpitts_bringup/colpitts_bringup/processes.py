"""The processes of a run (a node, or a container of nodes, each): start as ``python -m <module> ...``, watch, stop.

Children start in their own session, so a Ctrl-C at the terminal reaches the
launcher only and the launcher decides the order of shutdown (the recorder
last, so that it sees every message). Their output (stdout and stderr, where
ROS logs) goes through a pipe to the launcher's stderr, line by line: the
launcher's stdout carries only the summary, and a process that ends with a
failure is reported with its own last error line (why it ended).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

from colpitts_graph.interrupt import EXIT_WITH_PARENT_ENV
from colpitts_graph.realtime import LOCK_MEMORY_ENV, pin, set_fifo


@dataclass(frozen=True)
class NodeSpec:
    """One process: its name, the module run with ``python -m``, its arguments and the ROS nodes it holds."""

    name: str
    module: str
    args: tuple[str, ...] = ()
    fifo_priority: int = 0  # > 0: run under SCHED_FIFO at this priority (real-time runs on a busy machine)
    nodes: tuple[str, ...] = ()
    cpus: frozenset[int] = frozenset()  # the CPUs it may run on (colpitts_graph.realtime); empty: any
    lock_memory: bool = False  # it locks its memory in RAM (mlockall) as it starts

    @property
    def label(self) -> str:
        """How messages name the process: ``node colpitts_slave``, or ``container colpitts_container (...)``."""
        if self.nodes == (self.name,):
            return f"node {self.name}"
        return f"container {self.name} ({', '.join(self.nodes)})"


class NodeProcess:
    """A running node process."""

    def __init__(self, spec: NodeSpec) -> None:
        self.spec = spec
        self.last_error: str | None = None  # the last line the process logged at ERROR level (or "error:")
        # If the launcher is killed, its nodes go too; unbuffered, so that a line is relayed when it is written.
        env = {**os.environ, EXIT_WITH_PARENT_ENV: "1", "PYTHONUNBUFFERED": "1"}
        if spec.lock_memory:
            env[LOCK_MEMORY_ENV] = "1"
        self.popen = subprocess.Popen(
            [sys.executable, "-m", spec.module, *spec.args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env=env,
        )
        # Set at once, while the child is still starting Python: the DDS threads it creates later inherit both.
        # Refused (no right, a CPU not there), the run goes on, and ``refused`` says why.
        self.refused = [
            why
            for why in (
                set_fifo(self.popen.pid, spec.fifo_priority) if spec.fifo_priority > 0 else None,
                pin(self.popen.pid, spec.cpus) if spec.cpus else None,
            )
            if why is not None
        ]
        self._relay = threading.Thread(target=self._relay_output, name=f"output of {spec.name}", daemon=True)
        self._relay.start()

    def _relay_output(self) -> None:
        """Copy the process's output to the launcher's stderr, remembering its last error line."""
        for raw in self.popen.stdout:
            line = raw.decode(errors="replace")
            sys.stderr.write(line)
            sys.stderr.flush()
            if "[ERROR]" in line or ": error:" in line:
                self.last_error = line.strip()

    def why(self, *, wait_s: float = 1.0) -> str:
        """`` (its last error line: ...)`` once the process has ended and its output is read, or ""."""
        self._relay.join(timeout=wait_s)
        return f" (its last error line: {self.last_error})" if self.last_error else ""

    @property
    def name(self) -> str:
        return self.spec.name

    def exit_status(self) -> int | None:
        """The exit status if the process has ended (negative: killed by that signal), else None."""
        return self.popen.poll()


def first_dead(processes: list[NodeProcess]) -> NodeProcess | None:
    """The first process that has ended, if any."""
    return next((p for p in processes if p.exit_status() is not None), None)


def stop(processes: list[NodeProcess], *, grace_s: float = 5.0) -> dict[str, int]:
    """SIGTERM all of ``processes`` at once, SIGKILL after ``grace_s``; name -> status.

    SIGTERM, not SIGINT: every node process ends on either alike once its handler is set, but one still starting
    Python dies of SIGTERM silently, where SIGINT makes the interpreter print a KeyboardInterrupt traceback from
    its own start-up. Each signal goes with a SIGCONT, so that a stopped (frozen) process can end as cleanly as the
    others.
    """
    for sig in (signal.SIGTERM, signal.SIGKILL):
        alive = [p for p in processes if p.exit_status() is None]
        if not alive:
            break
        for p in alive:
            p.popen.send_signal(sig)
            p.popen.send_signal(signal.SIGCONT)
        deadline = time.monotonic() + grace_s
        while time.monotonic() < deadline and any(p.exit_status() is None for p in alive):
            time.sleep(0.02)
    for p in processes:
        p.popen.wait()
    return {p.name: p.popen.returncode for p in processes}


def describe_status(status: int) -> str:
    """``exit status 1`` or ``killed by SIGKILL`` for a Popen return code."""
    if status < 0:
        try:
            return f"killed by {signal.Signals(-status).name}"
        except ValueError:
            return f"killed by signal {-status}"
    return f"exit status {status}"
