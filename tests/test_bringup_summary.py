"""The launcher's summary arithmetic (no ROS): timelines, timing figures given in chunks, latency percentiles, text."""

from __future__ import annotations

import numpy as np
import pytest

from colpitts_bringup.latency import LatencyHistogram
from colpitts_bringup.orchestration import realtime_record
from colpitts_bringup.summary import StreamingTiming, format_text, summarize
from colpitts_core.cost import tss
from colpitts_core.run_record import RunFacts, RunRecord, StreamingRunFacts, changes, enable_timeline, gains_timeline
from colpitts_graph.realtime import Observed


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


def _facts(record: RunRecord) -> RunFacts:
    """The facts of a whole ``record`` as the launcher streams them."""
    streamed = StreamingRunFacts(dt=record.dt, n_steps=record.n_steps, delay_steps=record.delay_steps)
    streamed.add_states(record.master, record.slave)
    streamed.add_inputs(record.enabled, record.gains)
    return streamed.facts()


def timing_stats(*, released: np.ndarray, deadline: np.ndarray, finished: np.ndarray, rtf: float, chunk: int) -> dict:
    """``StreamingTiming``'s figures of the steps given ``chunk`` at a time."""
    timing = StreamingTiming(rtf=rtf)
    for start in range(0, len(finished), chunk):
        part = slice(start, start + chunk)
        timing.add(released=released[part], deadline=deadline[part], finished=finished[part])
    return timing.stats()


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
    summary = summarize(_facts(record), stats={"rtf": 1.0}, layout="composed", bag="/x")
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
    assert summarize(_facts(never), stats={}, layout="separate", bag=None)["tss_after_enable"] is None
    assert "enable_step        -" in format_text(summarize(_facts(never), stats={}, layout="separate", bag=None))


def _deadlines(t0: float, h: float, rtf: float, n: int) -> np.ndarray:
    """Step k due at t0 + (k + 1) h / rtf, as the master logs it (NaN as fast as possible)."""
    return t0 + np.arange(1, n + 1) * h / rtf if rtf > 0 else np.full(n, np.nan)


@pytest.mark.parametrize("chunk", [1, 3, 100])
def test_timing_counts_overruns_against_each_steps_deadline(chunk):
    # 4 steps of 1 ms at rtf 1 from t0 = 10 s; step k (S_{k+1}) due at 10 + (k + 1) ms.
    t0, h = 10.0, 1e-3
    released = t0 + h * np.array([0.0, 1.0, 2.0, 3.0])
    finished = t0 + h * np.array([0.5, 2.5, 2.9, 3.8])  # step 1 (S_2 at 2.5 ms) late, the others on time
    stats = timing_stats(released=released, deadline=_deadlines(t0, h, 1.0, 4), finished=finished, rtf=1.0, chunk=chunk)
    assert stats["overruns"] == 1 and stats["late_episodes"] == 1 and stats["caught_up"] is True
    assert stats["lateness_ms_max"] == pytest.approx(0.5)
    assert stats["latency_ms_p50"] == pytest.approx(np.median([0.5, 1.5, 0.9, 0.8]))
    assert stats["latency_ms_max"] == pytest.approx(1.5)
    assert stats["achieved_rate_hz"] == pytest.approx(4 / 3.8e-3)
    # At half speed the deadlines are twice as far apart: nothing late, every step early.
    slow = timing_stats(released=released, deadline=_deadlines(t0, h, 0.5, 4), finished=finished, rtf=0.5, chunk=chunk)
    assert slow["overruns"] == 0 and slow["late_episodes"] == 0 and slow["lateness_ms_max"] < 0
    fast = timing_stats(released=released, deadline=_deadlines(t0, h, 0.0, 4), finished=finished, rtf=0.0, chunk=chunk)
    assert fast["overruns"] is None and fast["late_episodes"] is None and fast["caught_up"] is None


@pytest.mark.parametrize("chunk", [1, 3, 100])
def test_timing_counts_late_episodes_and_whether_the_run_caught_up(chunk):
    t0, h, n = 0.0, 1e-3, 8
    deadline = _deadlines(t0, h, 1.0, n)
    late = np.array([True, True, False, False, True, False, True, True])
    finished = deadline + np.where(late, 2e-4, -2e-4)
    stats = timing_stats(released=deadline - h, deadline=deadline, finished=finished, rtf=1.0, chunk=chunk)
    assert stats["overruns"] == 5 and stats["late_episodes"] == 3
    assert stats["caught_up"] is False  # the last step was late
    stats = timing_stats(
        released=deadline - h, deadline=deadline, finished=finished - late * 4e-4, rtf=1.0, chunk=chunk
    )
    assert stats["overruns"] == 0 and stats["caught_up"] is True


