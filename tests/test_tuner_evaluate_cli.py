"""``python -m sso_tuner evaluate`` and ``margin``: TSS of one pair of gains, its delay margin; bad input exits 2
with one line."""

import dataclasses
import json

import numpy as np
import pytest
from tuner_runs import in_process, sso_tuner

from colpitts_core.adaptive import Law, adaptive_law
from colpitts_core.batch import ConditionsEvaluator, evaluate_tss
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.gains import Gains
from colpitts_core.margin import delay_margin
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import Scenario


def test_json_output_has_the_tss_of_the_batch_evaluator_and_the_closed_form(capsys):
    status, out, err = in_process(capsys, "evaluate", "--k1", "0.1", "--k3", "2.5", "--t-final", "10", "--json")
    assert status == 0, err
    result = json.loads(out)
    expected = evaluate_tss(np.array([[0.1, 2.5]]), Scenario(t_final=10.0))[0]
    assert result["tss"] == expected
    assert (result["k1"], result["k3"], result["dt"], result["t_final"], result["enable_at"]) == (
        0.1,
        2.5,
        1e-3,
        10.0,
        0.0,
    )
    assert result["tss_closed_form"] == pytest.approx(result["tss"], rel=3e-3)


def test_closed_form_is_left_out_when_the_controller_starts_late(capsys):
    args = ("--k1", "0", "--k3", "2.5", "--t-final", "12", "--enable-at", "10", "--dt", "0.002", "--json")
    status, out, _ = in_process(capsys, "evaluate", *args)
    assert status == 0
    result = json.loads(out)
    assert "tss_closed_form" not in result
    assert result["tss"] == evaluate_tss(np.array([[0.0, 2.5]]), Scenario(dt=0.002, t_final=12.0, enable_at=10.0))[0]


def test_text_output_names_the_gains(capsys):
    status, out, _ = in_process(capsys, "evaluate", "--k1", "0", "--k3", "2.5", "--t-final", "5")
    assert status == 0 and out.startswith("TSS = ") and "k3 = 2.5" in out


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--k1", "0.8", "--k3", "1"], "k1"),
        (["--k1", "0.1", "--k3", "-1"], "k3"),
        (["--k1", "nan", "--k3", "1"], "--k1"),
        (["--k1", "x", "--k3", "1"], "--k1"),
        (["--k1", "0.1", "--k3", "1", "--dt", "0"], "dt"),
        (["--k1", "0.1", "--k3", "1", "--dt", "0.003", "--t-final", "1"], "whole number of steps"),
        (["--k1", "0.1", "--k3", "1", "--enable-at", "99"], "enable_at"),
        (["--k3", "1"], "--k1"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, args, word):
    status, out, err = in_process(capsys, "evaluate", *args)
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0]


def _strict_json(text: str) -> dict:
    """JSON as the standard reads it: NaN and Infinity are not JSON."""

    def refuse(token: str) -> None:
        raise ValueError(f"not JSON: {token}")

    return json.loads(text, parse_constant=refuse)


def test_a_diverging_loop_is_reported_with_its_step_and_valid_json(capsys):
    # A process of its own: no warning of numpy's may reach its stderr. The sampled loop blows up; the closed form not.
    done = sso_tuner("evaluate", "--k1", "0", "--k3", "1e6", "--json")
    assert done.returncode == 1
    result = _strict_json(done.stdout)
    assert result["tss"] is None and result["diverged_at_step"] == 52
    assert result["tss_closed_form"] > 0
    assert done.stderr.strip() == "sso_tuner: error: diverged at step 52 (t = 0.052000 s)"
    assert "Warning" not in done.stderr
    status, out, err = in_process(capsys, "evaluate", "--k1", "0", "--k3", "1e6")
    assert status == 1 and out == "" and "diverged at step 52" in err


