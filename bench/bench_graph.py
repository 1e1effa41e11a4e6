"""The node graph through the launcher, both layouts side by side: as fast as possible, and 1 kHz real time.

Each row is one ``python -m colpitts_bringup ... --json`` run, h = 1 ms. Latency:
master publishes M_k -> slave publishes S_{k+1} (controller and slave in
between), both on CLOCK_MONOTONIC; a step is late (an overrun) when S_{k+1} is
published after t0 + (k + 1) h; an episode is a run of consecutive late steps.
In real time the master releases M_k ``lead`` (default 10) steps before t_k. "wall" is
the launcher's whole run, start-up and shutdown included (what ``make demo``
takes). With a transport delay d >= 1 the slave may publish S_{k+1} before M_k is
released (it needs M_{k-d} only), so a latency can be negative.

Before each real-time row the machine's own wake-up jitter is measured
(``wake_jitter``: a plain Python loop sleeping to 1-ms deadlines, nothing else in
it) and printed beside it: what the machine alone allows at that moment. During
the row the hypervisor's steal time is sampled (``hypervisor_steal``: the CPU
time taken from this virtual machine, from /proc/stat): its share of the CPUs'
time over the run, and the most taken in one 50-ms window (CPU-ms, both CPUs).
A virtual CPU descheduled for tens of milliseconds stalls the ring whatever it
does: on the development machine one 70-s row lost 14 % of the CPUs' time to
it (2.4 % on average since boot), and the plain loop's worst wake-up beside it
was 48 ms (2-8 ms an hour before).

The naive 3-process ring (bench/naive_ring.py: each node spun by ``rclpy.spin``, message objects, no launcher)
is the yardstick of the composed ring's speed; the ratios of the as-fast-as-possible rows close the table.

``python bench/bench_graph.py NAME-SUBSTRING ...`` runs only the rows whose name
contains one of the substrings.

With ``COLPITTS_BASELINE=DIR`` (a checkout of an earlier commit, built), the
same runs of that tree's launcher are measured in the same session, as rows
marked "baseline" (its one layout is one process per node).

The real-time rows marked in ``REFERENCED`` are each followed at once by the same
run of a pinned reference commit (``REFERENCE_COMMIT``, or
``COLPITTS_REFERENCE_COMMIT``; "" skips them): its sources, checked out with
``git worktree add --detach`` in a temporary directory, put first on PYTHONPATH
over this tree's build (the message package is the same), so that the machine's
load of the moment weighs on both alike. Compare a row with the "ref" row below
it, not with another session's.

The "split" rows run one graph over two hosts (``tests/netns.py``: two network
namespaces joined by a veth pair, root only): the master on A, a member
(``--join --nodes master``), the slave and the controller on B, the driver,
recording, each host's nodes in one container (the composed layout, its
real-time setup: SCHED_FIFO, the recorder below the ring), as one host runs at
its best. Beside them, the same runs on one host, in either layout, recording.
Their figures come from the bag, the same way for both (``bag_figures``: the
messages' publish stamps, one kernel clock for both namespaces here): steps/s
over M_0 published -> S_N published, latency M_k -> S_{k+1}, a step late when
S_{k+1} came after M_0's stamp + (k + 1) h (M_0 is released at the run's t0).
(The split run's own summary has the figures too, from the master's clock.)
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from tempfile import TemporaryDirectory

import naive_ring

ROOT = Path(__file__).resolve().parent.parent
# main before the real-time setup (SCHED_FIFO by default, the recorder below the ring) and the stall trace.
REFERENCE_COMMIT = "5560117"
# Each followed by the same run of the reference commit.
REFERENCED = ("composed, 1 kHz, 70 s, --record", "composed, 1 kHz, 20 s, --foxglove")

AFAP = ["--duration", "20", "--rtf", "0", "--enable-at", "5"]
AFAP_STEPS = 20_000  # AFAP's 20 s at 1 kHz
NAIVE = "naive 3-process ring, as fast as possible"
REAL_TIME_70 = ["--duration", "70", "--rtf", "1", "--enable-at", "20"]
REAL_TIME_20 = ["--duration", "20", "--rtf", "1", "--enable-at", "5"]

RUNS = [
    (
        "composed, as fast as possible",
        ["--layout", "composed", *AFAP],
        ">= 5000 steps/s, >= 7x naive, >= 2.5x separate",
    ),
    ("separate, as fast as possible", ["--layout", "separate", *AFAP], "-"),
    # The yardstick (bench/naive_ring.py): three processes each spun by rclpy.spin, message objects; no launcher.
    (NAIVE, [], "-"),
    ("baseline, as fast as possible", AFAP, "-"),
    ("composed, 1 kHz, 70 s", ["--layout", "composed", *REAL_TIME_70], "<= 0.1 % late, wall <= 75 s"),
    ("composed, 1 kHz, 70 s, --record", ["--layout", "composed", *REAL_TIME_70, "--record"], "<= 7 late, <= 10 ms"),
    ("separate, 1 kHz, 20 s", ["--layout", "separate", *REAL_TIME_20], "better than baseline"),
    ("baseline, 1 kHz, 20 s", REAL_TIME_20, "-"),
    # A transport delay of 2 steps lets the ring pipeline (the slave needs U_k = law(M_{k-2}, S_{k-2})).
    ("separate, as fast as possible, d = 2", ["--layout", "separate", *AFAP, "--delay-steps", "2"], "-"),
    ("separate, 1 kHz, 20 s, d = 2", ["--layout", "separate", *REAL_TIME_20, "--delay-steps", "2"], "<< late of d = 0"),
    ("composed, 1 kHz, 20 s, d = 2", ["--layout", "composed", *REAL_TIME_20, "--delay-steps", "2"], "-"),
    # The live view's bridge receiving every message (no WebSocket client here; port 0: any free one).
    ("composed, 1 kHz, 20 s, --foxglove", ["--layout", "composed", *REAL_TIME_20, "--foxglove", "0"], "~ without"),
    ("separate, 1 kHz, 20 s, --foxglove", ["--layout", "separate", *REAL_TIME_20, "--foxglove", "0"], "~ without"),
    # The baseline's lead (2), to tell the lead's share from the rest.
    ("composed, 1 kHz, 20 s, lead 2", ["--layout", "composed", *REAL_TIME_20, "--lead", "2"], "-"),
    ("separate, 1 kHz, 20 s, lead 2", ["--layout", "separate", *REAL_TIME_20, "--lead", "2"], "-"),
]
# One run over two hosts (network namespaces) against the same run on one host, figures from the bag of each: the
# split run with each host's nodes in one container (the composed layout's process, real-time setup and all, as on
# one host at its best), beside one host in either layout. Rows: (name, layout, args, target).
SPLIT_RUNS = [
    ("one host, separate, as fast as possible", "separate", AFAP, "-"),
    ("split A|B, as fast as possible", "composed", AFAP, ">= 0.8x one host separate"),
    ("one host, separate, 1 kHz, 20 s, d = 0", "separate", REAL_TIME_20, "-"),
    ("one host, composed, 1 kHz, 20 s, d = 0", "composed", REAL_TIME_20, "-"),
    ("split A|B, 1 kHz, 20 s, d = 0", "composed", REAL_TIME_20, "report"),
    ("one host, separate, 1 kHz, 20 s, d = 2", "separate", [*REAL_TIME_20, "--delay-steps", "2"], "-"),
    ("one host, composed, 1 kHz, 20 s, d = 2", "composed", [*REAL_TIME_20, "--delay-steps", "2"], "-"),
    ("split A|B, 1 kHz, 20 s, d = 2", "composed", [*REAL_TIME_20, "--delay-steps", "2"], "late <= one host's"),
]


def _baseline_command() -> list[str] | None:
    root = os.environ.get("COLPITTS_BASELINE")
    if not root:
        return None
    # A clean environment: the baseline's env.sh sets up its own overlay, nothing of this tree may leak in.
    keep = {k: os.environ[k] for k in ("PATH", "HOME", "ROS_DOMAIN_ID") if k in os.environ}
    env = [f"{k}={v}" for k, v in keep.items()] + ["COLPITTS_SKIP_SETUP=1"]
    return ["env", "-i", *env, str(Path(root) / "env.sh"), "python", "-m", "colpitts_bringup"]


@contextmanager
def reference_tree(commit: str) -> Iterator[Path | None]:
    """The sources of ``commit`` in a temporary git worktree (removed afterwards); None if ``commit`` is ""."""
    if not commit:
        yield None
        return
    with TemporaryDirectory(prefix="bench_reference_") as tmp:
        tree = Path(tmp) / "tree"
        git = ["git", "-C", str(ROOT)]
        subprocess.run([*git, "worktree", "add", "--detach", "--quiet", str(tree), commit], check=True)
        try:
            yield tree
        finally:
            subprocess.run([*git, "worktree", "remove", "--force", str(tree)], check=False)


def _reference_env(tree: Path) -> dict[str, str]:
    """This environment with the reference tree's package sources first on PYTHONPATH."""
    packages = [str(setup.parent) for setup in sorted((tree / "ros2_ws" / "src").glob("*/setup.py"))]
    return {**os.environ, "PYTHONPATH": os.pathsep.join([*packages, os.environ.get("PYTHONPATH", "")])}


