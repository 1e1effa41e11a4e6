"""Memory of a long real-time run: resident set size per process after warm-up and at the end.

One ``python -m colpitts_bringup`` run at 1 kHz real time (composed, then separate with
``COLPITTS_BENCH_MEMORY_LAYOUTS=composed,separate``) for ``COLPITTS_BENCH_MEMORY_S`` seconds (default 600);
VmRSS of the launcher and every node process is read from /proc at 60 s (after warm-up) and 10 s before the
end. Growth per minute and its extrapolation to 24 h are printed per process.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

WARM_UP_S = 60.0


def _rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except FileNotFoundError:
        return None
    return None


def _processes(launcher: int) -> dict[int, str]:
    """The launcher and its children: pid -> a short name."""
    children = Path(f"/proc/{launcher}/task/{launcher}/children").read_text().split()
    names = {launcher: "launcher"}
    for pid in map(int, children):
        command = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        module = command[2].decode() if len(command) > 2 else "?"
        names[pid] = module.split(".")[-1] if module.startswith("colpitts_graph") else module
    return names


def measure(layout: str, seconds: float) -> None:
    launcher = subprocess.Popen(
        [sys.executable, "-m", "colpitts_bringup", "--duration", str(seconds), "--enable-at", "20", "--layout", layout],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    started = time.monotonic()
    time.sleep(WARM_UP_S)
    names = _processes(launcher.pid)
    first = {pid: _rss_kib(pid) for pid in names}
    first_at = time.monotonic()
    time.sleep(max(0.0, seconds - WARM_UP_S - 10.0))
    last = {pid: _rss_kib(pid) for pid in names}
    minutes = (time.monotonic() - first_at) / 60.0
    launcher.wait(timeout=seconds + 120)
    print(f"{layout}, 1 kHz, {seconds:.0f} s (exit {launcher.returncode}, {time.monotonic() - started:.0f} s wall):")
    for pid, name in names.items():
        a, b = first[pid], last[pid]
        if a is None or b is None:
            print(f"  {name:<28} gone before the end")
            continue
        per_minute = (b - a) / minutes / 1024
        print(
            f"  {name:<28} RSS {a / 1024:7.1f} MiB at {WARM_UP_S:.0f} s, {b / 1024:7.1f} MiB at the end: "
            f"{b - a:+6d} KiB ({per_minute:+.3f} MiB/min, {per_minute * 60 * 24:+.0f} MiB in 24 h)"
        )


def main() -> None:
    seconds = float(os.environ.get("COLPITTS_BENCH_MEMORY_S", "600"))
    for layout in os.environ.get("COLPITTS_BENCH_MEMORY_LAYOUTS", "composed").split(","):
        measure(layout, seconds)


if __name__ == "__main__":
    main()
