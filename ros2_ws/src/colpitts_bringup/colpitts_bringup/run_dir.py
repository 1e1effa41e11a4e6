"""The run's temporary directory (the nodes' publish logs, the parameter files): made only where the run's logs
fit, named by the launcher's PID so that a later start removes it if that launcher was killed, and a full disk
named in one line.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from colpitts_bringup.run_logs import LOG_RECORDS
from colpitts_core.cli_support import free_bytes
from colpitts_graph.publish_log import BLOCK_RECORDS, SEGMENT_RECORDS

RUN_DIR_PREFIX = "colpitts_run_"
_RUN_DIR_NAME = re.compile(rf"{RUN_DIR_PREFIX}(\d+)_")
MARGIN_BYTES = 1 << 20  # the parameter files, a block per log written ahead, the filesystem's own


class RunDirectoryError(Exception):
    """The run's temporary directory cannot hold the run (a full disk); the message names it and its free space."""


def disk_message(path: Path, error: OSError | None = None) -> str:
    """``<path>: No space left on device (4.0 KiB free on its disk)``: what went wrong there, and the free space."""
    try:
        free = f"{free_bytes(path) / 1024:.1f} KiB free on its disk"
    except OSError:
        free = "its disk unreadable"
    return f"{path}: {error.strerror if error is not None else 'too little space'} ({free})"


def log_bytes(n_steps: int) -> int:
    """The most the nodes' publish logs of a run of ``n_steps`` steps take on disk at once: a record per message
    and node, but no more than two segments and a block of each, which the launcher consumes as they grow."""
    records = min(n_steps + 1, 2 * SEGMENT_RECORDS + BLOCK_RECORDS)
    return records * sum(record.itemsize for record in LOG_RECORDS.values())


def _launcher_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale_run_dirs(parent: Path) -> list[Path]:
    """Remove the run directories in ``parent`` whose launcher (the PID in the name) is dead, e.g. killed with
    SIGKILL, which leaves its directory behind; the ones removed. Another user's, or one that cannot be removed,
    is left."""
    removed = []
    for path in parent.glob(f"{RUN_DIR_PREFIX}*"):
        match = _RUN_DIR_NAME.match(path.name)
        try:  # another launcher may be removing it at the same moment
            ours = path.is_dir() and path.stat().st_uid == os.getuid()
        except OSError:
            continue
        if match is not None and ours and not _launcher_alive(int(match.group(1))):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


@contextmanager
def run_directory(*, n_steps: int, parent: Path | None = None) -> Iterator[Path]:
    """A new directory for a run of ``n_steps`` steps in ``parent`` (the temporary directory), removed after;
    RunDirectoryError if the run's logs would not fit there, if it cannot be made, or on a full disk while it is in
    use."""
    parent = Path(tempfile.gettempdir()) if parent is None else parent
    remove_stale_run_dirs(parent)
    needed = log_bytes(n_steps) + MARGIN_BYTES
    try:
        if free_bytes(parent) < needed:
            raise RunDirectoryError(f"{disk_message(parent)}: the run's logs need {needed / 1024:.0f} KiB")
        path = Path(tempfile.mkdtemp(prefix=f"{RUN_DIR_PREFIX}{os.getpid()}_", dir=parent))
    except OSError as error:
        raise RunDirectoryError(disk_message(parent, error)) from None
    try:
        yield path
    except OSError as error:
        if error.errno in (errno.ENOSPC, errno.EDQUOT):
            raise RunDirectoryError(disk_message(path, error)) from None
        raise
    finally:
        shutil.rmtree(path, ignore_errors=True)


def full_disk_note(path: Path) -> str:
    """``; the run's logs are on a full disk: <disk_message>`` when ``path``'s disk has less than ``MARGIN_BYTES``
    free (a node that could not write its log died of it), else ``""``."""
    try:
        full = free_bytes(path) < MARGIN_BYTES
    except OSError:
        return ""
    return f"; the run's logs are on a full disk: {disk_message(path)}" if full else ""
