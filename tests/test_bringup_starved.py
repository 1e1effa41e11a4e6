"""A reader process stopped for seconds mid-run (SIGSTOP, as a CPU-starved recorder is in effect) loses nothing: once
it runs again it gets every message it missed, and the run ends whole.

With Fast DDS's shared-memory health check (1 s) the writers declared a stopped recorder's port dead and unlinked it
from /dev/shm within the stop, every time; whether they found the port the recorder made anew once it ran again was
a race, and in some runs no message reached the recorder for the rest of the run. The recorder now takes user data on
UDP only (colpitts_graph.dds_profile.udp_user_data_profile), so it has no such port. The test checks the outcome (a
whole bag, exit 0) and, since the outcome was lost only in some runs, the cause itself: while the ring runs, the
recorder listens on no shared-memory port a writer could unlink.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from node_processes import PRIVATE_DOMAIN, children, cmdline

from colpitts_recorder.metadata import read_metadata

pytestmark = pytest.mark.ros

STOP_S = 4.0  # four times the default health check; the run's 10,000-sample histories last 10 s at 1 kHz
RING_TOPICS = ("/master/state", "/slave/state", "/controller/u", "/clock")


def shm_listening_ports(pid: int) -> list[int]:
    """The Fast DDS shared-memory ports that process ``pid`` listens on: Fast DDS names each port's listening thread
    ``dds.shm.<port>`` (a process also maps the ports of those it writes to; those are not its own)."""
    names = (task.joinpath("comm").read_text().strip() for task in Path(f"/proc/{pid}/task").iterdir())
    return sorted(int(name.removeprefix("dds.shm.")) for name in names if name.removeprefix("dds.shm.").isdigit())


def test_a_recorder_stopped_for_seconds_mid_run_still_gets_every_message(tmp_path):
    bag, log = tmp_path / "bag", tmp_path / "launcher.err"
    with log.open("w") as stderr:
        launcher = subprocess.Popen(
            [
                *(sys.executable, "-m", "colpitts_bringup", *PRIVATE_DOMAIN, "--duration", "7", "--rtf", "1"),
                *("--enable-at", "1", "--layout", "composed", "--record", str(bag), "--json"),
            ],
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
        )
    try:
        deadline = time.monotonic() + 120
        while "started: h =" not in log.read_text():  # the master's line: the ring runs
            assert launcher.poll() is None and time.monotonic() < deadline, log.read_text()[-3000:]
            time.sleep(0.05)
        recorder = next(pid for pid in children(launcher.pid) if "colpitts_recorder" in cmdline(pid))
        ports = shm_listening_ports(recorder)
        os.kill(recorder, signal.SIGSTOP)
        time.sleep(STOP_S)
        os.kill(recorder, signal.SIGCONT)
        stdout, _ = launcher.communicate(timeout=180)
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
    assert ports == [], f"the recorder listens on shared-memory ports {ports}"
    assert launcher.returncode == 0, log.read_text()[-3000:]
    steps = json.loads(stdout)["steps"]
    counts = {topic.name: topic.message_count for topic in read_metadata(bag).topics}
    assert all(counts[topic] >= steps for topic in RING_TOPICS), counts
