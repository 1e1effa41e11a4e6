"""Running ``sso_tuner`` for the tests: in the test's process through the CLI's own ``main``, or as a process."""

from __future__ import annotations

import subprocess
import sys

import pytest

from sso_tuner import cli


def in_process(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """``sso_tuner ARGV`` through the CLI's own ``main`` in this process: (status, stdout, stderr)."""
    status = cli.main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def sso_tuner(*args: str) -> subprocess.CompletedProcess:
    """``python -m sso_tuner ARGS`` as a process of its own, where that is what is tested (its output streams, its
    start-up, a process that owns nothing of the test's)."""
    return subprocess.run([sys.executable, "-m", "sso_tuner", *args], capture_output=True, text=True, timeout=180)
