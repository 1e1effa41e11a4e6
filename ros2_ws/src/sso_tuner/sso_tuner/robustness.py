"""The robustness study: how the paper's gains, nominally tuned gains and robustly tuned gains hold up in a
networked loop (transport delay, slave mismatch), and their delay margins.

Three gain sets: the paper's (Table 1, run 2: k1 = 1.4077e-07, k3 = 2.4982), SSO on the TSS of the ideal loop (the
paper's protocol) and SSO on the robust objective (``colpitts_core.robust``; default ``DEFAULT_ROBUST_SET``, the
mean TSS over delays 0 and 20 steps x 4 slaves within +-5 %: 8 conditions). For each:

- TSS against the transport delay d = 0..20 steps (0-20 ms at h = 1 ms), the slave on the master's parameters;
- TSS against the slave mismatch tolerance r = 0, 1, ..., 10 %: mean, best and worst over N held-out slaves
  (default 16, from a seed other than the tuning set's) whose parameters are p_j (1 + r u_ij), u_ij uniform in
  [-1, 1) and the same u for every r (common random numbers, ``colpitts_core.robust.unit_deviations``);
- the delay margin in the ideal loop (``colpitts_core.margin.delay_margin``).

A fourth row puts the nominal SSO gains under the adaptive law (``colpitts_core.adaptive``), through the same
sweeps and margin. Each sweep is one batch call over all its conditions per law. Everything is seeded: the
same options give the same numbers.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from colpitts_core.adaptive import DEFAULT_ADAPTATION_GAIN, adaptation_gain, adaptive_law
from colpitts_core.batch import evaluate_conditions
from colpitts_core.gains import PAPER_GAINS, Gains
from colpitts_core.margin import DEFAULT_THRESHOLD, delay_margin
from colpitts_core.optimize.config import InvalidConfigError, check_int
from colpitts_core.robust import ConditionSet, RobustObjective
from colpitts_core.scenario import Scenario
from sso_tuner.tuning import TuningSetup, progress_callback, result_record, tune

DEFAULT_ROBUST_SET = ConditionSet(delays=(0, 20), mismatch=0.05, samples=4, seed=1)
"""The robust objective's default set: delays 0 and 20 steps x 4 slaves with a..e within +-5 % (8 conditions)."""

DELAYS = tuple(range(21))
"""The delays swept, in steps (0-20 ms at h = 1 ms)."""

TOLERANCES = tuple(i / 100 for i in range(11))
"""The mismatch tolerances swept: 0, 1, ..., 10 %."""

GAIN_SETS = {
    "paper": "paper's gains",
    "nominal": "nominal SSO",
    "robust": "robust SSO",
    "adaptive": "nominal SSO, adaptive law",
}
"""The gain sets compared, in the order of every array of the results, and their names in tables and figures; the
first three close the loop with the paper's law, the last with the adaptive law (docs/adaptive-law.md)."""


@dataclass(frozen=True)
class StudySetup:
    """What the study runs, validated at construction.

    Parameters
    ----------
    robust : TuningSetup
        The robust tuning run (with a ``ConditionSet``); the nominal run is the same without the set, and
        ``robust.scenario`` is the base scenario of every sweep.
    eval_samples : int
        Held-out slaves per mismatch tolerance, >= 1.
    eval_seed : int
        Seed >= 0 of their deviations.
    margin_max_delay_steps : int
        The margin's search: delays 0..this, >= 0 and < n_steps.
    adaptation_gain : float
        The adaptive law's gain, >= 0, of the fourth row (the nominal SSO gains under the adaptive law).
    """

    robust: TuningSetup
    eval_samples: int = 16
    eval_seed: int = 100
    margin_max_delay_steps: int = 500
    adaptation_gain: float = DEFAULT_ADAPTATION_GAIN

    def __post_init__(self) -> None:
        object.__setattr__(self, "adaptation_gain", adaptation_gain(self.adaptation_gain))
        if self.robust.conditions is None:
            raise InvalidConfigError("the robust tuning run needs a set of conditions")
        for name, minimum in (("eval_samples", 1), ("eval_seed", 0), ("margin_max_delay_steps", 0)):
            object.__setattr__(self, name, check_int(name, getattr(self, name), minimum=minimum))
        n_steps = self.robust.scenario.n_steps
        for name, steps in (
            ("margin_max_delay_steps", self.margin_max_delay_steps),
            ("the largest delay swept", DELAYS[-1]),
        ):
            if not steps < n_steps:
                raise InvalidConfigError(f"{name} = {steps} must be < n_steps = {n_steps}: longer than the run")

    @property
    def tunings(self) -> dict[str, TuningSetup]:
        """The two tuning runs: ``nominal`` (the robust run's settings on the TSS of its base scenario), ``robust``."""
        return {"nominal": dataclasses.replace(self.robust, conditions=None, reduce="mean"), "robust": self.robust}


