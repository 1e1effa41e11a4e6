"""The networked loop through the launcher, in both layouts, under the adaptive law: a transport delay, a slave off
its nominal parameters and seeded measurement noise give exactly the core's offline scheme, the law's estimates
included, and a bag of the run replays it (the paper's law under the same conditions in the node:
tests/test_controller_adaptive.py)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from node_processes import PRIVATE_DOMAIN

from colpitts_analysis.bag import open_bag
from colpitts_analysis.commands import report
from colpitts_analysis.run import extract_run
from colpitts_core.adaptive import adaptive_law
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.gains import PAPER_GAINS
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate

pytestmark = pytest.mark.ros

PAPER = PAPER_GAINS
MISMATCH = (0.05, 0.01, 0.025, -0.02, 0.0)
CONDITIONS = Conditions(delay_steps=2, slave_params=with_mismatch(PAPER_PARAMS, MISMATCH), noise_std=0.01, noise_seed=3)
SCENARIO = ("--rate", "100", "--duration", "6", "--enable-at", "2", "--rtf", "0")
OPTIONS = ("--delay-steps", "2", "--mismatch", ",".join(map(str, MISMATCH)), "--noise-std", "0.01", "--noise-seed", "3")
LAW = ("--law", "adaptive", "--adaptation-gain", "4")


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


@pytest.mark.parametrize("layout", ["composed", "separate"])
def test_a_delayed_mismatched_noisy_adaptive_run_is_the_offline_scheme_and_its_bag_replays_it(tmp_path, layout):
    states, bag = tmp_path / "states.npz", tmp_path / "bag"
    outputs = ("--json", "--save-states", str(states), "--record", str(bag))
    command = [sys.executable, "-m", "colpitts_bringup", *PRIVATE_DOMAIN, *SCENARIO, "--layout", layout]
    result = subprocess.run(
        [*command, *OPTIONS, *LAW, *outputs], capture_output=True, text=True, timeout=180, check=False
    )
    assert result.returncode == 0, result.stderr[-3000:]
    summary, saved = json.loads(result.stdout), np.load(states)
    scenario = Scenario(dt=0.01, t_final=6.0, enable_at=2.0, conditions=CONDITIONS, law=adaptive_law(4.0))
    offline = simulate(scenario, PAPER)
    assert summary["enable_step"] == 200 and summary["conditions"]["delay_steps"] == 2
    assert summary["law"] == {"name": "adaptive", "adaptation_gain": 4.0}
    # U_0..U_{k_on + d - 1} are 0; the first input of the law is applied d steps after the switch-on.
    assert np.flatnonzero(saved["u"])[0] == 202 and saved["enabled"][202] and not saved["enabled"][201]
    for name in ("master", "slave"):
        assert _relative(saved[name], getattr(offline, name)) <= 1e-9
    np.testing.assert_allclose(saved["u"], offline.u, rtol=1e-9, atol=1e-12)
    assert summary["tss_after_enable"] == pytest.approx(offline.tss, rel=1e-9)
    run = extract_run(open_bag(bag))
    # One estimates message per input the controller published: U_0 .. U_599 of the run, and those it computed from
    # the last states (beyond the run) as for /controller/u.
    assert run.law == adaptive_law(4.0) and np.array_equal(run.estimate_steps[:600], np.arange(600))
    assert _relative(run.estimates[:600], offline.estimates) <= 1e-9
    assert not np.array_equal(run.estimates[-1], PAPER_PARAMS.as_tuple()[:4])  # the law did adapt
    replayed = report(open_bag(bag))
    assert replayed["law"] == {"name": "adaptive", "adaptation_gain": 4.0} and replayed["incomplete"] is None
    assert replayed["conditions"]["slave_params"]["c"] == pytest.approx(20.5)
    assert replayed["conditions"]["noise_std"] == 0.01 and replayed["enable_step"] == 200
    assert replayed["offline"]["max_state_difference"] <= 1e-9 and replayed["not_trustworthy"] is None
    assert replayed["offline"]["max_estimate_difference"] <= 1e-9
    assert replayed["tss_after_enable"] == pytest.approx(offline.tss, rel=1e-9)
