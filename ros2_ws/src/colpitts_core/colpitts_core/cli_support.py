"""Command-line plumbing shared by every ``python -m`` entry point of the project.

Bad input gets one line on stderr and exit status 2, never a usage dump or a
traceback: ``ArgumentParser`` is argparse's with that error behaviour, and
``run_main`` turns the project's validation errors into the same kind of line.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

USAGE_ERROR = 2
# Fast DDS derives its ports from the domain (7400 + 250 * id + ...): beyond 232 they pass 65535 and it refuses the
# participant with an error of its own, after the program started its processes.
MAX_ROS_DOMAIN_ID = 232


class UsageError(Exception):
    """A bad option or value; the message is printed as one line and the exit status is 2."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse, but an error is one line ``prog: error: message`` and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message)


def finite_float(text: str) -> float:
    """argparse type: a finite float (NaN and infinities are rejected)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def comma_floats(text: str, counts: tuple[int, ...]) -> tuple[float, ...]:
    """Finite floats separated by commas, as many as one of ``counts`` (for argparse types of vectors)."""
    values = tuple(finite_float(part) for part in text.split(","))
    if len(values) not in counts:
        raise argparse.ArgumentTypeError(
            f"needs {' or '.join(map(str, counts))} comma-separated values, got {len(values)} in {text!r}"
        )
    return values


def positive_finite(text: str) -> float:
    """argparse type: a finite float > 0."""
    value = finite_float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def int_at_least(minimum: int):
    """argparse type: an integer >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


def non_negative_finite(text: str) -> float:
    """argparse type: a finite float >= 0."""
    value = finite_float(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def output_file(text: str) -> Path:
    """argparse type: a file to write, so not an existing directory (checked before any work is done)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory; name a file")
    return path


def output_directory(text: str) -> Path:
    """argparse type: a directory to write into, so not an existing file (checked before any work is done)."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} exists and is not a directory")
    return path


def new_output_directory(text: str) -> Path:
    """argparse type: a directory to create, or an empty one (so no file and nothing to overwrite; checked before any
    work is done)."""
    path = output_directory(text)
    if path.is_dir() and any(path.iterdir()):
        raise argparse.ArgumentTypeError(f"{text} is a directory that is not empty; name a new or an empty one")
    return path


def check_ros_domain_id(environ: dict[str, str] | os._Environ = os.environ) -> None:
    """ValueError (one line) unless ``ROS_DOMAIN_ID`` is unset, empty (domain 0) or an integer 0..232, the domains
    Fast DDS can use: checked by every program that joins a domain before it starts anything."""
    text = environ.get("ROS_DOMAIN_ID", "")
    if not text.strip():
        return
    if not (text.strip().isdigit() and int(text) <= MAX_ROS_DOMAIN_ID):
        raise ValueError(f"ROS_DOMAIN_ID={text!r}: Fast DDS takes an integer 0..{MAX_ROS_DOMAIN_ID}")


def check_writable(path: str | Path, *, what: str) -> None:
    """ValueError (one line naming ``what`` and ``path``) unless ``path`` can be written now: an existing file opens
    for appending, else the nearest existing directory on its way (itself, if it is one) takes a new file. Checked
    before any work, so that a run's result is not lost at its end; nothing is left behind."""
    path = Path(path)
    try:
        if path.is_file():
            path.open("ab").close()
            return
        directory = path if path.is_dir() else path.parent
        while not directory.exists():
            directory = directory.parent
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as error:
        raise ValueError(f"{what}: cannot write {path}: {error.strerror}") from None


def free_bytes(path: str | Path) -> int:
    """Bytes free for an unprivileged writer (``statvfs``'s f_bavail) on the filesystem of ``path``, or of its
    nearest existing directory (an output may not exist yet)."""
    path = Path(path).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    stats = os.statvfs(path)
    return stats.f_bavail * stats.f_frsize


def run_main(
    main: Callable[[Sequence[str] | None], int],
    argv: Sequence[str] | None,
    *,
    prog: str,
    expected: tuple[type[BaseException], ...] = (ValueError,),
) -> int:
    """Call ``main(argv)``; a ``UsageError`` or an ``expected`` error becomes one line and exit 2."""
    try:
        return main(argv)
    except UsageError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return USAGE_ERROR
    except expected as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
