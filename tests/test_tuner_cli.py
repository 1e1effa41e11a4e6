"""``python -m sso_tuner tune``, ``experiments`` and ``robustness``: outputs, files, reproducibility, bad input (exit 2,
one line)."""

import csv
import dataclasses
import json
import os

import numpy as np
import pytest
from tuner_runs import in_process, sso_tuner

from colpitts_core.adaptive import Law, adaptive_law
from colpitts_core.batch import BatchEvaluator
from colpitts_core.conditions import Conditions
from colpitts_core.gains import PAPER_GAINS, Gains
from colpitts_core.margin import delay_margin
from colpitts_core.robust import ConditionSet, RobustObjective
from colpitts_core.scenario import Scenario
from sso_tuner.robustness import GAIN_SETS

SHORT = ["--t-final", "3", "--population", "6", "--iterations", "3"]


@pytest.mark.parametrize("algorithm", ["sso", "pso"])
def test_tune_json_is_one_object_whose_gains_have_the_reported_tss(capsys, algorithm, tmp_path):
    out = tmp_path / "sub" / "result.json"
    status, stdout, err = in_process(
        capsys, "tune", "--algorithm", algorithm, "--seed", "5", *SHORT, "--json", "--out", str(out)
    )
    assert status == 0, err
    record = json.loads(stdout)
    assert json.loads(out.read_text()) == record
    assert record["algorithm"] == algorithm and record["seed"] == 5 and record["k2"] == 0.0
    assert 0.0 <= record["k1"] <= 0.79 and 0.0 <= record["k3"] <= 10.0
    tss = BatchEvaluator(Scenario(t_final=3.0))(np.array([[record["k1"], record["k3"]]]))[0]
    assert record["tss"] == pytest.approx(tss, rel=1e-12)
    assert len(record["history"]) == 4 and record["history"][-1] == record["tss"]
    assert record["nfev"] == (6 * (1 + 3 * 8) if algorithm == "sso" else 6 * 4)
    assert record["wall_s"] > 0.0


def test_tune_same_seed_same_result_and_text_output(capsys):
    # One run in a process of its own, one in this one: nothing of a process (hash seeds, import order) enters.
    first = json.loads(sso_tuner("tune", *SHORT, "--seed", "2", "--json").stdout)
    status, out, _ = in_process(capsys, "tune", *SHORT, "--seed", "2", "--json")
    second = json.loads(out)
    first.pop("wall_s"), second.pop("wall_s")
    assert status == 0 and first == second
    status, text, _ = in_process(capsys, "tune", *SHORT, "--seed", "2")
    assert status == 0 and text.startswith("SSO (seed 2") and "TSS = " in text


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--population", "1"], "--population"),
        (["--iterations", "0"], "--iterations"),
        (["--seed", "1.5"], "--seed"),
        (["--seed", "-1"], "--seed"),
        (["--k1-bounds", "0", "0.8"], "--k1-bounds"),
        (["--k1-bounds", "0.5", "0.1"], "--k1-bounds"),
        (["--k3-bounds", "-1", "4"], "--k3-bounds"),
        (["--k3-bounds", "0", "inf"], "--k3-bounds"),
        (["--dt", "nan"], "--dt"),
        (["--t-final", "1", "--dt", "0.003"], "--t-final"),
        (["--algorithm", "de"], "--algorithm"),
        (["--push", "--target", "9lives"], "--target"),
        (["--timeout", "0"], "--timeout"),
        (["--out", "/tmp"], "argument --out: /tmp is a directory; name a file"),  # refused before tuning, not after
    ],
)
def test_tune_bad_input_is_one_line_naming_the_option_and_exit_2(capsys, args, word):
    status, out, err = in_process(capsys, "tune", "--t-final", "1", *args)
    assert status == 2
    assert out == "" and len(err.strip().splitlines()) == 1 and word in err


