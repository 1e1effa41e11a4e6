"""The analysis verbs as functions: ``info``, ``report``, ``export`` return plain dicts (JSON-ready).

Each works on an opened ``Bag``; on a damaged bag it uses the readable part
and puts the reason in ``damaged``. ``info`` and ``report`` also say what the
recording says of itself (``recording``: messages without a valid time, an
early stop, a recovery and its losses) and, for a synchronisation run, whether
the bag holds less than the run stated (``incomplete``).
"""

from __future__ import annotations

import array
import csv
import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from colpitts_analysis import metrics
from colpitts_analysis.bag import Bag, BagError
from colpitts_analysis.figures import write_figures
from colpitts_analysis.run import BagRun, extract_run, gain_events, graph_topic
from colpitts_core.condition_options import conditions_record
from colpitts_core.run_record import tss_after_enable
from colpitts_graph.topics import CONTROL_TOPIC, ESTIMATES_TOPIC, MASTER_NODE, MASTER_STATE_TOPIC, SLAVE_STATE_TOPIC
from colpitts_recorder.metadata import RECOVERED_KEY, STOPPED_EARLY_KEY, UNPLACED_KEY


def _json_entry(bag: Bag, key: str) -> Any:
    """A JSON value of the bag's ``custom_data``; the raw text if it is not JSON."""
    text = bag.metadata.custom_data.get(key)
    if text is None:
        return None
    try:
        return json.loads(text)
    except ValueError:
        return text


def recording(bag: Bag) -> dict[str, Any]:
    """What the bag says of its recording (``custom_data``): messages logged at the latest /clock for want of a
    valid time (topic -> count), why the recorder stopped early, and a recovery: its sources, lost chunks and
    problems, and ``lossless``."""
    recovered = _json_entry(bag, RECOVERED_KEY)
    if recovered is not None:
        if not isinstance(recovered, dict):
            recovered = {"from": [], "lost_chunks": [], "problems": [f"unreadable recovery record {recovered!r}"]}
        recovered["lossless"] = not recovered.get("lost_chunks") and not recovered.get("problems")
    return {
        "unplaced": _json_entry(bag, UNPLACED_KEY),
        "stopped_early": bag.metadata.custom_data.get(STOPPED_EARLY_KEY),
        "recovered": recovered,
    }


def incomplete(bag: Bag, run: BagRun | None) -> list[str]:
    """Why the bag holds less of the run than the run stated: an early stop of the recorder, and for a
    synchronisation run states that do not cover steps 0..N of the master's ``steps`` N (run_parameters) and
    control inputs missing of U_0..U_{N-1}, and under the adaptive law their estimates."""
    reasons = []
    stopped = bag.metadata.custom_data.get(STOPPED_EARLY_KEY)
    if stopped:
        reasons.append(f"the recorder stopped early: {stopped}")
    if run is None or run.stated_steps is None:
        return reasons
    n = run.stated_steps
    first, last = run.first_step, run.first_step + run.n_steps
    master = graph_topic(bag, MASTER_NODE)
    if first > 0 or last < n:
        reasons.append(f"the bag holds steps {first}..{last} of the run's 0..{n} (steps = {n} of {master})")
    control_topic = graph_topic(bag, CONTROL_TOPIC)
    if control_topic in bag.topics:
        held = np.unique(run.control_steps)
        missing = n - int(np.count_nonzero((held >= 0) & (held < n)))
        if missing:
            reasons.append(f"{control_topic} lacks {missing} of the run's {n} control inputs U_0..U_{n - 1}")
    if run.law.is_adaptive:
        held = run.estimate_steps
        missing = n - int(np.count_nonzero((held >= 0) & (held < n)))
        if missing:
            reasons.append(
                f"{graph_topic(bag, ESTIMATES_TOPIC)} lacks {missing} of the estimates of the run's {n} control inputs"
            )
    return reasons


def _run_facts(run: BagRun) -> dict[str, Any]:
    k_on = run.enable_step
    return {
        "first_step": int(run.steps[0]),
        "steps": run.n_steps,
        "dt": run.dt,
        "enable_step": k_on,
        "enable_t": None if k_on is None else k_on * run.dt,
        "gain_changes": run.gain_changes(),
        "law": run.law.record(),
        "adaptation_gain_changes": run.adaptation_gain_changes(),
        "notes": run.notes,
    }


def info(bag: Bag) -> dict[str, Any]:
    """Topics, types, counts, duration, rates, and (for a synchronisation run) steps, enable step, gains."""
    duration_s = bag.duration_ns * 1e-9
    topics = [
        {
            "name": t.name,
            "type": t.type,
            "count": t.count,
            "rate_hz": (t.count - 1) / duration_s if duration_s > 0 and t.count > 1 else None,
        }
        for t in bag.topics.values()
    ]
    run = None
    state_topics = (graph_topic(bag, MASTER_STATE_TOPIC), graph_topic(bag, SLAVE_STATE_TOPIC))
    if all(bag.topics.get(t) and bag.topics[t].count for t in state_topics):
        run = extract_run(bag)
    return {
        "bag": str(bag.path),
        "storage": bag.metadata.storage_identifier,
        "files": [path.name for path in bag.mcap_paths],
        "size_bytes": bag.size_bytes,
        "damaged": bag.damaged or None,
        "recording": recording(bag),
        "incomplete": incomplete(bag, run) or None,
        "ros_distro": bag.metadata.ros_distro,
        "start_ns": bag.start_ns,
        "duration_s": duration_s,
        "message_count": bag.message_count,
        "topics": topics,
        "run": _run_facts(run) if run is not None else None,
        "not_trustworthy": (run.foreign_publishers or None) if run is not None else None,
        "parameter_events": [asdict(e) for e in (run.gain_events if run is not None else gain_events(bag))],
    }


