"""Starting and stopping a ROS node (or any command) as a separate process, for the integration tests."""

from __future__ import annotations

import signal
import subprocess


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
