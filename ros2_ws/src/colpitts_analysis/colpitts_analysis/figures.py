"""PNG figures of a recorded run (matplotlib, Agg backend): the paper's Fig. 5 and Fig. 3, and x of both.

- ``errors.png``: e1, e2, e3 against t, the enable time marked (Fig. 5);
- ``phase.png``: the master's phase portrait, a 3-D (x, y, z) projection and x-z (Fig. 3);
- ``sync_x.png``: master x and slave x against t.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from colpitts_analysis.run import BagRun

FIGURES = ("errors.png", "phase.png", "sync_x.png")


def _mark_enable(ax: plt.Axes, run: BagRun) -> None:
    if run.enable_step is not None:
        ax.axvline(run.enable_step * run.dt, color="0.5", linestyle="--", linewidth=0.8, label="controller on")


def errors_figure(run: BagRun, path: Path) -> None:
    """e1, e2, e3 = master - slave against t, one panel each."""
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 6.5))
    for i, ax in enumerate(axes):
        ax.plot(run.t, run.error[:, i], linewidth=0.8)
        _mark_enable(ax, run)
        ax.set_ylabel(f"$e_{i + 1}$")
        ax.grid(True, linewidth=0.3)
    axes[0].set_title("Error states e = master - slave (paper Fig. 5)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def phase_figure(run: BagRun, path: Path) -> None:
    """The master's attractor: (x, y, z) in 3-D and the x-z projection."""
    fig = plt.figure(figsize=(11, 5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    x, y, z = run.master.T
    ax3.plot(x, y, z, linewidth=0.4)
    ax3.set_xlabel("x")
    ax3.set_ylabel("y")
    ax3.set_zlabel("z")
    ax3.set_title("Master phase portrait (paper Fig. 3)")
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.plot(x, z, linewidth=0.4)
    ax2.set_xlabel("x")
    ax2.set_ylabel("z")
    ax2.set_title("x-z projection")
    ax2.grid(True, linewidth=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def sync_figure(run: BagRun, path: Path) -> None:
    """Master x and slave x against t."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(run.t, run.master[:, 0], linewidth=0.8, label="master x")
    ax.plot(run.t, run.slave[:, 0], linewidth=0.8, linestyle="--", label="slave x")
    _mark_enable(ax, run)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x")
    ax.set_title("Master and slave x")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(True, linewidth=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_figures(run: BagRun, out_dir: Path) -> list[Path]:
    """Write the three PNGs into ``out_dir`` (created); return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / name for name in FIGURES]
    for draw, path in zip((errors_figure, phase_figure, sync_figure), paths, strict=True):
        draw(run, path)
    return paths