def launch(name: str, args: list[str], bag_dir: Path, *, reference: Path | None = None) -> dict | None:
    env = None
    if name.startswith("baseline"):
        command = _baseline_command()
        if command is None:
            return None
    else:
        command = [sys.executable, "-m", "colpitts_bringup"]
        if reference is not None:
            env = _reference_env(reference)
    if args and args[-1] == "--record":
        args = [*args, str(bag_dir / name.replace(" ", "_").replace(",", ""))]
    started = time.perf_counter()
    result = subprocess.run(
        [*command, *args, "--json"], capture_output=True, text=True, timeout=900, check=False, env=env
    )
    if result.returncode != 0:
        raise RuntimeError(f"{name}: launcher failed ({result.returncode}): {result.stderr[-2000:]}")
    summary = json.loads(result.stdout)
    summary["launcher_wall_s"] = time.perf_counter() - started
    return summary


def wake_jitter(*, seconds: float = 3.0, period: float = 1e-3) -> tuple[float, float]:
    """(max, p99) lateness in ms of a plain Python loop waking at t0 + k * period for ``seconds``.

    Each wake-up sleeps to its own deadline (``time.sleep`` of what is left on CLOCK_MONOTONIC); the lateness is
    the time past the deadline at which the loop runs again. No ROS, no work: the machine's own jitter.
    """
    start = time.monotonic()
    lateness = []
    for k in range(1, round(seconds / period) + 1):
        deadline = start + k * period
        left = deadline - time.monotonic()
        if left > 0.0:
            time.sleep(left)
        lateness.append(time.monotonic() - deadline)
    lateness.sort()
    p99 = lateness[min(len(lateness) - 1, math.ceil(0.99 * len(lateness)) - 1)]
    return 1e3 * lateness[-1], 1e3 * p99