def test_a_step_too_small_for_the_memory_is_refused_with_the_numbers(capsys):
    status, out, err = in_process(capsys, "evaluate", "--k1", "0", "--k3", "2.5", "--dt", "1e-9")  # 7e10 steps
    assert status == 2 and out == ""  # a MemoryError before
    line = err.strip()
    assert len(line.splitlines()) == 1 and line.startswith("sso_tuner: error: dt = 1e-09 s over t_final = 70.0 s")
    assert "1,564.6 GiB" in line and "GiB available" in line


def test_evaluate_under_conditions_states_them_and_has_the_batch_tss(capsys):
    conditions_args = ["--delay-steps", "4", "--mismatch", "0.02", "--noise-std", "0.01", "--noise-seed", "6"]
    status, out, _ = in_process(
        capsys, "evaluate", "--k1", "0.1", "--k3", "2.5", "--t-final", "3", "--json", *conditions_args
    )
    assert status == 0
    result = json.loads(out)
    slave = with_mismatch(PAPER_PARAMS, (0.02,) * 5)
    conditions = Conditions(delay_steps=4, slave_params=slave, noise_std=0.01, noise_seed=6)
    assert result["tss"] == evaluate_tss(np.array([[0.1, 2.5]]), Scenario(t_final=3.0, conditions=conditions))[0]
    assert result["conditions"] == {
        "delay_steps": 4,
        "delay_ms": 4.0,
        "slave_params": dataclasses.asdict(slave),
        "noise_std": 0.01,
        "noise_seed": 6,
    }
    assert "tss_closed_form" not in result  # the closed form is the ideal loop's
    slave_args = ["--slave-params", "30,0.8,20,0.08,10.5"]
    status, out, _ = in_process(capsys, "evaluate", "--k1", "0", "--k3", "2.5", "--t-final", "3", *slave_args)
    assert status == 0 and "conditions: delay 0 steps (0 ms); slave a = 30, b = 0.8, c = 20, d = 0.08, e = 10.5" in out


def test_margin_reports_the_core_delay_margin(capsys):
    args = ["--k1", "0", "--k3", "10", "--dt", "0.005", "--t-final", "20", "--max-delay-steps", "40"]
    status, out, _ = in_process(capsys, "margin", *args, "--json")
    assert status == 0
    result = json.loads(out)
    margin = delay_margin(Gains(k1=0.0, k3=10.0), Scenario(dt=0.005, t_final=20.0), max_delay_steps=40)
    assert (result["delay_margin_steps"], result["delay_margin_ms"]) == (margin.delay_steps, margin.delay_ms)
    assert result["at_search_limit"] is False and result["threshold"] == 1e-3
    status, out, _ = in_process(capsys, "margin", *args)
    assert status == 0 and out.startswith(f"delay margin: {margin.delay_steps} steps = {margin.delay_ms:g} ms\n")


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--delay-steps", "-1"], ["--delay-steps", ">= 0", "-1"]),
        (["--delay-steps", "2.5"], ["--delay-steps", "not an integer", "2.5"]),
        (["--delay-steps", "3000"], ["--delay-steps", "3000", "< n_steps = 3000"]),
        (["--slave-params", "30,0.8,20,-0.08,10"], ["--slave-params", "d must be > 0", "-0.08"]),
        (["--slave-params", "30,0.8,20,nan,10"], ["--slave-params", "finite", "nan"]),
        (["--slave-params", "30,0.8"], ["--slave-params", "5 comma-separated values"]),
        (["--mismatch", "-1.5"], ["--mismatch", "> -1", "-1.5"]),
        (["--mismatch", "0.1,0.1"], ["--mismatch", "1 or 5"]),
        (["--mismatch", "0.1", "--slave-params", "30,0.8,20,0.08,10"], ["not allowed with"]),
        (["--noise-std", "-0.01"], ["--noise-std", ">= 0", "-0.01"]),
        (["--noise-std", "inf"], ["--noise-std", "finite"]),
        (["--noise-seed", "-1"], ["--noise-seed", ">= 0"]),
    ],
)
def test_bad_conditions_are_one_line_and_exit_2(capsys, args, words):
    status, out, err = in_process(capsys, "evaluate", "--k1", "0", "--k3", "2.5", "--t-final", "3", *args)
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and all(word in err for word in words), err


