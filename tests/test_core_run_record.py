"""The one model of a recorded run (``colpitts_core.run_record``) that the launcher's summary and the analysis share:
the enable step under a delay, the timelines by input step, the TSS from the enable step, divergence, bad shapes."""

from __future__ import annotations

import re

import numpy as np
import pytest

from colpitts_core.cost import tss
from colpitts_core.run_record import RunRecord, enable_index, enable_timeline, gains_timeline, tss_after_enable


def _record(**changes) -> RunRecord:
    """States of steps 10..16, inputs of steps 8..15 (from before the states, as a bag may start), on from step 12."""
    rng = np.random.default_rng(0)
    control_steps = np.arange(8, 16)
    gains = np.tile([0.1, 0.0, 2.0], (8, 1))
    gains[control_steps >= 14, 2] = 3.0
    fields = {
        "dt": 0.5,
        "delay_steps": 1,
        "master": rng.normal(size=(7, 3)),
        "slave": rng.normal(size=(7, 3)),
        "u": rng.normal(size=8),
        "enabled": control_steps >= 12,
        "gains": gains,
        "first_step": 10,
        "control_steps": control_steps,
    }
    return RunRecord(**(fields | changes))


def test_the_facts_are_counted_in_steps_from_the_first_state_and_the_inputs_steps():
    record = _record()
    assert record.n_steps == 6 and record.steps.tolist() == list(range(10, 17))
    assert record.t.tolist() == [0.5 * k for k in range(10, 17)]  # by default step * dt
    assert record.enable_step == 11  # the first enabled input (step 12) came from the states of step 12 - d
    assert enable_index(record) == 1
    assert tss_after_enable(record) == tss(record.master, record.slave, dt=0.5, start_step=1)
    assert gains_timeline(record) == [
        {"step": 8, "t": 4.0, "k1": 0.1, "k2": 0.0, "k3": 2.0},
        {"step": 14, "t": 7.0, "k1": 0.1, "k2": 0.0, "k3": 3.0},
    ]
    assert enable_timeline(record) == [{"step": 8, "t": 4.0, "enabled": False}, {"step": 12, "t": 6.0, "enabled": True}]


def test_an_enable_step_outside_the_states_gives_no_tss():
    before = _record(first_step=12, control_steps=np.arange(8, 16) + 2)  # on from input 14: k_on = 13, state index 1
    assert before.enable_step == 13 and enable_index(before) == 1
    late = _record(enabled=np.arange(8, 16) >= 15, first_step=5, control_steps=np.arange(8, 16) + 8)  # k_on = 22
    assert late.enable_step == 22 and enable_index(late) is None and tss_after_enable(late) is None
    never = _record(enabled=np.zeros(8, dtype=bool))
    assert never.enable_step is None and tss_after_enable(never) is None


def test_divergence_is_named_by_its_step():
    record = _record()
    assert record.diverged_at_step is None
    record.slave[3, 0] = np.inf
    assert record.diverged_at_step == 13


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"dt": 0.0}, "dt must be finite and > 0"),
        ({"dt": True}, "dt must be finite and > 0, got True"),
        ({"delay_steps": -1}, "a run's delay_steps must be >= 0, got -1"),
        ({"delay_steps": True}, "a run's delay_steps must be an integer, got True"),
        ({"slave": np.zeros((6, 3))}, "master and slave must be states of shape (N+1, 3)"),
        ({"gains": np.zeros((8, 2))}, "gains must have shape (8, 3)"),
        ({"control_steps": np.arange(7)}, "control_steps must have shape (8,)"),
        ({"t": np.zeros(6)}, "t must have shape (7,)"),
    ],
)
def test_a_record_of_inconsistent_shapes_is_refused(changes, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        _record(**changes)
