"""Ctrl-C before a program's own handling is in place: exit 130 with one line, not an import traceback.

A ``python -m`` entry point calls ``exit_on_interrupt`` first, before its heavy imports (rclpy, numba, the
nodes), which take a second or more; the program replaces the handler once it can stop cleanly. This module
imports nothing heavy, so that it is in place at once.
"""

from __future__ import annotations

import os
import signal
import sys

INTERRUPTED_EXIT_STATUS = 130


def exit_on_interrupt(prog: str) -> None:
    """Until replaced: SIGINT or SIGTERM print ``prog: interrupted`` and exit with status 130."""

    def handler(signum: int, frame: object) -> None:
        print(f"{prog}: interrupted", file=sys.stderr, flush=True)
        os._exit(INTERRUPTED_EXIT_STATUS)  # not SystemExit: it could land in an import's own except clauses

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)


def raise_on_interrupt() -> None:
    """From here on Python's defaults: SIGINT raises KeyboardInterrupt, SIGTERM terminates (for a program whose
    ``cli_support.run`` turns KeyboardInterrupt into one line itself)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