def test_bad_margin_options_are_one_line_and_exit_2(capsys):
    for args, word in [(["--max-delay-steps", "1000"], "--max-delay-steps"), (["--threshold", "0"], "--threshold")]:
        status, out, err = in_process(capsys, "margin", "--k1", "0", "--k3", "2.5", "--t-final", "1", *args)
        assert status == 2 and out == "" and len(err.strip().splitlines()) == 1 and word in err, err


def test_evaluate_at_a_gain_too_stiff_for_the_closed_form_is_one_json_object_and_one_line(capsys):
    status, out, err = in_process(capsys, "evaluate", "--k1", "0", "--k3", "1e300", "--t-final", "1", "--json")
    assert status == 1 and err == "sso_tuner: error: diverged at step 1 (t = 0.001000 s)\n"
    result = json.loads(out, parse_constant=lambda token: pytest.fail(f"not JSON: {token}"))
    assert result["tss"] is None and result["tss_closed_form"] is None
    assert "too stiff for a closed form in floating point" in result["closed_form_note"]


@pytest.mark.parametrize("json_flag", [[], ["--json"]])
def test_margin_of_a_diverging_gain_exits_1_in_one_line(capsys, json_flag):
    args = ["--k1", "0", "--k3", "1e300", "--dt", "0.005", "--t-final", "2", "--max-delay-steps", "4", *json_flag]
    status, out, err = in_process(capsys, "margin", *args)
    assert status == 1 and err == "sso_tuner: error: no delay margin: the loop diverges even without delay\n"
    if json_flag:
        assert json.loads(out)["final_rms_without_delay"] is None
    else:
        assert out == ""


@pytest.mark.parametrize("law", ["paper", "adaptive"])
def test_evaluate_json_has_the_final_rms_of_either_law(capsys, law):
    args = ["--k1", "0", "--k3", "2.5188", "--t-final", "3", "--mismatch", "0.1,0,0,0,0", "--law", law, "--json"]
    status, out, _ = in_process(capsys, "evaluate", *args)
    assert status == 0
    result = json.loads(out)
    scenario = Scenario(
        t_final=3.0,
        conditions=Conditions(slave_params=with_mismatch(PAPER_PARAMS, (0.1, 0, 0, 0, 0))),
        law=adaptive_law() if law == "adaptive" else Law(),
    )
    tss, rms = ConditionsEvaluator([scenario]).tss_and_final_rms(np.array([[0.0, 2.5188]]), window_steps=1000)
    assert (result["tss"], result["final_rms"], result["final_rms_window_steps"]) == (tss[0, 0], rms[0, 0], 1000)
    assert result["law"] == scenario.law.record()


# Every entry point that takes the adaptive law's gain; robustness needs --out, which is checked after the options.
ENTRY_POINTS = {
    "evaluate": ["evaluate", "--k1", "0", "--k3", "2.5", "--t-final", "1", "--law", "adaptive"],
    "margin": ["margin", "--k1", "0", "--k3", "2.5", "--t-final", "1", "--law", "adaptive"],
    "tune": ["tune", "--t-final", "1", "--law", "adaptive"],
    "robustness": ["robustness", "--t-final", "1", "--out", "never-written"],
}


@pytest.mark.parametrize("entry", ENTRY_POINTS)
@pytest.mark.parametrize("gain", ["-1", "nan", "inf", "fast"])
def test_bad_adaptation_gains_are_one_line_and_exit_2_at_every_entry_point(capsys, entry, gain):
    status, out, err = in_process(capsys, *ENTRY_POINTS[entry], "--adaptation-gain", gain)
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "--adaptation-gain" in err and repr(gain) in err, err


def test_an_adaptation_gain_on_the_papers_law_is_refused(capsys):
    status, out, err = in_process(capsys, "evaluate", "--k1", "0", "--k3", "2.5", "--adaptation-gain", "2")
    assert status == 2 and out == "" and "adapts nothing" in err and len(err.strip().splitlines()) == 1
