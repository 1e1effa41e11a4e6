"""The node graph through the launcher: as-fast-as-possible step rate and a real-time 1 kHz run.

Each row is one ``python -m colpitts_bringup ... --json`` run of the three ring
nodes (plus the launcher's supervisor, which receives every message), no
recorder, h = 1 ms. Latency: master publishes M_k -> slave publishes S_{k+1}
(controller and slave in between), both read on CLOCK_MONOTONIC; an overrun is
a step whose S_{k+1} was published after its deadline t0 + (k + 1) h. In real
time the master releases M_k ``lead`` steps before t_k (pipelining slack); the
FIFO row runs the nodes and the launcher under SCHED_FIFO priority 10 (``--priority``).
"""

from __future__ import annotations

import json
import subprocess
import sys

RUNS = [
    ("as fast as possible", ["--duration", "20", "--rtf", "0", "--enable-at", "5"]),
    ("real time, lead 0", ["--duration", "20", "--rtf", "1", "--enable-at", "5", "--lead", "0"]),
    ("real time, lead 2", ["--duration", "20", "--rtf", "1", "--enable-at", "5", "--lead", "2"]),
    ("real time, lead 8", ["--duration", "20", "--rtf", "1", "--enable-at", "5", "--lead", "8"]),
    ("real time, lead 2, FIFO", ["--duration", "20", "--rtf", "1", "--enable-at", "5", "--priority", "10"]),
]
TARGETS = {"as fast as possible": ">= 1500 steps/s"} | {name: "1 kHz, 0 overruns" for name, _ in RUNS[1:]}


def launch(args: list[str]) -> dict:
    result = subprocess.run(
        [sys.executable, "-m", "colpitts_bringup", *args, "--json"],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    if result.returncode != 0:
        raise RuntimeError(f"launcher failed ({result.returncode}): {result.stderr[-2000:]}")
    return json.loads(result.stdout)


def _cell(value: object, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def main() -> None:
    print(
        f"{'run':<24} {'steps':>6} {'steps/s':>8} {'overruns':>9} {'lat p50 ms':>10} {'lat p99 ms':>10} "
        f"{'lat max ms':>10}  target"
    )
    for name, args in RUNS:
        s = launch(args)
        print(
            f"{name:<24} {s['steps']:>6} {_cell(s['achieved_rate_hz'], '.0f'):>8} {_cell(s['overruns'], 'd'):>9} "
            f"{_cell(s['latency_ms_p50'], '.3f'):>10} {_cell(s['latency_ms_p99'], '.3f'):>10} "
            f"{_cell(s['latency_ms_max'], '.3f'):>10}  {TARGETS[name]}"
        )
    print("(reference from the issue: a naive rclpy ring with the default executor, ~670 steps/s here)")


if __name__ == "__main__":
    main()
