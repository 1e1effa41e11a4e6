"""Human-readable text of the analysis results (the ``--json`` output is the same dicts as JSON)."""

from __future__ import annotations

from typing import Any

from colpitts_core.adaptive import Law
from colpitts_core.condition_options import conditions_text, law_text


def _num(value: Any, fmt: str = ".6g") -> str:
    return "-" if value is None else format(value, fmt)


def _damaged(data: dict[str, Any]) -> list[str]:
    return [f"DAMAGED: {data['damaged']} (the readable part only)"] if data.get("damaged") else []


def _recording(data: dict[str, Any]) -> list[str]:
    """What the bag says of its recording, and what it lacks of the run."""
    facts = data["recording"]
    lines = [
        f"UNPLACED: {n} message(s) on {topic} without a valid time, logged at the latest /clock"
        for topic, n in (facts["unplaced"] or {}).items()
    ]
    recovered = facts["recovered"]
    if recovered is not None:
        sources = ", ".join(recovered.get("from") or []) or "?"
        lines.append(f"RECOVERED from {sources}" + (": nothing lost" if recovered["lossless"] else ""))
        for chunk in recovered.get("lost_chunks") or []:
            lost = ", ".join(f"{topic} {n}" for topic, n in chunk.get("messages", {}).items()) or "messages unknown"
            lines.append(
                f"RECOVERED, LOST: the chunk at offset {chunk.get('offset')} of {chunk.get('file')} ({lost}; "
                f"{chunk.get('error')})"
            )
        lines += [f"RECOVERED, LOST: what followed: {problem}" for problem in recovered.get("problems") or []]
    lines += [f"INCOMPLETE: {reason}" for reason in data.get("incomplete") or ()]
    return lines


def _untrustworthy(data: dict[str, Any]) -> list[str]:
    return [f"NOT TRUSTWORTHY: {reason}" for reason in data["not_trustworthy"] or ()]


def _run_lines(run: dict[str, Any]) -> list[str]:
    lines = [
        f"steps         {run['first_step']}..{run['first_step'] + run['steps']} (dt = {run['dt']:.6g} s)",
        f"enable step   {_num(run['enable_step'], 'd')}"
        + ("" if run["enable_t"] is None else f" (t = {run['enable_t']:.6g} s)"),
    ]
    lines += [
        f"gains from step {g['step']:<8} k1 = {g['k1']:.6g}, k2 = {g['k2']:.6g}, k3 = {g['k3']:.6g}"
        for g in run["gain_changes"]
    ]
    lines.append(law_text(Law(**run["law"])))
    if Law(**run["law"]).is_adaptive:
        lines += [
            f"adaptation gain from step {g['step']:<8} {g['adaptation_gain']:.6g}"
            for g in run["adaptation_gain_changes"]
        ]
    lines += [f"note: {n}" for n in run["notes"]]
    return lines


def _events(events: list[dict[str, Any]]) -> list[str]:
    return [
        f"parameter {e['kind']:<7} t_log = {e['log_time_ns'] * 1e-9:.6g} s  {e['node']} {e['name']} = {e['value']}"
        for e in events
    ]


def format_info(data: dict[str, Any]) -> str:
    """``info`` as text."""
    lines = [
        f"bag           {data['bag']} ({data['storage']}, {', '.join(data['files'])}, {data['size_bytes']} bytes)",
        *_damaged(data),
        *_recording(data),
        f"duration      {data['duration_s']:.6g} s of log time from {data['start_ns']} ns",
        f"messages      {data['message_count']}",
        f"{'topic':<20} {'type':<36} {'count':>8} {'rate/s':>10}",
    ]
    lines += [
        f"{t['name']:<20} {t['type']:<36} {t['count']:>8} {_num(t['rate_hz'], '.1f'):>10}" for t in data["topics"]
    ]
    if data["run"] is not None:
        lines += _run_lines(data["run"])
    lines += _untrustworthy(data)
    lines += _events(data["parameter_events"])
    return "\n".join(lines)


def format_report(data: dict[str, Any]) -> str:
    """``report`` as text."""
    peak = data["peak_error_after_enable"]
    offline = data["offline"]
    lines = [f"bag           {data['bag']}", *_damaged(data), *_recording(data), *_run_lines(data)]
    lines += [
        conditions_text(data["conditions"]),
        f"TSS after enabling       {_num(data['tss_after_enable'], '.10g')}",
        f"settling time (|e| < {data['threshold']:g})  "
        + (
            "never"
            if data["settling_time_s"] is None
            else f"t = {data['settling_time_s']:.6g} s ({data['settling_after_enable_s']:.6g} s after enabling)"
        ),
        "peak error after enabling "
        + (
            "-"
            if peak is None
            else f"|e| = {peak['norm']:.6g} at t = {peak['t']:.6g} s; "
            f"max |e1|, |e2|, |e3| = {peak['e1']:.4g}, {peak['e2']:.4g}, {peak['e3']:.4g}"
        ),
        f"final |e|                {data['final_error_norm']:.6g}",
        "offline simulator        "
        + (
            "- (not comparable: not enabled, or the gains or the adaptation gain changed while enabled)"
            if offline is None
            else f"TSS {offline['tss_after_enable']:.10g}, max state difference "
            f"{offline['max_state_difference']:.3g}"
            + (
                f", max estimate difference {offline['max_estimate_difference']:.3g}"
                if "max_estimate_difference" in offline
                else ""
            )
            + f" (from step {offline['from_step']})"
        ),
    ]
    lines += _untrustworthy(data)
    lines += _events(data["parameter_events"])
    lines += [f"figure        {p}" for p in data["figures"]]
    return "\n".join(lines)


def format_export(data: dict[str, Any]) -> str:
    """``export`` as text."""
    lines = [f"bag           {data['bag']}", *_damaged(data)]
    lines += [f"{topic:<20} {f['rows']:>8} rows -> {f['path']}" for topic, f in data["files"].items()]
    lines += [
        f"{topic:<20} {n:>8} message(s) that do not decode as the topic's type: not exported"
        for topic, n in (data["undecodable"] or {}).items()
    ]
    return "\n".join(lines)


def format_play(data: dict[str, Any]) -> str:
    """``play`` as text."""
    lines = [f"played        {data['bag']} at rate {data['rate']:g} in {data['wall_time_s']:.3g} s", *_damaged(data)]
    lines += [f"{topic:<20} {n:>8} messages" for topic, n in data["sent"].items()]
    return "\n".join(lines)


def format_recover(data: dict[str, Any]) -> str:
    """``recover`` as text."""
    lines = [f"recovered {data['total']} messages from {', '.join(data['sources'])} into {data['output']}"]
    for chunk in data["lost_chunks"]:
        lost = ", ".join(f"{topic} {n}" for topic, n in chunk["messages"].items()) or "messages unknown"
        lines.append(f"lost: the chunk at offset {chunk['offset']} of {chunk['file']} ({lost}; {chunk['error']})")
    lines += [f"the source ended: {problem}" for problem in data["problems"]]
    lines += [f"{topic:<20} {n:>8}" for topic, n in data["kept"].items()]
    return "\n".join(lines)