@contextmanager
def hypervisor_steal(*, period: float = 0.05) -> Iterator[dict[str, float]]:
    """For the ``with`` block, the CPU time the hypervisor took from this machine (/proc/stat's steal, summed over
    the CPUs), sampled every ``period`` s by a thread: ``share`` (% of the CPUs' time over the block) and
    ``worst_ms`` (the most CPU-ms taken in one period), filled in when the block ends. Zeros where /proc/stat has
    no steal (not a virtual machine)."""

    def steal_ms() -> float:
        with open("/proc/stat") as stat:
            fields = stat.readline().split()
        return int(fields[8]) * 1e3 / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else 0.0

    figures = {"share": 0.0, "worst_ms": 0.0}
    done = threading.Event()
    first = last = steal_ms()
    started = time.monotonic()

    def sample() -> None:
        nonlocal last
        while not done.wait(period):
            now = steal_ms()
            figures["worst_ms"] = max(figures["worst_ms"], now - last)
            last = now

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        yield figures
    finally:
        done.set()
        sampler.join()
        cpu_ms = 1e3 * (time.monotonic() - started) * (os.cpu_count() or 1)
        figures["share"] = 100.0 * (steal_ms() - first) / cpu_ms


def bag_figures(bag: Path, *, rtf: float) -> dict:
    """Steps/s, late steps and latency p50/p99 (ms) of the run recorded in ``bag``, from its publish stamps."""
    import numpy as np

    from colpitts_analysis.bag import open_bag
    from colpitts_graph.topics import MASTER_STATE_TOPIC, SLAVE_STATE_TOPIC, absolute_name

    topics = {absolute_name(MASTER_STATE_TOPIC): "master", absolute_name(SLAVE_STATE_TOPIC): "slave"}
    stamps: dict[str, dict[int, int]] = {"master": {}, "slave": {}}
    for raw, message in open_bag(bag).decoded(list(topics)):
        stamps[topics[raw.topic]][int(message.step)] = raw.publish_time_ns
    n = min(max(stamps["master"]), max(stamps["slave"]))  # steps 0..n: M_k and S_{k+1} of k < n
    master = np.array([stamps["master"][k] for k in range(n)], dtype=np.int64)
    finished = np.array([stamps["slave"][k + 1] for k in range(n)], dtype=np.int64)
    latency_ms = (finished - master) / 1e6
    late = None
    if rtf > 0:
        deadline = master[0] + (np.arange(n) + 1) * 1e6  # h = 1 ms
        late = int(np.count_nonzero(finished > deadline))
    return {
        "achieved_rate_hz": n / ((finished[-1] - master[0]) / 1e9),
        "overruns": late,
        "steps": n,
        "latency_ms_p50": float(np.percentile(latency_ms, 50)),
        "latency_ms_p99": float(np.percentile(latency_ms, 99)),
    }


