"""The one model of a recorded run (``colpitts_core.run_record``) that the launcher's summary and the analysis share:
the enable step under a delay, the timelines by input step, the TSS from the enable step, divergence, bad shapes;
the same facts streamed a chunk at a time (``StreamingRunFacts``, ``cost.StreamingTSS``), to the bit."""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest

from colpitts_core.cost import PairwiseSum, StreamingTSS, squared_error_norms, tss
from colpitts_core.run_record import (
    RunRecord,
    StreamingRunFacts,
    enable_index,
    enable_timeline,
    gains_timeline,
    tss_after_enable,
)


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


def _chunks(rng: np.random.Generator, n: int) -> list[slice]:
    """0..n in slices of random lengths, single values among them."""
    cuts = np.unique(np.concatenate(([0, n], rng.integers(0, n + 1, int(rng.integers(0, 30))))))
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(cuts)]


def test_pairwise_sum_and_streaming_tss_equal_numpys_to_the_bit_in_any_chunks():
    rng = np.random.default_rng(5)
    # Lengths around numpy's block of 128 and its splits, and long ones (many levels of the tree).
    for n in (*range(1, 20), 127, 128, 129, 136, 255, 256, 257, 1000, 4097, 70_001):
        values = rng.random(n) ** 4 * 10.0 ** rng.integers(-6, 6, n)  # many magnitudes: the order shows
        total = PairwiseSum(n)
        for part in _chunks(rng, n):
            total.add(values[part])
        assert total.total == np.sum(values), n
        master, slave = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-8, 1, (n, 1))
        streamed = StreamingTSS(dt=1e-3, n_states=n)
        q = squared_error_norms(master, slave)
        for part in _chunks(rng, n):
            streamed.add(q[part])
        assert streamed.total == tss(master, slave, dt=1e-3), n
    with pytest.raises(ValueError, match="was given more"):
        PairwiseSum(2).add(np.ones(3))
    with pytest.raises(ValueError, match="has not been given them all"):
        PairwiseSum(2).total  # noqa: B018


def _random_run(rng: np.random.Generator, n: int) -> RunRecord:
    """A run of n steps: a delay, the controller on from a random step (or never), gains changed now and then,
    and sometimes a divergence."""
    delay = int(rng.integers(0, 4))
    steps = np.arange(n)
    on_from = int(rng.integers(delay, n + 3))  # at n or after: never on
    gains = np.tile([0.1, 0.0, 2.0], (n, 1))
    for change in rng.integers(0, n, 3):
        gains[change:, 2] = rng.random()
    slave = rng.normal(size=(n + 1, 3))
    if rng.random() < 0.2:
        slave[int(rng.integers(0, n + 1)), 1] = np.inf
    return RunRecord(
        dt=1e-3,
        delay_steps=delay,
        master=rng.normal(size=(n + 1, 3)),
        slave=slave,
        u=rng.normal(size=n),
        enabled=(steps >= on_from) & (rng.random(n) < 0.9 if rng.random() < 0.3 else True),  # switched off at times
        gains=gains,
    )


def test_streamed_facts_equal_the_whole_records_in_any_chunks_and_interleaving():
    rng = np.random.default_rng(9)
    for trial in range(60):
        record = _random_run(rng, int(rng.integers(1, 400)) if trial < 55 else 5000)
        streamed = StreamingRunFacts(dt=record.dt, n_steps=record.n_steps, delay_steps=record.delay_steps)
        # States and inputs in chunks, one kind or the other first at random, as three logs are read.
        state_parts, input_parts = _chunks(rng, record.n_steps + 1), _chunks(rng, record.n_steps)
        while state_parts or input_parts:
            if state_parts and (not input_parts or rng.random() < 0.5):
                part = state_parts.pop(0)
                streamed.add_states(record.master[part], record.slave[part])
            else:
                part = input_parts.pop(0)
                streamed.add_inputs(record.enabled[part], record.gains[part])
        facts = streamed.facts()
        assert facts.enable_step == record.enable_step
        assert facts.diverged_at_step == record.diverged_at_step
        assert facts.gains == gains_timeline(record) and facts.enable == enable_timeline(record)
        assert (facts.master_x0, facts.slave_x0) == (tuple(record.master[0]), tuple(record.slave[0]))
        if record.diverged_at_step is None:
            assert facts.tss_after_enable == tss_after_enable(record)  # None, or the same bits
            assert facts.final_error_norm == float(np.linalg.norm(record.error[-1]))
    with pytest.raises(ValueError, match="a run of 3 steps has 4 states and 3 inputs, given 0 and 0"):
        StreamingRunFacts(dt=1e-3, n_steps=3, delay_steps=0).facts()
