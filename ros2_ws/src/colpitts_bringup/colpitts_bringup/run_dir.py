"""The run's temporary directory (the parameter files, the ``--save-states`` arrays): made only where the run's
logs fit (its nodes on this host keep theirs in their own temporary directories, on the same disk), named by the
launcher's PID so that a later start removes it if that launcher was killed, and a full disk named in one line.
"""

from __future__ import annotations

import errno
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from colpitts_bringup.run_logs import LOG_RECORDS
from colpitts_core.cli_support import free_bytes
from colpitts_core.scratch import ScratchDirectoryError, disk_message, make_scratch_dir, remove_stale_dirs
from colpitts_graph.publish_log import log_bytes as publish_log_bytes

RUN_DIR_PREFIX = "colpitts_run_"
MARGIN_BYTES = 1 << 20  # the parameter files, a block per log written ahead, the filesystem's own
RunDirectoryError = ScratchDirectoryError


def log_bytes(n_steps: int) -> int:
    """The most the publish logs of a run of ``n_steps`` steps take on this host's disk at once when all its
    nodes run here (``colpitts_graph.publish_log.log_bytes`` of each)."""
    return sum(publish_log_bytes(record, n_steps=n_steps) for record in LOG_RECORDS.values())


def remove_stale_run_dirs(parent: Path) -> list[Path]:
    """Remove the run directories in ``parent`` whose launcher (the PID in the name) is dead; the ones removed."""
    return remove_stale_dirs(parent, RUN_DIR_PREFIX)


@contextmanager
def run_directory(*, n_steps: int, parent: Path | None = None) -> Iterator[Path]:
    """A new directory for a run of ``n_steps`` steps in ``parent`` (the temporary directory), removed after;
    RunDirectoryError if the run's logs would not fit there, if it cannot be made, or on a full disk while it is in
    use."""
    needed = log_bytes(n_steps) + MARGIN_BYTES
    path = make_scratch_dir(RUN_DIR_PREFIX, needed_bytes=needed, what="the run's logs need", parent=parent)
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