TWIN_TOLERANCE = 1e-9  # relative: a recorded run of the scheme equals its offline twin to the last bits


def untrustworthy(run: BagRun, twin: dict[str, float] | None) -> list[str]:
    """Why the recorded run cannot be taken as the scheme's: a publisher that was not the run's, repeated steps,
    or states (or the adaptive law's estimates) the offline twin does not reproduce (only checked where there is a
    twin: one set of gains while enabled)."""
    reasons = list(run.foreign_publishers)
    reasons += [f"{topic} has {count} repeated step(s)" for topic, count in sorted(run.duplicates.items())]
    if twin is not None:
        scale = max(1.0, float(np.max(np.abs(run.master))), float(np.max(np.abs(run.slave))))
        if not twin["max_state_difference"] <= TWIN_TOLERANCE * scale:
            reasons.append(
                f"the states differ from the offline twin by up to {twin['max_state_difference']:.3g} "
                f"(tolerance {TWIN_TOLERANCE * scale:.3g})"
            )
        if "max_estimate_difference" in twin:
            scale = max(1.0, float(np.max(np.abs(run.estimates), initial=0.0)))
            if not twin["max_estimate_difference"] <= TWIN_TOLERANCE * scale:
                reasons.append(
                    f"the estimates differ from the offline twin's by up to {twin['max_estimate_difference']:.3g} "
                    f"(tolerance {TWIN_TOLERANCE * scale:.3g})"
                )
    return reasons


def report(bag: Bag, *, threshold: float = metrics.DEFAULT_THRESHOLD, out_dir: Path | None = None) -> dict[str, Any]:
    """The paper's figures of merit for the run of ``bag``, and its PNG figures in ``out_dir`` (if given)."""
    if not threshold > 0:
        raise ValueError(f"--threshold must be > 0, got {threshold}")
    run = extract_run(bag)
    settle = metrics.settling_time(run, threshold)
    k_on = run.enable_step
    result = {
        "bag": str(bag.path),
        "damaged": bag.damaged or None,
        **_run_facts(run),
        "tss_after_enable": tss_after_enable(run),
        "conditions": conditions_record(run.conditions, dt=run.dt),
        "threshold": threshold,
        "settling_time_s": settle,
        "settling_after_enable_s": None if settle is None or k_on is None else settle - k_on * run.dt,
        "peak_error_after_enable": metrics.peak_error(run),
        "final_error_norm": float(metrics.error_norms(run)[-1]),
        "offline": (twin := metrics.offline_twin(run)),
        "not_trustworthy": untrustworthy(run, twin) or None,
        "incomplete": incomplete(bag, run) or None,
        "recording": recording(bag),
        "parameter_events": [asdict(e) for e in run.gain_events],
        "figures": [str(p) for p in write_figures(run, out_dir)] if out_dir is not None else [],
    }
    return result


def _fields(value: Any) -> list[str] | None:
    """Field names of a decoded message: rclpy's classes list them, mcap-ros2's dynamic ones use __slots__."""
    if hasattr(value, "get_fields_and_field_types"):
        return list(value.get_fields_and_field_types())
    return list(getattr(type(value), "__slots__", ())) or None


def _plain(value: Any) -> Any:
    fields = _fields(value)
    if fields:
        return {name: _plain(getattr(value, name)) for name in fields}
    if isinstance(value, (list, tuple, array.array, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, bytes):
        return list(value)
    return value.item() if isinstance(value, np.generic) else value


def _flatten(value: Any, prefix: str, row: dict[str, Any]) -> None:
    fields = _fields(value)
    if fields:
        for name in fields:
            _flatten(getattr(value, name), f"{prefix}{name}.", row)
    elif isinstance(value, (list, tuple, bytes, array.array, np.ndarray)):
        row[prefix[:-1]] = json.dumps(_plain(value))
    else:
        row[prefix[:-1]] = value


def csv_name(topic: str) -> str:
    """``/master/state`` -> ``master_state.csv``."""
    return topic.strip("/").replace("/", "_") + ".csv"


def export(bag: Bag, out_dir: Path, *, overwrite: bool = False) -> dict[str, Any]:
    """One CSV per topic with messages: log_time_ns, publish_time_ns, then the fields (nested as a.b).

    An existing CSV of the same name is an error unless ``overwrite``, checked before anything is written. A
    message that does not decode as its topic's type (the recorder stores what came) is left out and counted in
    ``undecodable``.
    """
    topics = sorted(t for t, s in bag.topics.items() if s.count)
    paths = {topic: out_dir / csv_name(topic) for topic in topics}
    existing = [path for path in paths.values() if path.exists()]
    if existing and not overwrite:
        raise BagError(f"{existing[0]} exists; not overwriting (--force overwrites)")
    bag.verify()  # a corrupt chunk is found before any CSV is written
    out_dir.mkdir(parents=True, exist_ok=True)
    files, undecodable = {}, {}
    for topic, path in paths.items():
        with open(path, "w", newline="", encoding="utf-8") as stream:
            writer = None
            count = 0
            for raw, message in bag.decoded(topic, undecodable=undecodable):
                row: dict[str, Any] = {"log_time_ns": raw.log_time_ns, "publish_time_ns": raw.publish_time_ns}
                _flatten(message, "", row)
                if writer is None:
                    writer = csv.DictWriter(stream, fieldnames=list(row))
                    writer.writeheader()
                writer.writerow(row)
                count += 1
        files[topic] = {"path": str(path), "rows": count}
    if not files:
        raise BagError(f"{bag.path}: no messages to export")
    return {"bag": str(bag.path), "damaged": bag.damaged or None, "files": files, "undecodable": undecodable or None}
