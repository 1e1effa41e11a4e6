"""Signals before a program's own handling is in place, and the death of the launcher.

A ``python -m`` entry point calls ``exit_on_interrupt`` first, before its heavy imports (rclpy, numba, the
nodes), which take a second or more: Ctrl-C then exits 130 with one line, not an import traceback; the program
replaces the handler once it can stop cleanly. A process the launcher started (``EXIT_WITH_PARENT_ENV`` set)
also gets SIGTERM when the launcher dies, even by SIGKILL, so that no node is left running on the domain. This
module imports nothing heavy, so that it is in place at once.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

INTERRUPTED_EXIT_STATUS = 130
EXIT_WITH_PARENT_ENV = "COLPITTS_EXIT_WITH_PARENT"
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def exit_with_parent() -> None:
    """If ``EXIT_WITH_PARENT_ENV`` is "1": SIGTERM this process when its parent dies (Linux ``prctl``)."""
    if os.environ.get(EXIT_WITH_PARENT_ENV) != "1" or not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:  # it died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)


def exit_on_interrupt(prog: str, *, json_flag: bool = False) -> None:
    """Until replaced: SIGINT or SIGTERM print ``prog: interrupted`` and exit with status 130 (``json_flag``: a
    program whose ``--json`` promises one JSON object on stdout prints ``{"error": "interrupted"}`` there too)."""

    def handler(signum: int, frame: object) -> None:
        if json_flag and "--json" in sys.argv[1:]:
            print('{"error": "interrupted"}', flush=True)
        print(f"{prog}: interrupted", file=sys.stderr, flush=True)
        os._exit(INTERRUPTED_EXIT_STATUS)  # not SystemExit: it could land in an import's own except clauses

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)
    exit_with_parent()


def raise_on_interrupt() -> None:
    """From here on Python's defaults: SIGINT raises KeyboardInterrupt, SIGTERM terminates (for a program whose
    ``cli_support.run_main`` turns KeyboardInterrupt into one line itself)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
