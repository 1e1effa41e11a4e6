"""The launcher's summary arithmetic (pure functions, no ROS): timelines, timing figures, text."""

from __future__ import annotations

import numpy as np
import pytest

from colpitts_bringup.summary import format_text, summarize, timing_stats
from colpitts_core.cost import tss
from colpitts_core.run_record import RunRecord, changes, enable_timeline, gains_timeline


def _record(n: int = 6) -> RunRecord:
    rng = np.random.default_rng(0)
    gains = np.tile([0.1, 0.0, 2.0], (n, 1))
    gains[4:, 2] = 3.0
    enabled = np.array([False, False, True, True, True, False])[:n]
    return RunRecord(
        dt=0.5,
        delay_steps=0,
        master=rng.normal(size=(n + 1, 3)),
        slave=rng.normal(size=(n + 1, 3)),
        u=rng.normal(size=n) * enabled,
        enabled=enabled,
        gains=gains,
    )


def test_changes_lists_step_zero_and_every_switch():
    assert changes(np.array([1, 1, 2, 2, 1])).tolist() == [0, 2, 4]
    assert changes(np.zeros((3, 2))).tolist() == [0]
    assert changes(np.zeros(0)).tolist() == []


def test_timelines_and_enable_step():
    record = _record()
    assert record.enable_step == 2
    assert gains_timeline(record) == [
        {"step": 0, "t": 0.0, "k1": 0.1, "k2": 0.0, "k3": 2.0},
        {"step": 4, "t": 2.0, "k1": 0.1, "k2": 0.0, "k3": 3.0},
    ]
    assert [(e["step"], e["enabled"]) for e in enable_timeline(record)] == [(0, False), (2, True), (5, False)]


def test_summary_tss_is_the_cores_from_the_enable_step():
    record = _record()
    summary = summarize(record, stats={"rtf": 1.0}, layout="composed", bag="/x")
    assert summary["tss_after_enable"] == tss(record.master, record.slave, dt=0.5, start_step=2)
    assert summary["final_error_norm"] == pytest.approx(np.linalg.norm(record.master[-1] - record.slave[-1]))
    assert summary["bag"] == "/x" and summary["steps"] == 6 and summary["layout"] == "composed"
    never = RunRecord(
        dt=0.5,
        delay_steps=0,
        master=record.master,
        slave=record.slave,
        u=0 * record.u,
        enabled=np.zeros(6, dtype=bool),
        gains=record.gains,
    )
    assert summarize(never, stats={}, layout="separate", bag=None)["tss_after_enable"] is None
    assert "enable_step        -" in format_text(summarize(never, stats={}, layout="separate", bag=None))


def _deadlines(t0: float, h: float, rtf: float, n: int) -> np.ndarray:
    """Step k due at t0 + (k + 1) h / rtf, as the master logs it (NaN as fast as possible)."""
    return t0 + np.arange(1, n + 1) * h / rtf if rtf > 0 else np.full(n, np.nan)


def test_timing_counts_overruns_against_each_steps_deadline():
    # 4 steps of 1 ms at rtf 1 from t0 = 10 s; step k (S_{k+1}) due at 10 + (k + 1) ms.
    t0, h = 10.0, 1e-3
    released = t0 + h * np.array([0.0, 1.0, 2.0, 3.0])
    finished = t0 + h * np.array([0.5, 2.5, 2.9, 3.8])  # step 1 (S_2 at 2.5 ms) late, the others on time
    stats = timing_stats(released=released, deadline=_deadlines(t0, h, 1.0, 4), finished=finished, rtf=1.0)
    assert stats["overruns"] == 1 and stats["late_episodes"] == 1 and stats["caught_up"] is True
    assert stats["lateness_ms_max"] == pytest.approx(0.5)
    assert stats["latency_ms_p50"] == pytest.approx(np.median([0.5, 1.5, 0.9, 0.8]))
    assert stats["latency_ms_max"] == pytest.approx(1.5)
    assert stats["achieved_rate_hz"] == pytest.approx(4 / 3.8e-3)
    # At half speed the deadlines are twice as far apart: nothing late, every step early.
    slow = timing_stats(released=released, deadline=_deadlines(t0, h, 0.5, 4), finished=finished, rtf=0.5)
    assert slow["overruns"] == 0 and slow["late_episodes"] == 0 and slow["lateness_ms_max"] < 0
    fast = timing_stats(released=released, deadline=_deadlines(t0, h, 0.0, 4), finished=finished, rtf=0.0)
    assert fast["overruns"] is None and fast["late_episodes"] is None and fast["caught_up"] is None


def test_timing_counts_late_episodes_and_whether_the_run_caught_up():
    t0, h, n = 0.0, 1e-3, 8
    deadline = _deadlines(t0, h, 1.0, n)
    late = np.array([True, True, False, False, True, False, True, True])
    finished = deadline + np.where(late, 2e-4, -2e-4)
    stats = timing_stats(released=deadline - h, deadline=deadline, finished=finished, rtf=1.0)
    assert stats["overruns"] == 5 and stats["late_episodes"] == 3
    assert stats["caught_up"] is False  # the last step was late
    stats = timing_stats(released=deadline - h, deadline=deadline, finished=finished - late * 4e-4, rtf=1.0)
    assert stats["overruns"] == 0 and stats["caught_up"] is True


def test_a_diverged_run_has_null_error_figures_and_the_step():
    record = _record()
    record.slave[3, 0] = np.inf
    summary = summarize(record, stats={}, layout="composed", bag=None)
    assert summary["diverged_at_step"] == 3
    assert summary["tss_after_enable"] is None and summary["final_error_norm"] is None
    assert "diverged_at_step   3" in format_text(summary)
    assert summarize(_record(), stats={}, layout="composed", bag=None)["diverged_at_step"] is None
