"""The figure of docs/adaptive-law.md and the README: error and estimates under mismatch, the paper's law against
the adaptive law (the reference path, 40 s, k1 = 0, k3 = 2.5188, controller on from 0).

    ./env.sh python scripts/adaptive_figure.py docs/figures/adaptive/mismatch.png
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from colpitts_core.adaptive import PAPER_LAW, adaptive_law
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.gains import Gains
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate

GAINS = Gains(k1=0.0, k3=2.5188)
SLAVES = {
    "a +10 % (matched)": (0.1, 0.0, 0.0, 0.0, 0.0),
    "a, b, c, d +5 %": (0.05, 0.05, 0.05, 0.05, 0.0),
}


def main(path: str) -> None:
    figure, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for column, (title, deviation) in enumerate(SLAVES.items()):
        slave = with_mismatch(PAPER_PARAMS, deviation)
        for law, colour in ((PAPER_LAW, "tab:grey"), (adaptive_law(), "tab:red")):
            run = simulate(Scenario(t_final=40.0, conditions=Conditions(slave_params=slave), law=law), GAINS)
            axes[0, column].semilogy(run.t, np.linalg.norm(run.error, axis=1), color=colour, lw=0.6, label=law.name)
            if law.is_adaptive:
                truth = np.array(slave.as_tuple()[:4])
                nominal = np.array(PAPER_PARAMS.as_tuple()[:4])
                for i, name in enumerate("abcd"):
                    axes[1, column].plot(
                        run.t[:-1], (run.estimates[:, i] - nominal[i]) / nominal[i] * 100, lw=0.8, label=f"{name}^"
                    )
                    axes[1, column].axhline((truth[i] - nominal[i]) / nominal[i] * 100, color="k", lw=0.4, ls=":")
        axes[0, column].set(title=f"slave {title}", ylabel="|e(t)|")
        axes[1, column].set(xlabel="t (s)", ylabel="estimate - nominal (% of nominal); dotted: the slave's")
        axes[0, column].legend()
        axes[1, column].legend()
    figure.tight_layout()
    figure.savefig(path, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1])