def test_latency_percentiles_are_numpys_to_half_a_microsecond_below_65_ms_and_2e_16_relative_above():
    rng = np.random.default_rng(7)
    for n in (1, 2, 5, 1000, 60_000):
        # Mostly tenths of a millisecond, a tail of tens of ms and a few of seconds: both kinds of bin.
        latency_ms = np.concatenate([rng.lognormal(-1.5, 1.0, n), rng.uniform(20.0, 3000.0, n // 50 + 1)])
        latency_ms[: n // 10] *= -1  # under a delay the slave may finish a step before its M_k was released
        histogram = LatencyHistogram()
        for part in np.array_split(latency_ms, 7):
            histogram.add(part)
        for q in (0, 1, 50, 90, 99, 99.9, 100):
            expected = np.percentile(latency_ms, q)
            resolution = 0.5e-3 + (2**-16 * abs(expected) if abs(expected) >= 65.536 else 0.0)
            assert abs(histogram.percentile(q) - expected) <= resolution * (1 + 1e-9), (n, q)
    assert LatencyHistogram().percentile(50) is None
    with pytest.raises(ValueError, match="a latency must be finite, got nan ms"):
        LatencyHistogram().add(np.array([0.3, np.nan]))


def test_streamed_timing_equals_the_whole_arrays_figures_for_any_chunking():
    rng = np.random.default_rng(11)
    n, h = 5000, 1e-3
    released = 50.0 + h * np.arange(n) - 10 * h  # released --lead 10 steps early
    deadline = 50.0 + h * np.arange(1, n + 1)
    finished = deadline - 5e-4 + rng.exponential(2e-4, n) * (rng.random(n) < 0.05) * 20  # a few late steps
    latency = 1e3 * (finished - released)
    late = finished > deadline
    for chunk in (1, 7, 1024, n):
        stats = timing_stats(released=released, deadline=deadline, finished=finished, rtf=1.0, chunk=chunk)
        assert stats["overruns"] == np.count_nonzero(late) > 0
        assert stats["late_episodes"] == int(late[0]) + np.count_nonzero(late[1:] & ~late[:-1])
        assert stats["lateness_ms_max"] == float(1e3 * np.max(finished - deadline))
        assert stats["caught_up"] == (not late[-1])
        assert stats["achieved_rate_hz"] == n / float(finished[-1] - released[0])
        assert stats["latency_ms_max"] == float(latency.max())
        for key, q in (("latency_ms_p50", 50), ("latency_ms_p99", 99)):
            assert abs(stats[key] - np.percentile(latency, q)) <= 0.5e-3


def test_a_diverged_run_has_null_error_figures_and_the_step():
    record = _record()
    record.slave[3, 0] = np.inf
    summary = summarize(_facts(record), stats={}, layout="composed", bag=None)
    assert summary["diverged_at_step"] == 3
    assert summary["tss_after_enable"] is None and summary["final_error_norm"] is None
    assert "diverged_at_step   3" in format_text(summary)
    assert summarize(_facts(_record()), stats={}, layout="composed", bag=None)["diverged_at_step"] is None


def test_the_text_states_each_process_s_real_time_setup_and_what_was_refused():
    observed = {"launcher": Observed(19, (0,), 0), "container c (m, s, k)": Observed(20, (1,), 150 * 1024)}
    refused = ["node colpitts_recorder: SCHED_FIFO 18 refused: Operation not permitted"]
    summary = summarize(_facts(_record()), stats={}, layout="composed", bag=None)
    asked = "SCHED_FIFO 20 (the composed layout's default in real time)"
    text = format_text(summary | {"realtime": realtime_record(observed, refused, asked=asked)})
    assert "ring priority      SCHED_FIFO 20 (the composed layout's default in real time)" in text
    assert "real-time setup    launcher: SCHED_FIFO 19, memory not locked, CPU 0" in text
    assert "real-time setup    container c (m, s, k): SCHED_FIFO 20, memory locked (150 MiB), CPU 1" in text
    assert "not applied        node colpitts_recorder: SCHED_FIFO 18 refused: Operation not permitted" in text
    assert "real-time setup" not in format_text(summary)  # a summary without one (as fast as possible) says none