def test_experiments_writes_table_csv_json_and_figure_that_agree(capsys, tmp_path):
    status, stdout, stderr = in_process(
        capsys, "experiments", "--runs", "3", *SHORT, "--seed", "10", "--out", str(tmp_path)
    )
    assert status == 0, stderr
    data = json.loads((tmp_path / "results.json").read_text())
    runs = data["runs"]
    assert [(r["algorithm"], r["run"], r["seed"]) for r in runs] == [
        (a, i + 1, 10 + i) for a in ("sso", "pso") for i in range(3)
    ]
    with (tmp_path / "results.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    assert [row["row"] for row in rows] == ["1", "2", "3", "best", "worst", "mean", "std"] * 2
    for algorithm, offset in (("sso", 0), ("pso", 7)):
        mine = [r for r in runs if r["algorithm"] == algorithm]
        tss = np.array([r["tss"] for r in mine])
        for row, record in zip(rows[offset : offset + 3], mine, strict=True):
            assert (float(row["k1"]), float(row["k3"]), float(row["tss"])) == (
                record["k1"],
                record["k3"],
                record["tss"],
            )
        stats = {row["row"]: row for row in rows[offset + 3 : offset + 7]}
        assert float(stats["best"]["tss"]) == tss.min() and float(stats["worst"]["tss"]) == tss.max()
        assert float(stats["mean"]["tss"]) == pytest.approx(tss.mean(), rel=1e-14)
        assert float(stats["std"]["tss"]) == pytest.approx(tss.std(), rel=1e-12, abs=1e-15)
        assert data["summary"][algorithm]["best"]["tss"] == tss.min()
    # Each run is the same as a lone tune with its seed.
    lone = json.loads(in_process(capsys, "tune", "--algorithm", "pso", "--seed", "11", *SHORT, "--json")[1])
    assert (lone["k1"], lone["k3"], lone["tss"]) == (runs[4]["k1"], runs[4]["k3"], runs[4]["tss"])
    table = (tmp_path / "table.md").read_text()
    assert table.count("\n") == 2 + 2 * 7 and "| SSO (k2 = 0) | 1 |" in table and "| | std |" in table
    assert table in stdout
    assert (tmp_path / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "experiments" in stderr  # the progress bar


def test_experiments_bad_input_exit_2(capsys):
    status, _, err = in_process(capsys, "experiments", "--runs", "0")
    assert status == 2 and "--runs" in err and len(err.strip().splitlines()) == 1


def test_experiments_out_onto_a_file_is_refused_before_any_run(capsys, tmp_path):
    existing = tmp_path / "taken"
    existing.write_text("not a directory")
    status, _, err = in_process(capsys, "experiments", "--runs", "1", "--out", str(existing))
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert "--out" in err and "exists and is not a directory" in err
    assert existing.read_text() == "not a directory"


ROBUST = ["--robust-delays", "0..1", "--robust-mismatch", "0.05", "--robust-samples", "2", "--robust-seed", "1"]
TINY = ["--dt", "0.002", "--t-final", "3", "--population", "5", "--iterations", "2"]


def test_tune_on_the_robust_objective_states_it_and_reports_its_value(capsys, tmp_path):
    out = tmp_path / "robust.json"
    status, stdout, _ = in_process(capsys, "tune", *TINY, *ROBUST, "--noise-std", "0.01", "--json", "--out", str(out))
    assert status == 0
    record = json.loads(stdout)
    assert json.loads(out.read_text()) == record
    base = Scenario(dt=0.002, t_final=3.0, conditions=Conditions(noise_std=0.01))
    conditions = ConditionSet(delays=(0, 1), mismatch=0.05, samples=2, seed=1)
    objective = RobustObjective(conditions.scenarios(base))
    assert record["tss"] == objective(np.array([[record["k1"], record["k3"]]]))[0]
    assert record["objective"] == "mean tss" and record["robust"]["count"] == 4
    assert record["robust"]["delays_steps"] == [0, 1] and record["robust"]["mismatch_samples"] == 2
    assert all(c["noise_std"] == 0.01 for c in record["robust"]["conditions"])  # the scenario's noise, kept
    assert record["nfev"] == 5 * (1 + 2 * 8)
    status, text, _ = in_process(capsys, "tune", *TINY, *ROBUST, "--robust-objective", "worst")
    assert status == 0 and "worst TSS over 4 conditions = " in text
    assert "objective: worst TSS over 4 conditions: delays 0, 1 steps (0, 2 ms) x 2 slaves" in text
    # Under given conditions without a set: the TSS of that scenario.
    status, stdout, _ = in_process(capsys, "tune", *TINY, "--delay-steps", "3", "--json")
    record = json.loads(stdout)
    delayed = Scenario(dt=0.002, t_final=3.0, conditions=Conditions(delay_steps=3))
    assert record["tss"] == BatchEvaluator(delayed)(np.array([[record["k1"], record["k3"]]]))[0]
    assert record["objective"] == "tss" and record["robust"] is None and record["conditions"]["delay_steps"] == 3


STUDY = [*TINY, "--robust-delays", "0,2", "--robust-samples", "2", "--eval-samples", "3"]
STUDY += ["--margin-max-delay-steps", "30"]


def test_robustness_writes_a_table_json_and_figures_that_agree(capsys, tmp_path):
    status, out, err = in_process(capsys, "robustness", *STUDY, "--out", str(tmp_path / "study"))
    assert status == 0, err
    results = json.loads((tmp_path / "study" / "results.json").read_text())
    table = (tmp_path / "study" / "table.md").read_text()
    assert table in out
    for name in ("delay.png", "mismatch.png", "margin.png"):
        assert (tmp_path / "study" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gain_sets = results["gain_sets"]
    assert list(gain_sets) == ["paper", "nominal", "robust", "adaptive"]
    # The fourth row: the nominal SSO gains under the adaptive law (docs/adaptive-law.md).
    assert (gain_sets["adaptive"]["k1"], gain_sets["adaptive"]["k3"]) == (
        gain_sets["nominal"]["k1"],
        gain_sets["nominal"]["k3"],
    )
    assert results["setup"]["adaptive_law"] == adaptive_law().record()
    assert (gain_sets["paper"]["k1"], gain_sets["paper"]["k3"]) == (PAPER_GAINS.k1, PAPER_GAINS.k3)
    assert gain_sets["paper"]["tuning"] is None
    # The tuned gains are those of lone tune runs with the same options.
    for name, extra in (("nominal", []), ("robust", ["--robust-delays", "0,2", "--robust-mismatch", "0.05"])):
        args = [*TINY, *extra, "--robust-samples", "2", "--robust-seed", "1"] if extra else TINY
        _, lone, _ = in_process(capsys, "tune", *args, "--json")
        assert (json.loads(lone)["k1"], json.loads(lone)["k3"]) == (gain_sets[name]["k1"], gain_sets[name]["k3"])
    population = np.array([[g["k1"], g["k3"]] for g in gain_sets.values()])
    base = Scenario(dt=0.002, t_final=3.0)
    bases = {name: dataclasses.replace(base, law=adaptive_law() if name == "adaptive" else Law()) for name in gain_sets}

    def per_row(evaluate_row):  # each row under its own law
        return np.concatenate([evaluate_row(bases[name], population[i : i + 1]) for i, name in enumerate(gain_sets)])

    # TSS against delay, from separate evaluations; the ideal-loop column is delay 0.
    for d in (0, 7, 20):
        delayed = per_row(
            lambda b, row, d=d: BatchEvaluator(dataclasses.replace(b, conditions=Conditions(delay_steps=d)))(row)
        )
        assert [results["delay"]["tss"][name][d] for name in gain_sets] == delayed.tolist()
    assert results["delay"]["delays_ms"][20] == 40.0  # h = 2 ms
    assert [g["tss_ideal"] for g in gain_sets.values()] == [results["delay"]["tss"][n][0] for n in gain_sets]
    # TSS against mismatch at 10 %: the three held-out slaves, mean, best and worst.
    at_10 = per_row(
        lambda b, row: np.column_stack(
            [BatchEvaluator(s)(row) for s in ConditionSet(mismatch=0.1, samples=3, seed=100).scenarios(b)]
        )
    )
    for statistic, reduce in (("mean", np.mean), ("best", np.min), ("worst", np.max)):
        np.testing.assert_allclose([results["mismatch"][statistic][n][10] for n in gain_sets], reduce(at_10, axis=1))
    assert results["mismatch"]["worst"]["paper"][0] == results["delay"]["tss"]["paper"][0]
    robust = per_row(
        lambda b, row: RobustObjective(ConditionSet(delays=(0, 2), mismatch=0.05, samples=2, seed=1).scenarios(b))(row)
    )
    assert [g["robust_objective"] for g in gain_sets.values()] == robust.tolist()
    for name, gain_set in gain_sets.items():
        margin = delay_margin(Gains(k1=gain_set["k1"], k3=gain_set["k3"]), bases[name], max_delay_steps=30)
        assert gain_set["delay_margin_steps"] == margin.delay_steps
        row = next(line for line in table.splitlines() if line.startswith(f"| {GAIN_SETS[name]} |"))
        assert f"| {gain_set['k3']:.6g} |" in row and f"| {gain_set['tss_ideal']:.4g} |" in row
    # Seeded: the same options give the same numbers.
    status, _, _ = in_process(capsys, "robustness", *STUDY, "--out", str(tmp_path / "again"))
    again = json.loads((tmp_path / "again" / "results.json").read_text())
    for data in (results, again):
        for name in ("nominal", "robust"):
            data["gain_sets"][name]["tuning"].pop("wall_s")
    assert status == 0 and again == results


# Bad options of robust tuning (``tune``) and of the study (``robustness``, whose --out is required).
@pytest.mark.parametrize(
    ("verb", "args", "words"),
    [
        ("tune", ["--robust-delays", "-1"], ["--robust-delays", ">= 0"]),
        ("tune", ["--robust-delays", "3..1"], ["--robust-delays", "A <= B"]),
        ("tune", ["--robust-delays", "1,1"], ["--robust-delays", "distinct"]),
        ("tune", ["--robust-delays", "0..1500"], ["--robust-delays", "< n_steps = 1500"]),
        ("tune", ["--robust-mismatch", "1"], ["--robust-mismatch", "< 1"]),
        ("tune", ["--robust-mismatch", "-0.1"], ["--robust-mismatch", ">= 0"]),
        ("tune", ["--robust-samples", "3"], ["--robust-samples", "needs --robust-mismatch"]),
        ("tune", ["--robust-mismatch", "0.05", "--robust-samples", "0"], ["--robust-samples", ">= 1"]),
        ("tune", ["--robust-objective", "worst"], ["--robust-objective", "needs a set"]),
        ("tune", ["--robust-objective", "median", "--robust-delays", "1"], ["--robust-objective", "invalid choice"]),
        ("tune", ["--robust-delays", "0,2", "--delay-steps", "1"], ["--robust-delays replaces --delay-steps"]),
        ("tune", ["--robust-mismatch", "0.05", "--mismatch", "0.01"], ["--robust-mismatch replaces"]),
        ("robustness", ["--eval-samples", "0", "--out", "x"], ["--eval-samples", ">= 1"]),
        (
            "robustness",
            ["--margin-max-delay-steps", "1500", "--out", "x"],
            ["--margin-max-delay-steps", "< n_steps = 1500"],
        ),
        ("robustness", ["--robust-mismatch", "2", "--out", "x"], ["--robust-mismatch", "< 1"]),
        ("robustness", ["--robust-delays", "0,5000", "--out", "x"], ["--robust-delays", "longer than the run"]),
        ("robustness", ["--population", "1", "--out", "x"], ["--population"]),
        (
            "robustness",
            ["--t-final", "0.03", "--robust-delays", "0", "--margin-max-delay-steps", "1", "--out", "x"],
            ["--t-final", "delay swept"],
        ),
    ],
)
def test_bad_robust_and_study_options_are_one_line_and_exit_2(capsys, verb, args, words):
    status, out, err = in_process(capsys, verb, "--dt", "0.002", "--t-final", "3", *args)
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and all(word in err for word in words), err


def test_robustness_refuses_a_file_or_a_non_empty_directory_before_any_work(capsys, tmp_path):
    taken = tmp_path / "taken"
    taken.write_text("not a directory")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "table.md").write_text("an earlier study")
    for out, words in ((taken, "exists and is not a directory"), (tmp_path / "full", "is not empty")):
        status, stdout, err = in_process(capsys, "robustness", *STUDY, "--out", str(out))
        assert status == 2 and stdout == "" and len(err.strip().splitlines()) == 1
        assert "--out" in err and words in err, err
    assert taken.read_text() == "not a directory" and os.listdir(tmp_path / "full") == ["table.md"]
    status, _, err = in_process(capsys, "robustness", *TINY)
    assert status == 2 and "--out" in err and "required" in err


@pytest.mark.parametrize(
    "args",
    [
        ["tune", "--out", "/sys/tune.json"],
        ["experiments", "--runs", "1", "--out", "/sys/experiments"],
        ["robustness", "--out", "/sys/study"],
    ],
)
def test_an_unwritable_out_is_one_line_and_exit_2_before_any_work(capsys, args):
    # /sys takes no new file, even for root: the result of the work would have been lost at its end.
    status, out, err = in_process(capsys, args[0], "--iterations", "1", "--population", "2", *args[1:])
    assert status == 2 and out == ""
    assert err == f"sso_tuner: error: --out: cannot write {args[-1]}: Permission denied\n"
