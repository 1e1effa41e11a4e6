"""End to end: the launcher records a short as-fast-as-possible run; the bag holds every step; report = summary.

Every ring node publishes its first message only once its publishers have matched the recorder's subscriptions,
so the bag holds every step from 0: a missing first step, a gap or a missing end fails.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from node_processes import PRIVATE_DOMAIN
from rosbags.highlevel import AnyReader

from colpitts_analysis.bag import open_bag
from colpitts_analysis.commands import report
from colpitts_analysis.run import extract_run
from colpitts_core.cli_support import free_bytes
from colpitts_core.cost import tss
from colpitts_recorder.free_space import DEFAULT_MIN_FREE_SPACE
from colpitts_recorder.metadata import read_metadata

pytestmark = pytest.mark.ros

STEP_TOPICS = ("/master/state", "/slave/state", "/controller/u")


@pytest.fixture(scope="module", params=("composed", "separate"))
def run(request, tmp_path_factory):
    bag = tmp_path_factory.mktemp(f"launch_{request.param}") / "run"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "colpitts_bringup",
            *PRIVATE_DOMAIN,
            "--duration",
            "1.5",
            "--enable-at",
            "0.5",
            "--rtf",
            "0",
            "--record",
            str(bag),
            "--json",
            "--layout",
            request.param,
            # One of the two bags split as rosbag2 does (0.5 s of log time per file): read as one all the same.
            *(("--max-bag-duration", "0.5") if request.param == "separate" else ()),
        ],
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    steps: dict[str, list[int]] = {t: [] for t in STEP_TOPICS}
    with AnyReader([bag]) as reader:
        for connection, _, raw in reader.messages():
            if connection.topic in steps:
                steps[connection.topic].append(reader.deserialize(raw, connection.msgtype).step)
    return bag, json.loads(result.stdout), {t: sorted(s) for t, s in steps.items()}


def test_every_published_step_is_in_the_bag(run):
    bag, summary, steps = run
    n = summary["steps"]
    for topic in STEP_TOPICS:
        recorded = steps[topic]
        assert recorded, f"{topic}: nothing recorded"
        assert recorded[0] == 0, f"{topic}: starts at step {recorded[0]}"
        assert len(set(recorded)) == len(recorded), f"{topic}: a step recorded twice"
        assert recorded == list(range(recorded[-1] + 1)), f"{topic}: a gap"
        assert recorded[-1] >= (n if topic != "/controller/u" else n - 1), f"{topic}: the end is missing"
    metadata = read_metadata(bag)
    counts = {t.name: t.message_count for t in metadata.topics}
    assert all(counts[t] == len(steps[t]) for t in STEP_TOPICS)
    # The separate layout's bag was split (1.5 s of log time, 0.5 s per file).
    assert (len(metadata.relative_file_paths) > 1) == bag.parent.name.startswith("launch_separate")
    assert steps["/master/state"][: n + 1] == list(range(n + 1))


def test_report_matches_the_run_summary_and_the_offline_simulator(run):
    bag, summary, _ = run
    result = report(open_bag(bag))
    assert result["damaged"] is None
    assert result["enable_step"] == summary["enable_step"]
    # The slave may publish a step past N (the ring runs ahead); compare over the summary's N steps.
    recorded = extract_run(open_bag(bag))
    last = summary["steps"] - int(recorded.steps[0])
    over_n = tss(
        recorded.master[: last + 1],
        recorded.slave[: last + 1],
        dt=recorded.dt,
        start_step=summary["enable_step"] - int(recorded.steps[0]),
    )
    assert over_n == pytest.approx(summary["tss_after_enable"], rel=1e-12)
    assert result["offline"]["max_state_difference"] == 0.0


@pytest.fixture
def nearly_full_disk(tmp_path):
    """A small tmpfs (root only) filled to 100 KB above the recorder's free-space margin; unmounted after."""
    disk = tmp_path / "disk"
    disk.mkdir()
    size = DEFAULT_MIN_FREE_SPACE + 2 * 2**20
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(disk)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    try:
        (disk / "filler").write_bytes(b"\0" * (free_bytes(disk) - DEFAULT_MIN_FREE_SPACE - 100 * 1024))
        yield disk
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def test_a_bag_disk_that_fills_ends_the_run_cleanly_in_one_line_naming_it(nearly_full_disk):
    bag = nearly_full_disk / "bag"
    result = subprocess.run(
        [
            *(sys.executable, "-m", "colpitts_bringup", *PRIVATE_DOMAIN),
            *("--duration", "30", "--rtf", "0", "--enable-at", "1", "--record", str(bag)),
        ],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr[-2000:]
    line = result.stderr.strip().splitlines()[-1]  # was: exit 2, "refused its parameters"
    assert line.startswith(f"colpitts_bringup: error: node colpitts_recorder stopped recording: the disk of {bag} ")
    assert f"(mounted on {nearly_full_disk}) has 6" in line and "MiB free, below the recorder's margin of 64.0" in line
    # The bag is finished (metadata.yaml, a complete .mcap) and says why it ends early; report says INCOMPLETE.
    bag_report = report(open_bag(bag))
    assert bag_report["damaged"] is None
    assert bag_report["incomplete"][0].startswith("the recorder stopped early: the disk of")
