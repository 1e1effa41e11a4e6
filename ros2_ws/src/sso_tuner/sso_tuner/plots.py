"""Fig. 4 of the paper: best TSS so far against iteration, SSO and PSO, drawn with matplotlib's Agg backend."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display

import matplotlib.pyplot as plt
import numpy as np

COLOURS = {"sso": "tab:blue", "pso": "tab:orange"}
# Excesses below this are drawn at it (a log axis cannot show the zero of the best run itself).
EXCESS_FLOOR = 1e-12


def plot_convergence(records: Sequence[dict[str, object]], path: Path) -> None:
    """Best-so-far TSS of every run (thin) and the mean over runs (thick), per algorithm, in three panels.

    Left: TSS against iteration, as the paper plots it. Middle: the excess over the lowest TSS any run found
    against iteration, on a log scale, where the final accuracies can be told apart. Right: the same excess
    against evaluations, the comparison at equal cost (an SSO stage costs NP (5 + K) evaluations, a PSO
    iteration NP).
    """
    floor = min(float(r["tss"]) for r in records)
    figure, (left, middle, right) = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    for algorithm in dict.fromkeys(r["algorithm"] for r in records):
        runs = [r for r in records if r["algorithm"] == algorithm]
        histories = np.array([r["history"] for r in runs], dtype=float)
        nfev = np.array([r["history_nfev"] for r in runs], dtype=float)
        excess = np.maximum(histories - floor, EXCESS_FLOOR)
        iterations = np.arange(histories.shape[1])
        colour = COLOURS.get(algorithm)
        label = f"{algorithm.upper()} (mean of {len(runs)} runs)"
        for i in range(len(runs)):
            left.plot(iterations, histories[i], color=colour, alpha=0.25, linewidth=0.8)
            middle.semilogy(iterations, excess[i], color=colour, alpha=0.25, linewidth=0.8)
            right.loglog(nfev[i], excess[i], color=colour, alpha=0.25, linewidth=0.8)
        left.plot(iterations, histories.mean(axis=0), color=colour, linewidth=2.0, label=label)
        middle.semilogy(
            iterations,
            np.maximum(histories.mean(axis=0) - floor, EXCESS_FLOOR),
            color=colour,
            linewidth=2.0,
            label=label,
        )
        right.loglog(
            nfev.mean(axis=0),
            np.maximum(histories.mean(axis=0) - floor, EXCESS_FLOOR),
            color=colour,
            linewidth=2.0,
            label=label,
        )
    excess_label = f"best TSS so far - {floor:.9f}"
    left.set(xlabel="iteration", ylabel="best TSS so far", title="Convergence (the paper's Fig. 4)")
    middle.set(xlabel="iteration", ylabel=excess_label, title="Excess over the best run, per iteration")
    right.set(xlabel="evaluations", ylabel=excess_label, title="Excess over the best run, per evaluation")
    for axes in (left, middle, right):
        axes.grid(True, alpha=0.3)
        axes.legend()
    figure.savefig(path, dpi=110)
    plt.close(figure)