def mismatch_sweep(population: np.ndarray, base: Scenario, *, samples: int, seed: int) -> np.ndarray:
    """TSS (S, len(TOLERANCES), samples) of each candidate (S, 2) with each held-out slave at each tolerance.

    One batch call; tolerance 0 is ``base`` itself (the same for every sample).
    """
    sets = [ConditionSet(mismatch=r, samples=samples, seed=seed) for r in TOLERANCES[1:]]
    tss = evaluate_conditions(population, [base, *(s for each in sets for s in each.scenarios(base))])
    nominal = np.repeat(tss[:, :1, None], samples, axis=2)
    return np.concatenate([nominal, tss[:, 1:].reshape(len(population), len(sets), samples)], axis=1)


def run_study(setup: StudySetup, *, on_iteration: Callable[[], object] | None = None) -> dict[str, object]:
    """Tune the nominal and the robust gains, sweep delay and mismatch, find the margins: the results as JSON.

    ``on_iteration()`` is called after every iteration of both tuning runs (a progress bar).
    """
    callback = progress_callback(on_iteration)
    records = {name: result_record(s, tune(s, callback=callback)) for name, s in setup.tunings.items()}
    gains = {"paper": (PAPER_GAINS.k1, PAPER_GAINS.k3), **{name: (r["k1"], r["k3"]) for name, r in records.items()}}
    gains["adaptive"] = gains["nominal"]
    law = adaptive_law(setup.adaptation_gain)
    paper_base = setup.robust.scenario
    # Each law's rows in their own batch calls: the law is part of the scenario, the gains of the population.
    sweeps = []
    for base, names in (
        (paper_base, ("paper", "nominal", "robust")),
        (dataclasses.replace(paper_base, law=law), ("adaptive",)),
    ):
        population = np.array([gains[name] for name in names])
        sweeps.append(
            (
                evaluate_conditions(population, ConditionSet(delays=DELAYS).scenarios(base)),
                mismatch_sweep(population, base, samples=setup.eval_samples, seed=setup.eval_seed),
                RobustObjective(
                    tuple(dataclasses.replace(s, law=base.law) for s in setup.robust.scenarios),
                    reduce=setup.robust.reduce,
                )(population),
            )
        )
    delay_tss, mismatch_tss, objective = (np.concatenate(parts) for parts in zip(*sweeps))
    base = paper_base
    per_set = {}
    for i, name in enumerate(GAIN_SETS):
        k1, k3 = gains[name]
        margin_base = dataclasses.replace(base, law=law) if name == "adaptive" else base
        margin = delay_margin(
            Gains(k1=k1, k3=k3, b=base.params.b), margin_base, max_delay_steps=setup.margin_max_delay_steps
        )
        per_set[name] = {
            "k1": k1,
            "k3": k3,
            "tss_ideal": _finite_or_none(delay_tss[i, 0]),
            "robust_objective": _finite_or_none(objective[i]),
            "delay_margin_steps": margin.delay_steps,
            "delay_margin_ms": margin.delay_ms,
            "delay_margin_at_search_limit": margin.at_search_limit,
            "tuning": records.get(name),
        }
    return {
        "setup": {
            "dt": base.dt,
            "t_final": base.t_final,
            "enable_at": base.enable_at,
            "seed": setup.robust.seed,
            "population": setup.robust.population,
            "iterations": setup.robust.iterations,
            "robust_set": {**setup.robust.conditions.record(), "reduce": setup.robust.reduce},
            "eval_samples": setup.eval_samples,
            "eval_seed": setup.eval_seed,
            "margin_max_delay_steps": setup.margin_max_delay_steps,
            "margin_threshold": DEFAULT_THRESHOLD,
            "adaptive_law": law.record(),
        },
        "gain_sets": per_set,
        "delay": {
            "delays_steps": list(DELAYS),
            "delays_ms": [d * (base.dt * 1000.0) for d in DELAYS],
            "tss": {name: _json_values(delay_tss[i]) for i, name in enumerate(GAIN_SETS)},
        },
        "mismatch": {
            "tolerances": list(TOLERANCES),
            **{
                statistic: {name: _json_values(reduce(mismatch_tss[i], axis=1)) for i, name in enumerate(GAIN_SETS)}
                for statistic, reduce in (("mean", np.mean), ("best", np.min), ("worst", np.max))
            },
        },
    }


