"""``python -m colpitts_analysis info|report|play|export|recover BAG [--json] [--out DIR]``.

Bad input (not a bag, empty or damaged metadata, unknown types, bad options,
a corrupt chunk in a finished file) is one line on stderr and exit status 2.
A truncated ``.mcap`` is read as far as it is complete; the output says so
(and a warning goes to stderr). Exit status 1, with one line on stderr, is a
negative verdict: ``report`` on a run that is not trustworthy, incomplete,
damaged or recovered with losses; ``recover`` that could salvage only a part.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from colpitts_analysis.bag import BagError, open_bag
from colpitts_analysis.commands import export, info, report
from colpitts_analysis.metrics import DEFAULT_THRESHOLD
from colpitts_analysis.text import format_export, format_info, format_play, format_recover, format_report
from colpitts_core.cli_support import ArgumentParser, check_ros_domain_id, finite_float, run_main
from colpitts_recorder.bag_writer import BagWriterError
from colpitts_recorder.metadata import MetadataError
from colpitts_recorder.recover import RecoverError, recover

PROG = "colpitts_analysis"
VERDICT_EXIT_STATUS = 1


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog=PROG, description="Analyse a recorded run (a rosbag2 MCAP bag).")
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="COMMAND", parser_class=ArgumentParser)
    common = ArgumentParser(add_help=False)
    common.add_argument("bag", metavar="BAG", help="bag directory (metadata.yaml + .mcap)")
    common.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    verbs.add_parser("info", parents=[common], help="topics, types, counts, duration, rates, enable step, gains")
    p = verbs.add_parser("report", parents=[common], help="TSS, settling time, peak error, gains; PNG figures")
    p.add_argument("--out", metavar="DIR", help="directory for the figures (default BAG_report beside the bag)")
    p.add_argument(
        "--threshold",
        type=finite_float,
        default=DEFAULT_THRESHOLD,
        help=f"error-norm bound of the settling time (default {DEFAULT_THRESHOLD:g})",
    )
    p.add_argument("--no-figures", action="store_true", help="numbers only")
    p = verbs.add_parser("play", parents=[common], help="republish the messages at the recorded timing")
    p.add_argument("--rate", type=finite_float, default=1.0, help="speed factor (default 1)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    p.add_argument(
        "--wait-for", nargs="+", default=[], metavar="TOPIC", help="start once these topics have a subscriber"
    )
    p.add_argument("--wait-timeout", type=finite_float, default=30.0, help="for --wait-for, s (default 30)")
    p.add_argument("--force", action="store_true", help="play even onto topics that a running graph publishes")
    p = verbs.add_parser("export", parents=[common], help="one CSV per topic")
    p.add_argument("--out", metavar="DIR", help="directory for the CSV files (default BAG_csv beside the bag)")
    p.add_argument("--force", action="store_true", help="overwrite CSV files that are there already")
    p = verbs.add_parser("recover", parents=[common], help="salvage the complete chunks of a killed recording")
    p.add_argument("--out", metavar="DIR", help="the new bag (default BAG-recovered beside it)")
    return parser


def _beside(bag: str, suffix: str) -> Path:
    path = Path(bag).resolve()
    return path.with_name(path.name + suffix)


def _execute(options: Any) -> tuple[dict[str, Any], str]:
    if options.verb == "recover":
        result = recover(options.bag, options.out)
        data = {
            "sources": [str(path) for path in result.sources],
            "output": str(result.output),
            "kept": result.kept,
            "total": result.total,
            "lost_chunks": result.lost_chunks,
            "problems": result.problems,
            "lossless": result.lossless,
        }
        return data, format_recover(data)
    bag = open_bag(options.bag)
    if bag.damaged:
        print(f"{PROG}: warning: {bag.damaged}; using the {bag.message_count} readable messages", file=sys.stderr)
    if options.verb == "info":
        data = info(bag)
        return data, format_info(data)
    if options.verb == "report":
        out = None if options.no_figures else Path(options.out) if options.out else _beside(options.bag, "_report")
        data = report(bag, threshold=options.threshold, out_dir=out)
        return data, format_report(data)
    if options.verb == "export":
        data = export(bag, Path(options.out) if options.out else _beside(options.bag, "_csv"), overwrite=options.force)
        return data, format_export(data)
    from colpitts_analysis.play import play  # rclpy only for this verb

    data = play(
        bag,
        rate=options.rate,
        topics=options.topics,
        wait_for=options.wait_for,
        wait_timeout=options.wait_timeout,
        force=options.force,
    )
    return data, format_play(data)


def verdict(verb: str, data: dict[str, Any]) -> str | None:
    """The one line of a negative verdict (exit 1), or None: a report whose numbers must not be taken as the
    run's (not trustworthy, incomplete, damaged, recovered with losses), a recovery that lost something."""
    if verb == "recover":
        lost = [f"the chunk at offset {c['offset']} of {c['file']}" for c in data["lost_chunks"]] + data["problems"]
        return None if data["lossless"] else f"salvaged {data['total']} messages; lost: {'; '.join(lost)}"
    if verb != "report":
        return None
    recovered = data["recording"]["recovered"]
    parts = [
        f"{what}: {'; '.join(reasons)}"
        for what, reasons in (
            ("not trustworthy", data.get("not_trustworthy")),
            ("incomplete", data.get("incomplete")),
            ("damaged", [data["damaged"]] if data.get("damaged") else None),
            ("recovered with losses", ["see RECOVERED"] if recovered and not recovered["lossless"] else None),
        )
        if reasons
    ]
    return " | ".join(parts) or None


def main(argv: Sequence[str] | None = None) -> int:
    def _main(argv: Sequence[str] | None) -> int:
        options = build_parser().parse_args(argv)
        if options.verb == "play":  # the one verb that joins a ROS domain
            check_ros_domain_id()
        data, text = _execute(options)
        print(json.dumps(data) if options.json else text)
        negative = verdict(options.verb, data)
        if negative is not None:
            print(f"{PROG}: error: {negative}", file=sys.stderr)
            return VERDICT_EXIT_STATUS
        return 0

    return run_main(
        _main, argv, prog=PROG, expected=(BagError, MetadataError, RecoverError, BagWriterError, ValueError, OSError)
    )
