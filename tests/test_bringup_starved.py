"""A reader process stopped for seconds mid-run (SIGSTOP, as a CPU-starved recorder is in effect) loses nothing: once
it runs again it gets every message it missed, and the run ends whole.

With Fast DDS's default shared-memory health check (1 s) the writers declared the stopped recorder's port dead and
unlinked it from /dev/shm within the stop, every time; whether they found the port the recorder made anew once it ran
again was a race, and in some runs no message reached the recorder for the rest of the run
(colpitts_graph/fastdds_profiles.xml). The test checks the outcome (a whole bag, exit 0) and, since the outcome was
lost only in some runs, the port itself: the files of the recorder's ports are still there when it runs again.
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

SHM = Path("/dev/shm")

pytestmark = pytest.mark.ros

STOP_S = 4.0  # four times the default health check; the run's 10,000-sample histories last 10 s at 1 kHz
RING_TOPICS = ("/master/state", "/slave/state", "/controller/u", "/clock")


def shm_ports(pid: int) -> dict[str, int]:
    """The Fast DDS shared-memory port files that process ``pid`` maps: name -> inode."""
    ports = {}
    for line in Path(f"/proc/{pid}/maps").read_text().splitlines():
        fields = line.split(maxsplit=5)
        if len(fields) == 6 and fields[5].startswith(str(SHM / "fastrtps_port")):
            ports[Path(fields[5].removesuffix(" (deleted)")).name] = int(fields[4])
    return ports


def present(ports: dict[str, int]) -> dict[str, int]:
    """Of ``ports`` (name -> inode), those still in /dev/shm as the same file."""
    return {
        name: inode for name, inode in ports.items() if (SHM / name).exists() and (SHM / name).stat().st_ino == inode
    }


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
        ports = shm_ports(recorder)
        os.kill(recorder, signal.SIGSTOP)
        time.sleep(STOP_S)
        kept = present(ports)
        os.kill(recorder, signal.SIGCONT)
        stdout, _ = launcher.communicate(timeout=180)
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
    assert ports and kept == ports, f"the recorder's shared-memory ports {ports}; left when it ran again: {kept}"
    assert launcher.returncode == 0, log.read_text()[-3000:]
    steps = json.loads(stdout)["steps"]
    counts = {topic.name: topic.message_count for topic in read_metadata(bag).topics}
    assert all(counts[topic] >= steps for topic in RING_TOPICS), counts