def split_launch(name: str, layout: str, args: list[str], bag: Path) -> dict:
    """``args`` as one run over two hosts (``name`` starts with "split": each host's nodes in ``layout``) or on one
    host in ``layout``, recording into ``bag``; its ``bag_figures`` and wall time."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from netns import linked_hosts

    command = [sys.executable, "-m", "colpitts_bringup", "--discovery-window", "0.5"]
    started = time.perf_counter()
    if not name.startswith("split"):
        launch(name, ["--layout", layout, *args, "--record", str(bag)], bag.parent)
    else:
        with linked_hosts(str(os.getpid()), [("a", "b", 0)]) as hosts:
            a, b = hosts["a"], hosts["b"]
            member = subprocess.Popen(
                a.command([*command, "--join", "--nodes", "master", "--layout", layout, "--peers", b.address]),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
            driver = subprocess.run(
                b.command(
                    [
                        *command,
                        "--nodes",
                        "slave,controller",
                        "--layout",
                        layout,
                        "--peers",
                        a.address,
                        *args,
                        "--record",
                        str(bag),
                        "--json",
                    ]
                ),
                capture_output=True,
                text=True,
                timeout=900,
                check=False,
            )
            _, member_err = member.communicate(timeout=60)
            if driver.returncode != 0 or member.returncode != 0:
                raise RuntimeError(f"{name}: failed: {driver.stderr[-1500:]} {member_err[-500:]}")
    rtf = float(args[args.index("--rtf") + 1])
    return bag_figures(bag, rtf=rtf) | {"launcher_wall_s": time.perf_counter() - started}


def _cell(value: object, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def main() -> None:
    print(
        f"{'run':<34} {'steps/s':>8} {'late':>6} {'late %':>7} {'episodes':>8} {'worst ms':>8} {'caught up':>9} "
        f"{'lat p50':>8} {'lat p99':>8} {'wall s':>7} {'jitter max/p99 ms':>17} {'steal %/worst ms':>16}  target"
    )
    chosen = sys.argv[1:]
    commit = os.environ.get("COLPITTS_REFERENCE_COMMIT", REFERENCE_COMMIT)
    layout_rates: dict[str, float] = {}
    with TemporaryDirectory(prefix="bench_graph_") as tmp, reference_tree(commit) as reference:
        for name, args, target in RUNS:
            if chosen and not any(part in name for part in chosen):
                continue
            rows = [(name, args, target, None)]
            if reference is not None and name in REFERENCED:
                rows.append((f"ref {commit}, {name.removeprefix('composed, ')}", args, "-", reference))
            for row_name, row_args, row_target, tree in rows:
                rate = _measure_row(row_name, row_args, row_target, Path(tmp), reference=tree)
                if rate is not None:
                    layout_rates[row_name] = rate
        composed = layout_rates.get("composed, as fast as possible")
        for other in ("separate, as fast as possible", NAIVE):
            if composed is not None and other in layout_rates:
                print(f"composed / {other}: {composed / layout_rates[other]:.2f}x (same run)")

        if os.geteuid() != 0:
            print("split rows: not run (they need root for ip netns)")
            return
        rates: dict[str, float] = {}
        for name, layout, args, target in SPLIT_RUNS:
            if chosen and not any(part in name for part in chosen):
                continue
            s = split_launch(name, layout, args, Path(tmp) / name.replace(" ", "_").replace(",", "").replace("|", ""))
            rates[name] = s["achieved_rate_hz"]
            if name == "split A|B, as fast as possible" and "one host, separate, as fast as possible" in rates:
                target += f": {s['achieved_rate_hz'] / rates['one host, separate, as fast as possible']:.2f}x"
            _row(name, s, "-", target)


def _measure_row(name: str, args: list[str], target: str, bag_dir: Path, *, reference: Path | None) -> float | None:
    """One row: the machine's wake-up jitter just before a real-time run, then the run's figures; its steps/s."""
    if name == NAIVE:
        rate = naive_ring.run(AFAP_STEPS)
        print(f"{name:<34} {rate:>8.0f} {'(bench/naive_ring.py)':>61}  {target}")
        return rate
    jitter = steal = "-"
    real_time = "--rtf" in args and args[args.index("--rtf") + 1] == "1"
    if real_time:
        jitter = "{:.2f} / {:.2f}".format(*wake_jitter())
    try:
        with hypervisor_steal() as stolen:
            s = launch(name, args, bag_dir, reference=reference)
        if real_time:
            steal = f"{stolen['share']:.1f} / {stolen['worst_ms']:.0f}"
    except RuntimeError as failure:
        if reference is None:
            raise
        # The reference may fail where this tree does not (its recorder lost messages at load 18): a row that says so.
        last = [line for line in str(failure).splitlines() if "error" in line][-1:]
        print(f"{name:<34} failed: {last[0] if last else failure}  (machine jitter {jitter} ms)")
        return None
    if s is None:
        print(f"{name:<34} (set COLPITTS_BASELINE=DIR to measure an earlier commit here)")
        return None
    _row(name, s, jitter, target, steal)
    return s["achieved_rate_hz"]


def _row(name: str, s: dict, jitter: str, target: str, steal: str = "-") -> None:
    late = s["overruns"]
    share = None if late is None else 100.0 * late / s["steps"]
    caught_up = s.get("caught_up")
    print(
        f"{name:<34} {_cell(s['achieved_rate_hz'], '.0f'):>8} {_cell(late, 'd'):>6} {_cell(share, '.3f'):>7} "
        f"{_cell(s.get('late_episodes'), 'd'):>8} {_cell(s.get('lateness_ms_max'), '.2f'):>8} "
        f"{'-' if caught_up is None else ('yes' if caught_up else 'no'):>9} "
        f"{_cell(s['latency_ms_p50'], '.3f'):>8} {_cell(s['latency_ms_p99'], '.3f'):>8} "
        f"{s['launcher_wall_s']:>7.1f} {jitter:>17} {steal:>16}  {target}",
        flush=True,
    )


if __name__ == "__main__":
    main()
