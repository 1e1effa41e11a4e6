"""Temporary directories named by the PID of the process that owns them: made only where what they will hold fits,
removed by a later process of the same kind if their owner was killed, a full disk named in one line."""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

from colpitts_core.cli_support import free_bytes


class ScratchDirectoryError(Exception):
    """A temporary directory cannot hold what it is for (a full disk); the message names it and its free space."""


def disk_message(path: Path, error: OSError | None = None) -> str:
    """``<path>: No space left on device (4.0 KiB free on its disk)``: what went wrong there, and the free space."""
    try:
        free = f"{free_bytes(path) / 1024:.1f} KiB free on its disk"
    except OSError:
        free = "its disk unreadable"
    return f"{path}: {error.strerror if error is not None else 'too little space'} ({free})"


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale_dirs(parent: Path, prefix: str) -> list[Path]:
    """Remove the directories ``<prefix><pid>_*`` in ``parent`` whose process is dead, e.g. killed with SIGKILL,
    which leaves its directory behind; the ones removed. Another user's, or one that cannot be removed, is left."""
    name = re.compile(rf"{re.escape(prefix)}(\d+)_")
    removed = []
    for path in parent.glob(f"{prefix}*"):
        match = name.match(path.name)
        try:  # another process may be removing it at the same moment
            ours = path.is_dir() and path.stat().st_uid == os.getuid()
        except OSError:
            continue
        if match is not None and ours and not _process_alive(int(match.group(1))):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def make_scratch_dir(prefix: str, *, needed_bytes: int, what: str, parent: Path | None = None) -> Path:
    """A new directory ``<prefix><pid>_*`` in ``parent`` (the temporary directory), the stale ones of the prefix
    removed first; ScratchDirectoryError if ``needed_bytes`` do not fit there (``what``: who needs them, e.g. "the
    run's logs need"), or it cannot be made. The caller removes it."""
    parent = Path(tempfile.gettempdir()) if parent is None else parent
    remove_stale_dirs(parent, prefix)
    try:
        if free_bytes(parent) < needed_bytes:
            raise ScratchDirectoryError(f"{disk_message(parent)}: {what} {needed_bytes / 1024:.0f} KiB")
        return Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}_", dir=parent))
    except OSError as error:
        raise ScratchDirectoryError(disk_message(parent, error)) from None
