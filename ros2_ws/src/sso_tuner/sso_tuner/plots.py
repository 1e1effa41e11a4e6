"""Fig. 4 of the paper: best TSS so far against iteration, SSO and PSO, drawn with matplotlib's Agg backend."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display

import matplotlib.pyplot as plt
import numpy as np

COLOURS = {"sso": "tab:blue", "pso": "tab:orange"}


def plot_convergence(records: Sequence[dict[str, object]], path: Path) -> None:
    """Best-so-far TSS against iteration for every run (thin) and the mean over runs (thick), per algorithm.

    Left: the TSS itself, as the paper plots it. Right: its excess over the lowest TSS any run found, on a log
    scale, where the two algorithms' final accuracies can be told apart.
    """
    floor = min(float(r["tss"]) for r in records)
    figure, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for algorithm in dict.fromkeys(r["algorithm"] for r in records):
        histories = np.array([r["history"] for r in records if r["algorithm"] == algorithm], dtype=float)
        iterations = np.arange(histories.shape[1])
        colour = COLOURS.get(algorithm)
        for history in histories:
            left.plot(iterations, history, color=colour, alpha=0.25, linewidth=0.8)
            right.semilogy(iterations, np.maximum(history - floor, 1e-12), color=colour, alpha=0.25, linewidth=0.8)
        label = f"{algorithm.upper()} (mean of {len(histories)} runs)"
        left.plot(iterations, histories.mean(axis=0), color=colour, linewidth=2.0, label=label)
        right.semilogy(
            iterations, np.maximum(histories.mean(axis=0) - floor, 1e-12), color=colour, linewidth=2.0, label=label
        )
    left.set(xlabel="iteration", ylabel="best TSS so far", title="Convergence (paper's Fig. 4)")
    right.set(xlabel="iteration", ylabel=f"best TSS so far - {floor:.6f}", title="Excess over the best run")
    for axes in (left, right):
        axes.grid(True, alpha=0.3)
        axes.legend()
    figure.savefig(path, dpi=120)
    plt.close(figure)