def _finite_or_none(value: float) -> float | None:
    """A TSS for JSON: None where the loop diverged (JSON has no infinity)."""
    return float(value) if np.isfinite(value) else None


def _json_values(values: np.ndarray) -> list[float | None]:
    return [_finite_or_none(v) for v in values]


def gains_label(name: str, gain_set: dict[str, object]) -> str:
    """A gain set's name with its gains, e.g. ``robust SSO (k1 = 0.79, k3 = 10)``."""
    return f"{GAIN_SETS[name]} (k1 = {gain_set['k1']:.4g}, k3 = {gain_set['k3']:.4g})"


def _tss(value: float | None) -> str:
    return "diverged" if value is None else f"{value:.4g}"


def format_table(results: dict[str, object]) -> str:
    """The study as one Markdown table, a row per gain set, and a line saying what the columns are."""
    setup, delay, mismatch = results["setup"], results["delay"], results["mismatch"]
    middle, last = TOLERANCES.index(0.05), len(TOLERANCES) - 1
    ms = [f"{delay['delays_ms'][d]:g}" for d in (DELAYS.index(10), -1)]
    lines = [
        f"| gains | k1 | k3 | TSS, ideal loop | robust objective | TSS at {ms[0]} / {ms[1]} ms delay | "
        "mismatch 5 %: mean (worst) TSS | mismatch 10 %: mean (worst) TSS | delay margin |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, gain_set in results["gain_sets"].items():
        tss = delay["tss"][name]
        margin = gain_set["delay_margin_ms"]
        margin_text = (
            "none" if margin is None else f"{margin:g} ms" + " or more" * gain_set["delay_margin_at_search_limit"]
        )
        lines.append(
            f"| {GAIN_SETS[name]} | {gain_set['k1']:.4g} | {gain_set['k3']:.6g} | "
            f"{_tss(gain_set['tss_ideal'])} | {_tss(gain_set['robust_objective'])} | "
            f"{_tss(tss[DELAYS.index(10)])} / {_tss(tss[-1])} | "
            f"{_tss(mismatch['mean'][name][middle])} ({_tss(mismatch['worst'][name][middle])}) | "
            f"{_tss(mismatch['mean'][name][last])} ({_tss(mismatch['worst'][name][last])}) | {margin_text} |"
        )
    robust_set = setup["robust_set"]
    delays = ", ".join(map(str, robust_set["delays_steps"])) or "of the scenario"
    lines += [
        "",
        f"h = {setup['dt'] * 1000:g} ms, t_f = {setup['t_final']:g} s, controller on from {setup['enable_at']:g} s; "
        f"SSO {setup['population']} x {setup['iterations']}, seed {setup['seed']}. Robust objective: the "
        f"{robust_set['reduce']} TSS over delays {delays} "
        f"steps x {robust_set['mismatch_samples']} slaves within +-{robust_set['mismatch_tolerance'] * 100:g} % "
        f"(seed {robust_set['mismatch_seed']}), {robust_set['count']} conditions. Mismatch: {setup['eval_samples']} "
        f"held-out slaves (seed {setup['eval_seed']}), each of a..e uniform within +-r. Delay margin: the largest "
        f"delay up to which every delay ends synchronised in the ideal loop (RMS error over the last second <= "
        f"{setup['margin_threshold']:g}), searched up to {setup['margin_max_delay_steps']} steps.",
    ]
    return "\n".join(lines) + "\n"


def write_outputs(out_dir: Path, results: dict[str, object]) -> dict[str, Path]:
    """Write ``table.md``, ``results.json``, ``delay.png``, ``mismatch.png`` and ``margin.png`` into ``out_dir``."""
    from sso_tuner.plots import plot_delay_margins, plot_tss_against_delay, plot_tss_against_mismatch

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {name: out_dir / name for name in ("table.md", "results.json", "delay.png", "mismatch.png", "margin.png")}
    paths["table.md"].write_text(format_table(results))
    paths["results.json"].write_text(json.dumps(results, indent=1, allow_nan=False) + "\n")
    labels = {name: gains_label(name, gain_set) for name, gain_set in results["gain_sets"].items()}
    plot_tss_against_delay(results, labels, paths["delay.png"])
    plot_tss_against_mismatch(results, labels, paths["mismatch.png"])
    plot_delay_margins(results, labels, paths["margin.png"])
    return paths
