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
from colpitts_core.cost import tss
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
    counts = {t.name: t.message_count for t in read_metadata(bag).topics}
    assert all(counts[t] == len(steps[t]) for t in STEP_TOPICS)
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
