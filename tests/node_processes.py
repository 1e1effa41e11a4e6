"""Starting and stopping a ROS node (or any command) as a separate process, for the integration tests."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rclpy.node import Node


def start(command: list[str], *, output: int = subprocess.DEVNULL) -> subprocess.Popen:
    """Start ``command`` with no stdin; stdout and stderr go to ``output`` (e.g. ``subprocess.PIPE``)."""
    return subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=output, stderr=subprocess.STDOUT)


def stop(process: subprocess.Popen) -> None:
    """SIGINT (a clean ROS shutdown), then SIGKILL if the process is still there after 10 s."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@contextmanager
def parameter_node(client: Node, command: list[str], name: str, *, timeout_s: float) -> Iterator[str]:
    """Run the node ``name`` as ``command`` (``start``); yields ``name`` once ``client`` sees its parameter services,
    stops it after."""
    from colpitts_graph.params import wait_for_node_parameters  # here, not at import: most users need no rclpy

    process = start(command)  # its output to /dev/null: a pipe nobody reads would block a node that logs much
    try:
        wait_for_node_parameters(client, target=name, timeout_s=timeout_s)
        yield name
    finally:
        stop(process)


def children(pid: int) -> list[int]:
    """The pids of the direct children of ``pid``."""
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def cmdline(pid: int) -> str:
    """The command line of ``pid`` (empty once it is gone)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except FileNotFoundError:
        return ""


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").exists() and Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"


def wait_until_it_catches(pid: int, sig: signal.Signals, *, timeout_s: float = 60.0) -> None:
    """Return once ``pid`` has a handler for ``sig`` (/proc's SigCgt mask): e.g. SIGTERM, which Python itself does
    not catch, once an entry point's first line (``interrupt.exit_on_interrupt``) has run."""
    deadline = time.monotonic() + timeout_s
    while True:
        status = Path(f"/proc/{pid}/status").read_text()
        caught = int(next(line for line in status.splitlines() if line.startswith("SigCgt:")).split()[1], 16)
        if caught >> (sig - 1) & 1:
            return
        assert time.monotonic() < deadline, f"process {pid} did not catch {sig.name} in {timeout_s} s"
        time.sleep(0.005)


# Each test session has its own ROS_DOMAIN_ID (conftest.py): no other graph can be on it, so a launcher need not look
# for one for the default 3.5 s; the tests of that look (test_bringup_integrity.py) run with the default.
PRIVATE_DOMAIN = ("--discovery-window", "0.5")


def start_long_run(log: Path, layout: str, *extra: str) -> tuple[subprocess.Popen, dict[int, str]]:
    """A long real-time run; returns once the master has started, with the node processes (pid -> command)."""
    with log.open("w") as stderr:
        launcher = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "colpitts_bringup",
                "--duration",
                "600",
                "--rtf",
                "1",
                "--enable-at",
                "1",
                "--layout",
                layout,
                *PRIVATE_DOMAIN,
                *extra,
            ],
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
        )
    deadline = time.monotonic() + 120
    while "started: h =" not in log.read_text():  # the master's log line: the run is on
        assert launcher.poll() is None, log.read_text()[-3000:]
        assert time.monotonic() < deadline, "the run did not start"
        time.sleep(0.1)
    return launcher, {pid: cmdline(pid) for pid in children(launcher.pid)}


@contextmanager
def long_run(log: Path, layout: str, *extra: str) -> Iterator[tuple[subprocess.Popen, dict[int, str]]]:
    """``start_long_run`` for a ``with`` block; on leaving it the launcher is killed if it still runs (a failed
    test's run must not go on)."""
    launcher, children = start_long_run(log, layout, *extra)
    try:
        yield launcher, children
    finally:
        if launcher.poll() is None:
            launcher.kill()
