"""The networked loop through the launcher, in both layouts: a transport delay, a slave off its nominal parameters
and seeded measurement noise give exactly the core's offline scheme, and a bag of the run replays it."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from node_processes import PRIVATE_DOMAIN

from colpitts_analysis.bag import open_bag
from colpitts_analysis.commands import report
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.gains import PAPER_GAINS
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate

pytestmark = pytest.mark.ros

PAPER = PAPER_GAINS
MISMATCH = (0.0, 0.01, 0.025, -0.02, 0.0)
CONDITIONS = Conditions(delay_steps=2, slave_params=with_mismatch(PAPER_PARAMS, MISMATCH), noise_std=0.01, noise_seed=3)
SCENARIO = ("--rate", "100", "--duration", "6", "--enable-at", "2", "--rtf", "0")
OPTIONS = ("--delay-steps", "2", "--mismatch", ",".join(map(str, MISMATCH)), "--noise-std", "0.01", "--noise-seed", "3")


@pytest.mark.parametrize("layout", ["composed", "separate"])
def test_a_delayed_mismatched_noisy_run_is_the_offline_scheme_and_its_bag_replays_it(tmp_path, layout):
    states, bag = tmp_path / "states.npz", tmp_path / "bag"
    outputs = ("--json", "--save-states", str(states), "--record", str(bag))
    result = subprocess.run(
        [sys.executable, "-m", "colpitts_bringup", *PRIVATE_DOMAIN, *SCENARIO, "--layout", layout, *OPTIONS, *outputs],
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    summary, saved = json.loads(result.stdout), np.load(states)
    offline = simulate(Scenario(dt=0.01, t_final=6.0, enable_at=2.0, conditions=CONDITIONS), PAPER)
    assert summary["enable_step"] == 200 and summary["conditions"]["delay_steps"] == 2
    # U_0..U_{k_on + d - 1} are 0; the first input of the law is applied d steps after the switch-on.
    assert np.flatnonzero(saved["u"])[0] == 202 and saved["enabled"][202] and not saved["enabled"][201]
    for name in ("master", "slave"):
        assert (
            np.max(np.abs(saved[name] - getattr(offline, name)) / np.maximum(1.0, np.abs(getattr(offline, name))))
            <= 1e-9
        )
    np.testing.assert_allclose(saved["u"], offline.u, rtol=1e-9, atol=1e-12)
    assert summary["tss_after_enable"] == pytest.approx(offline.tss, rel=1e-9)
    replayed = report(open_bag(bag))
    assert replayed["conditions"]["slave_params"]["c"] == pytest.approx(20.5)
    assert replayed["conditions"]["noise_std"] == 0.01 and replayed["enable_step"] == 200
    assert replayed["offline"]["max_state_difference"] <= 1e-9 and replayed["not_trustworthy"] is None
    assert replayed["tss_after_enable"] == pytest.approx(offline.tss, rel=1e-9)
