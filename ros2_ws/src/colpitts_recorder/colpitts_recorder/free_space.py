"""Free space on the disk of a bag: checked before the recorder starts and while it records.

A bag that fills its disk cannot be finished (the summary and ``metadata.yaml`` need room too), and a full disk
hurts every other program on it. Below a margin the recorder stops and finishes the bag while there is room.
"""

from __future__ import annotations

import os
from pathlib import Path

from colpitts_core.cli_support import free_bytes

DEFAULT_MIN_FREE_SPACE = 64 * 2**20  # bytes; the summary of a day-long unsplit file is ~35 MB (~100 B per chunk)


def mount_point(path: Path | str) -> Path:
    """The mount point of the filesystem holding ``path`` (or its nearest existing directory)."""
    path = Path(path).absolute()
    while not os.path.ismount(path):
        path = path.parent
    return path


def low_space(path: Path | str, minimum: int) -> str | None:
    """Why ``path`` cannot take more of a bag (the disk, its free space, the margin), or None if it has more than
    ``minimum`` bytes free."""
    free = free_bytes(path)
    if free >= minimum:
        return None
    return (
        f"the disk of {path} (mounted on {mount_point(path)}) has {free / 2**20:.1f} MiB free, "
        f"below the recorder's margin of {minimum / 2**20:.1f} MiB (--min-free-space)"
    )
