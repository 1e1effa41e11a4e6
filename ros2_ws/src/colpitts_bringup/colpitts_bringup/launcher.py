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
from colpitts_bringup.orchestration import launch
from colpitts_bringup.status import StatusLine
from colpitts_bringup.summary import format_text
from colpitts_core import cli_support


def main(argv: Sequence[str] | None = None) -> int:
    """Run the graph as ``argv`` asks; the exit status. Bad usage raises (``entry_point`` makes it one line)."""
    command = parse_args(argv)
    status_line = StatusLine(sys.stdout, active=sys.stdout.isatty() and not command.as_json)
    result = launch(command.config, save_path=command.save_path, status_line=status_line)
    if result.error is not None:
        print(f"{PROG}: error: {result.error}", file=sys.stderr)
    if result.summary is not None:
        summary = result.summary
        print(json.dumps(summary, allow_nan=False) if command.as_json else format_text(summary), flush=True)
    return result.status


def entry_point() -> int:
    return cli_support.run_main(main, None, prog=PROG)
