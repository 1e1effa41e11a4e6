"""``python -m colpitts_bringup``: run the synchronisation graph and print its summary.

The layers, each its own module: the command line (``command_line``: argparse
-> ``RunConfig``, in ``config``), the configuration as node processes and
parameters (``node_arguments``, ``params_file``), and the run itself
(``orchestration.launch``). This module ties them together and prints.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

from colpitts_bringup.command_line import PROG, parse_args
from colpitts_bringup.orchestration import RUN_FAILED, LaunchResult, launch
from colpitts_bringup.run_dir import RunDirectoryError
from colpitts_bringup.status import StatusLine
from colpitts_bringup.summary import format_text
from colpitts_core import cli_support
from colpitts_core.cli_support import UsageError


def main(argv: Sequence[str] | None = None) -> int:
    """Run the graph as ``argv`` asks; the exit status. Bad usage raises (``entry_point`` makes it one line); with
    ``--json`` stdout gets one JSON object whatever happens, its ``error`` saying why the run failed (else null)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    as_json = "--json" in argv  # known before the parse, which may fail
    try:
        command = parse_args(argv)
        for warning in command.warnings:
            print(f"{PROG}: warning: {warning}", file=sys.stderr)
        status_line = StatusLine(sys.stdout, active=sys.stdout.isatty() and not command.as_json)
        try:
            result = launch(
                command.config,
                save_path=command.save_path,
                status_line=status_line,
                given_run_options=command.given_run_options,
            )
        except RunDirectoryError as error:
            result = LaunchResult(RUN_FAILED, error=str(error))
    except (UsageError, ValueError) as error:
        print_json({"error": str(error)}, active=as_json)
        raise
    except KeyboardInterrupt:
        print_json({"error": "interrupted"}, active=as_json)
        raise
    if result.error is not None:
        print(f"{PROG}: error: {result.error}", file=sys.stderr)
    if as_json:
        print_json({**(result.summary or {}), "error": result.error}, active=True)
    elif result.summary is not None:
        print(format_text(result.summary), flush=True)
    return result.status


def print_json(record: dict, *, active: bool) -> None:
    """Print ``record`` as one line of strict JSON (no NaN or infinities) if ``active``."""
    if active:
        print(json.dumps(record, allow_nan=False), flush=True)


def entry_point() -> int:
    return cli_support.run_main(main, None, prog=PROG)
