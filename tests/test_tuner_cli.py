"""``python -m sso_tuner tune`` and ``experiments``: outputs, files, reproducibility, bad input (exit 2, one line)."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from colpitts_core.batch import BatchEvaluator
from colpitts_core.scenario import Scenario

SHORT = ["--t-final", "3", "--population", "6", "--iterations", "3"]


def sso_tuner(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sso_tuner", *args], capture_output=True, text=True, timeout=180)


@pytest.mark.parametrize("algorithm", ["sso", "pso"])
def test_tune_json_is_one_object_whose_gains_have_the_reported_tss(algorithm, tmp_path):
    out = tmp_path / "sub" / "result.json"
    done = sso_tuner("tune", "--algorithm", algorithm, "--seed", "5", *SHORT, "--json", "--out", str(out))
    assert done.returncode == 0, done.stderr
    record = json.loads(done.stdout)
    assert json.loads(out.read_text()) == record
    assert record["algorithm"] == algorithm and record["seed"] == 5 and record["k2"] == 0.0
    assert 0.0 <= record["k1"] <= 0.79 and 0.0 <= record["k3"] <= 10.0
    tss = BatchEvaluator(Scenario(t_final=3.0))(np.array([[record["k1"], record["k3"]]]))[0]
    assert record["tss"] == pytest.approx(tss, rel=1e-12)
    assert len(record["history"]) == 4 and record["history"][-1] == record["tss"]
    assert record["nfev"] == (6 * (1 + 3 * 8) if algorithm == "sso" else 6 * 4)
    assert record["wall_s"] > 0.0


def test_tune_same_seed_same_result_and_text_output():
    first, second = (json.loads(sso_tuner("tune", *SHORT, "--seed", "2", "--json").stdout) for _ in range(2))
    first.pop("wall_s"), second.pop("wall_s")
    assert first == second
    text = sso_tuner("tune", *SHORT, "--seed", "2")
    assert text.returncode == 0 and text.stdout.startswith("SSO (seed 2") and "TSS = " in text.stdout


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
def test_tune_bad_input_is_one_line_naming_the_option_and_exit_2(args, word):
    done = sso_tuner("tune", "--t-final", "1", *args)
    assert done.returncode == 2
    assert done.stdout == "" and len(done.stderr.strip().splitlines()) == 1 and word in done.stderr
    assert "Traceback" not in done.stderr


def test_experiments_writes_table_csv_json_and_figure_that_agree(tmp_path):
    done = sso_tuner("experiments", "--runs", "3", *SHORT, "--seed", "10", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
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
    lone = json.loads(sso_tuner("tune", "--algorithm", "pso", "--seed", "11", *SHORT, "--json").stdout)
    assert (lone["k1"], lone["k3"], lone["tss"]) == (runs[4]["k1"], runs[4]["k3"], runs[4]["tss"])
    table = (tmp_path / "table.md").read_text()
    assert table.count("\n") == 2 + 2 * 7 and "| SSO (k2 = 0) | 1 |" in table and "| | std |" in table
    assert table in done.stdout
    assert (tmp_path / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "experiments" in done.stderr  # the progress bar


def test_experiments_bad_input_exit_2():
    done = sso_tuner("experiments", "--runs", "0")
    assert done.returncode == 2 and "--runs" in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_experiments_out_onto_a_file_is_refused_before_any_run(tmp_path):
    existing = tmp_path / "taken"
    existing.write_text("not a directory")
    done = sso_tuner("experiments", "--runs", "1", "--out", str(existing))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "--out" in done.stderr and "exists and is not a directory" in done.stderr
    assert existing.read_text() == "not a directory"
