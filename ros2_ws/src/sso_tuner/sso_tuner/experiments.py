"""The paper's protocol (section 6, Tables 1-2, Fig. 4): seeded runs of SSO and PSO, their statistics, the files.

Run r (r = 1..runs) of each algorithm uses seed ``base_seed + r - 1``, so SSO and PSO see the same seeds. One
``BatchEvaluator`` serves every run (the master trajectory is computed once); a run's seconds are its own
optimisation time. Statistics per algorithm: the best and the worst run (lowest and highest TSS), and the mean and
the population standard deviation (ddof = 0) of each column over the runs.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from colpitts_core.batch import BatchEvaluator
from colpitts_core.gains import PAPER_GAINS
from sso_tuner.tuning import ALGORITHMS, TuningSetup, progress_callback, result_record, tune

COLUMNS = ("k1", "k3", "tss", "nfev", "wall_s")
STATISTICS = ("best", "worst", "mean", "std")
# The paper's Tables 1-2 (k1, k3, TSS of experiments 1-10), for the side-by-side table of docs/tuner.md.
PAPER_TABLES = {
    "sso": [
        (2.8642e-05, 2.4988, 42.3754),
        (PAPER_GAINS.k1, PAPER_GAINS.k3, 42.3754),
        (1.0327e-06, 2.4981, 42.3754),
        (5.2964e-06, 2.4916, 42.3755),
        (4.8248e-06, 2.4978, 42.3754),
        (1.2834e-06, 2.4975, 42.3754),
        (1.1684e-06, 2.496, 42.3754),
        (1.4593e-05, 2.4947, 42.3754),
        (2.8652e-06, 2.498, 42.3754),
        (1.5512e-05, 2.4974, 42.3754),
    ],
    "pso": [
        (0.096789, 2.6962, 42.5193),
        (0.025651, 2.5226, 42.4102),
        (0.025559, 2.1146, 42.4988),
        (0.010515, 2.6926, 42.4042),
        (0.016949, 2.5962, 42.4039),
        (0.011816, 2.4675, 42.396),
        (0.065559, 2.5367, 42.4675),
        (0.015606, 2.446, 42.4129),
        (0.29803, 2.9554, 42.9509),
        (0.26078, 2.3763, 42.9131),
    ],
}


def run_experiments(
    setup: TuningSetup,
    *,
    runs: int,
    algorithms: Sequence[str] = tuple(ALGORITHMS),
    evaluator: BatchEvaluator | None = None,
    on_iteration: Callable[[], None] | None = None,
) -> list[dict[str, object]]:
    """``runs`` seeded runs of each algorithm under ``setup`` (its algorithm and seed are replaced per run).

    Returns one ``result_record`` per run, with ``"run"`` (1-based) added, SSO runs first. ``on_iteration()`` is
    called after every iteration of every run (a progress bar).
    """
    if evaluator is None:
        evaluator = BatchEvaluator(setup.scenario)
    callback = progress_callback(on_iteration)
    records = []
    for algorithm in algorithms:
        for run in range(1, runs + 1):
            run_setup = replace(setup, algorithm=algorithm, seed=setup.seed + run - 1)
            result = tune(run_setup, evaluator=evaluator, callback=callback)
            records.append({"run": run, **result_record(run_setup, result)})
    return records


def summarise(records: Sequence[dict[str, object]]) -> dict[str, dict[str, dict[str, float]]]:
    """Per algorithm: ``best``/``worst`` (the rows of the lowest/highest TSS) and ``mean``/``std`` of each column."""
    summary = {}
    for algorithm in dict.fromkeys(r["algorithm"] for r in records):
        rows = [r for r in records if r["algorithm"] == algorithm]
        table = np.array([[float(r[c]) for c in COLUMNS] for r in rows])
        tss = table[:, COLUMNS.index("tss")]
        summary[algorithm] = {
            "best": dict(zip(COLUMNS, table[int(np.argmin(tss))].tolist(), strict=True)),
            "worst": dict(zip(COLUMNS, table[int(np.argmax(tss))].tolist(), strict=True)),
            "mean": dict(zip(COLUMNS, table.mean(axis=0).tolist(), strict=True)),
            "std": dict(zip(COLUMNS, table.std(axis=0).tolist(), strict=True)),
        }
    return summary


def _cells(values: dict[str, object]) -> list[str]:
    return [
        f"{float(values['k1']):.4e}",
        f"{float(values['k3']):.6f}",
        f"{float(values['tss']):.9f}",
        f"{float(values['nfev']):.0f}",
        f"{float(values['wall_s']):.2f}",
    ]


def format_table(records: Sequence[dict[str, object]], summary: dict[str, dict[str, dict[str, float]]]) -> str:
    """Tables 1-2 as one Markdown table: per run k1, k3, TSS, evaluations, seconds; then best/worst/mean/std."""
    lines = ["| Algorithm | Experiment | k1 | k3 | TSS | Evaluations | Seconds |", "|---|---|---|---|---|---|---|"]
    for algorithm, stats in summary.items():
        label = f"{algorithm.upper()} (k2 = 0)"
        for r in (r for r in records if r["algorithm"] == algorithm):
            lines.append(f"| {label} | {r['run']} | " + " | ".join(_cells(r)) + " |")
            label = ""
        for name in STATISTICS:
            lines.append(f"| | {name} | " + " | ".join(_cells(stats[name])) + " |")
    return "\n".join(lines) + "\n"


def write_outputs(out_dir: Path, records: Sequence[dict[str, object]]) -> dict[str, Path]:
    """Write ``table.md``, ``results.csv``, ``results.json`` and ``convergence.png`` into ``out_dir``.

    The CSV has one row per run (``row`` = the run number) and per statistic (``row`` = best, worst, mean, std);
    the JSON has the full run records (histories included) and the summary.
    """
    from sso_tuner.plots import plot_convergence  # matplotlib only when files are written

    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarise(records)
    paths = {name: out_dir / name for name in ("table.md", "results.csv", "results.json", "convergence.png")}
    paths["table.md"].write_text(format_table(records, summary))
    with paths["results.csv"].open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["algorithm", "row", "seed", *COLUMNS])
        for algorithm, stats in summary.items():
            for r in (r for r in records if r["algorithm"] == algorithm):
                writer.writerow([algorithm, r["run"], r["seed"], *(r[c] for c in COLUMNS)])
            for name in STATISTICS:
                writer.writerow([algorithm, name, "", *(stats[name][c] for c in COLUMNS)])
    paths["results.json"].write_text(json.dumps({"runs": list(records), "summary": summary}, indent=1) + "\n")
    plot_convergence(records, paths["convergence.png"])
    return paths
