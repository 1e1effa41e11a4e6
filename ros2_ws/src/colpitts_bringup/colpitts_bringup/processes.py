"""The processes of a run (a node, or a container of nodes, each): start as ``python -m <module> ...``, watch, stop.

Children start in their own session, so a Ctrl-C at the terminal reaches the
launcher only and the launcher decides the order of shutdown (the recorder
last, so that it sees every message). Their stdout goes to the launcher's
stderr: the launcher's stdout carries only the summary.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass

from colpitts_graph.interrupt import EXIT_WITH_PARENT_ENV


@dataclass(frozen=True)
class NodeSpec:
    """One process: its name, the module run with ``python -m``, its arguments and the ROS nodes it holds."""

    name: str
    module: str
    args: tuple[str, ...] = ()
    fifo_priority: int = 0  # > 0: run under SCHED_FIFO at this priority (real-time runs on a busy machine)
    nodes: tuple[str, ...] = ()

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
        self.popen = subprocess.Popen(
            [sys.executable, "-m", spec.module, *spec.args],
            stdout=sys.stderr,
            start_new_session=True,
            env={**os.environ, EXIT_WITH_PARENT_ENV: "1"},  # if the launcher is killed, its nodes go too
        )
        if spec.fifo_priority > 0:
            # Set at once, while the child is still starting Python: the DDS threads it creates later inherit it.
            os.sched_setscheduler(self.popen.pid, os.SCHED_FIFO, os.sched_param(spec.fifo_priority))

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
    """SIGINT all of ``processes`` at once, SIGTERM after ``grace_s``, SIGKILL after another; name -> status.

    Each signal goes with a SIGCONT, so that a stopped (frozen) process can end as cleanly as the others.
    """
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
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
