"""The figures, drawn with matplotlib's Agg backend: Fig. 4 of the paper (best TSS so far against iteration, SSO and
PSO) and the robustness study's (TSS against delay and against mismatch, delay margins of three gain sets)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display

import matplotlib.pyplot as plt
import numpy as np

COLOURS = {"sso": "tab:blue", "pso": "tab:orange"}
GAIN_COLOURS = {"paper": "tab:grey", "nominal": "tab:blue", "robust": "tab:green", "adaptive": "tab:red"}
GAIN_MARKERS = {"paper": "s", "nominal": "o", "robust": "^", "adaptive": "D"}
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


def _study_caption(results: dict[str, object]) -> str:
    setup = results["setup"]
    return f"h = {setup['dt'] * 1000:g} ms, t_f = {setup['t_final']:g} s, controller on from {setup['enable_at']:g} s"


def plot_tss_against_delay(results: dict[str, object], labels: dict[str, str], path: Path) -> None:
    """TSS against the transport delay in ms, one line per gain set (``labels``: name -> legend text)."""
    delay = results["delay"]
    figure, axes = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
    for name, label in labels.items():
        tss = np.array(delay["tss"][name], dtype=float)  # None (diverged) is drawn as a gap
        axes.plot(delay["delays_ms"], tss, marker=GAIN_MARKERS[name], color=GAIN_COLOURS[name], label=label)
    axes.set(
        xlabel="transport delay d·h (ms)",
        ylabel="TSS (eq. 14)",
        title=f"TSS against transport delay, slave on the master's parameters\n({_study_caption(results)})",
    )
    axes.grid(True, alpha=0.3)
    axes.legend()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_tss_against_mismatch(results: dict[str, object], labels: dict[str, str], path: Path) -> None:
    """Mean TSS (line) and best-worst band over the held-out slaves against the mismatch tolerance, log scale."""
    mismatch, setup = results["mismatch"], results["setup"]
    percent = 100.0 * np.array(mismatch["tolerances"])
    figure, axes = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
    for name, label in labels.items():
        colour = GAIN_COLOURS[name]
        best, worst = (np.array(mismatch[s][name], dtype=float) for s in ("best", "worst"))
        axes.fill_between(percent, best, worst, color=colour, alpha=0.15, linewidth=0)
        axes.semilogy(percent, mismatch["mean"][name], marker=GAIN_MARKERS[name], color=colour, label=label)
    axes.set(
        xlabel="slave mismatch tolerance r (%): each of a..e uniform within ±r of the master's",
        ylabel="TSS (eq. 14), log scale",
        title=f"TSS against slave mismatch: mean (line), best to worst (band) of {setup['eval_samples']} slaves\n"
        f"({_study_caption(results)}, no delay)",
    )
    axes.grid(True, which="both", alpha=0.3)
    axes.legend()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_delay_margins(results: dict[str, object], labels: dict[str, str], path: Path) -> None:
    """The delay margin of each gain set in ms, as horizontal bars with their values ("none": not even d = 0)."""
    setup = results["setup"]
    names = list(labels)
    margins = [results["gain_sets"][name]["delay_margin_ms"] for name in names]
    figure, axes = plt.subplots(figsize=(8.5, 3.6), constrained_layout=True)
    bars = axes.barh(range(len(names)), [m or 0.0 for m in margins], color=[GAIN_COLOURS[n] for n in names])
    axes.bar_label(bars, labels=["none" if m is None else f"{m:g} ms" for m in margins], padding=3)
    axes.set_yticks(range(len(names)), [labels[name].replace(" (", "\n(") for name in names])
    axes.invert_yaxis()
    axes.set_xlim(0.0, 1.2 * max(max(m or 0.0 for m in margins), 1.0))
    axes.set_xlabel("delay margin (ms)")
    figure.suptitle(
        "Delay margin: the largest delay up to which every delay ends synchronised\n"
        f"(ideal loop, RMS error over the last second <= {setup['margin_threshold']:g}; {_study_caption(results)})"
    )
    axes.grid(True, axis="x", alpha=0.3)
    figure.savefig(path, dpi=110)
    plt.close(figure)
