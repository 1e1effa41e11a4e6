"""Analysis of a bag of a known run: report numbers against the core, figures, export, info, CLI output."""

from __future__ import annotations

import csv
import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from colpitts_analysis import metrics
from colpitts_analysis.bag import BagError, open_bag
from colpitts_analysis.cli import main
from colpitts_analysis.commands import export, info, report
from colpitts_analysis.run import extract_run, graph_namespace
from colpitts_analysis.simulated_bag import write_trajectory_bag
from colpitts_analysis.text import format_report
from colpitts_core.adaptive import PAPER_LAW, adaptive_law
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.cost import tss
from colpitts_core.gains import PAPER_GAINS
from colpitts_core.model import PAPER_PARAMS, ColpittsParams
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate
from colpitts_recorder.bag_writer import WriterOptions

SCENARIO = Scenario(dt=1e-3, t_final=4.0, enable_at=1.0)


@pytest.fixture(scope="module")
def trajectory():
    return simulate(SCENARIO, PAPER_GAINS)


@pytest.fixture(scope="module")
def bag_dir(tmp_path_factory, trajectory):
    path = tmp_path_factory.mktemp("bags") / "sim"
    write_trajectory_bag(path, trajectory)
    return path


def test_run_is_the_trajectory(bag_dir, trajectory):
    run = extract_run(open_bag(bag_dir))
    assert run.n_steps == SCENARIO.n_steps
    assert run.dt == pytest.approx(SCENARIO.dt, rel=1e-12)
    assert run.enable_step == SCENARIO.enable_step
    np.testing.assert_array_equal(run.master, trajectory.master)
    np.testing.assert_array_equal(run.slave, trajectory.slave)
    np.testing.assert_array_equal(run.u, trajectory.u)
    assert run.gain_changes() == [{"step": 0, "k1": PAPER_GAINS.k1, "k2": 0.0, "k3": PAPER_GAINS.k3}]


def test_report_numbers(bag_dir, trajectory, tmp_path):
    norms = np.linalg.norm(trajectory.error, axis=1)
    threshold = 2 * norms[-200:].max()  # reached well before the end of this short run
    result = report(open_bag(bag_dir), threshold=threshold, out_dir=tmp_path / "fig")
    assert result["tss_after_enable"] == pytest.approx(trajectory.tss, rel=1e-12)
    assert result["offline"]["tss_after_enable"] == pytest.approx(trajectory.tss, rel=1e-12)
    assert result["offline"]["max_state_difference"] == 0.0
    k_on = SCENARIO.enable_step
    above = np.flatnonzero(norms[k_on:] >= threshold)
    expected_settle = (k_on + above[-1] + 1) * SCENARIO.dt
    assert result["settling_time_s"] == pytest.approx(expected_settle)
    settled = round(result["settling_time_s"] / SCENARIO.dt)
    assert k_on < settled < SCENARIO.n_steps
    assert np.all(norms[settled:] < threshold) and norms[settled - 1] >= threshold
    assert result["peak_error_after_enable"]["norm"] == pytest.approx(norms[k_on:].max())
    assert result["peak_error_after_enable"]["e3"] == pytest.approx(np.abs(trajectory.error[k_on:, 2]).max())
    for path in result["figures"]:
        with open(path, "rb") as stream:
            assert stream.read(8) == b"\x89PNG\r\n\x1a\n"
    assert len(result["figures"]) == 3


def test_settling_never_reached_is_none(bag_dir):
    assert report(open_bag(bag_dir), threshold=1e-12)["settling_time_s"] is None


def test_report_on_a_prefix_uses_the_recorded_steps(tmp_path, trajectory):
    write_trajectory_bag(tmp_path / "short", trajectory, last_step=2500)
    result = report(open_bag(tmp_path / "short"))
    assert result["steps"] == 2500
    assert result["tss_after_enable"] == pytest.approx(
        tss(trajectory.master[:2501], trajectory.slave[:2501], dt=SCENARIO.dt, start_step=SCENARIO.enable_step)
    )


def test_info_counts_rates_and_schedule(bag_dir):
    data = info(open_bag(bag_dir))
    counts = {t["name"]: t["count"] for t in data["topics"]}
    n = SCENARIO.n_steps
    assert counts == {
        "/clock": n + 1,
        "/master/state": n + 1,
        "/slave/state": n + 1,
        "/controller/u": n,
        "/run_parameters": 3,
    }
    assert data["message_count"] == 4 * n + 3 + 3
    assert data["duration_s"] == pytest.approx(SCENARIO.t_final)
    rates = {t["name"]: t["rate_hz"] for t in data["topics"]}
    assert rates["/master/state"] == pytest.approx(1000.0)
    assert data["run"]["enable_step"] == SCENARIO.enable_step
    assert data["damaged"] is None


def test_export_writes_one_csv_per_topic(bag_dir, tmp_path, trajectory):
    result = export(open_bag(bag_dir), tmp_path / "csv")
    assert set(result["files"]) == {"/clock", "/master/state", "/slave/state", "/controller/u", "/run_parameters"}
    with open(result["files"]["/slave/state"]["path"], newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == SCENARIO.n_steps + 1
    assert float(rows[1234]["x"]) == trajectory.slave[1234, 0]
    assert rows[10]["header.frame_id"] == "slave"
    assert int(rows[10]["log_time_ns"]) == 10 * 10**6


def test_export_does_not_overwrite_unless_forced(bag_dir, tmp_path):
    out = tmp_path / "csv"
    first = export(open_bag(bag_dir), out)
    slave_csv = Path(first["files"]["/slave/state"]["path"])
    slave_csv.write_text("edited by hand")
    with pytest.raises(BagError, match="exists; not overwriting"):
        export(open_bag(bag_dir), out)
    assert slave_csv.read_text() == "edited by hand"  # checked before anything was written
    export(open_bag(bag_dir), out, overwrite=True)
    assert slave_csv.read_text().startswith("log_time_ns,")


def test_cli_report_json_and_text(bag_dir, tmp_path, capsys, trajectory):
    assert main(["report", str(bag_dir), "--json", "--out", str(tmp_path / "figs")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["tss_after_enable"] == pytest.approx(trajectory.tss, rel=1e-12)
    assert (tmp_path / "figs" / "errors.png").is_file()
    assert main(["info", str(bag_dir)]) == 0
    text = capsys.readouterr().out
    assert "/master/state" in text and "enable step   1000" in text


def test_installed_and_schema_decoders_agree(bag_dir):
    from colpitts_analysis import bag as bag_module

    opened = open_bag(bag_dir)
    raw = next(r for r in opened.messages(["/controller/u"]) if r.data and r.topic == "/controller/u")
    schema, recorded_hash = opened._schemas["/controller/u"]
    fast = bag_module._installed_decoder(schema.name, recorded_hash)
    assert fast is not None  # the hash recorded is the installed type's
    assert bag_module._installed_decoder(schema.name, "RIHS01_" + "0" * 64) is None  # another version: not used
    a, b = fast(raw.data), bag_module._schema_decoder(schema)(raw.data)
    assert (a.step, a.u, a.enabled, a.k3, a.header.frame_id) == (b.step, b.u, b.enabled, b.k3, b.header.frame_id)


def test_reading_a_bag_does_not_import_the_recorder_node():
    # A fresh interpreter: this one has imported everything. The bag reader needs message classes, not a node.
    heavy = ("colpitts_recorder.recorder_node", "std_srvs", "rclpy.executors")
    code = f"import sys, colpitts_analysis.bag; print([m for m in {heavy!r} if m in sys.modules])"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


def test_gain_events_from_parameter_events(tmp_path):
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterValue
    from rclpy.serialization import serialize_message

    from colpitts_analysis.run import gain_events
    from colpitts_recorder.bag_writer import BagWriter
    from colpitts_recorder.message_definitions import message_definition

    def event(node, kind, name, value):
        parameter = Parameter(name=name, value=ParameterValue(type=3, double_value=value))
        return ParameterEvent(node=node, **{f"{kind}_parameters": [parameter]})

    with BagWriter(tmp_path / "pe") as writer:
        writer.add_topic(
            "/parameter_events", message_definition("rcl_interfaces/msg/ParameterEvent"), offered_qos_profiles=[]
        )
        for t, msg in enumerate(
            [
                event("/backstepping_controller", "new", "k3", 2.4982),
                event("/colpitts_master", "changed", "rtf", 1.0),
                event("/backstepping_controller", "changed", "k3", 2.0),
            ]
        ):
            writer.write("/parameter_events", serialize_message(msg), log_time_ns=t, publish_time_ns=t)
    events = gain_events(open_bag(tmp_path / "pe"))
    assert [(e.kind, e.name, e.value, e.log_time_ns) for e in events] == [
        ("new", "k3", 2.4982, 0),
        ("changed", "k3", 2.0, 2),
    ]


def test_report_flags_a_bag_with_repeated_steps_or_states_the_scheme_does_not_give(tmp_path, trajectory, capsys):
    repeated = tmp_path / "repeated"
    write_trajectory_bag(repeated, trajectory, repeat_steps=[10, 11])
    tampered_slave = trajectory.slave.copy()
    tampered_slave[3000:] += 1e-3  # as if another publisher's states had been integrated from step 3000
    tampered = tmp_path / "tampered"
    write_trajectory_bag(tampered, dataclasses.replace(trajectory, slave=tampered_slave))
    reasons = report(open_bag(repeated))["not_trustworthy"]
    assert reasons == ["/master/state has 2 repeated step(s)", "/slave/state has 2 repeated step(s)"]
    [reason] = report(open_bag(tampered))["not_trustworthy"]
    assert reason.startswith("the states differ from the offline twin by up to 0.001")
    assert main(["report", str(tampered), "--no-figures"]) == 1
    captured = capsys.readouterr()
    assert "NOT TRUSTWORTHY: the states differ from the offline twin" in captured.out
    assert captured.err.strip().startswith("colpitts_analysis: error: not trustworthy: the states differ")


def test_report_of_an_honest_bag_is_trusted(bag_dir):
    assert report(open_bag(bag_dir))["not_trustworthy"] is None


def test_a_bag_of_a_namespaced_graph_reports_as_the_root_one(tmp_path, trajectory):
    path = tmp_path / "lab"
    write_trajectory_bag(path, trajectory, namespace="/lab/run_1")
    bag = open_bag(path)
    assert "/lab/run_1/master/state" in bag.topics and "/lab/run_1/clock" in bag.topics
    assert graph_namespace(bag) == "/lab/run_1"
    result = report(bag)
    assert result["tss_after_enable"] == pytest.approx(trajectory.tss, rel=1e-12)
    assert result["offline"]["max_state_difference"] == 0.0 and result["not_trustworthy"] is None
    assert info(bag)["run"] is not None


def test_a_bag_with_the_graphs_of_two_namespaces_is_refused():
    two = SimpleNamespace(path="two", topics={"/a/master/state": None, "/b/master/state": None})
    with pytest.raises(BagError, match=r"several namespaces \(/a, /b\)"):
        graph_namespace(two)


@pytest.mark.parametrize(
    "conditions",
    [
        Conditions(delay_steps=3),
        Conditions(delay_steps=2, slave_params=with_mismatch(PAPER_PARAMS, (0.02, -0.01, 0.05, 0.0, -0.03))),
        Conditions(delay_steps=1, noise_std=0.05, noise_seed=7, slave_params=ColpittsParams(c=20.5)),
    ],
)
def test_report_replays_a_run_under_its_recorded_conditions(tmp_path, conditions):
    scenario = dataclasses.replace(SCENARIO, conditions=conditions)
    trajectory = simulate(scenario, PAPER_GAINS)
    write_trajectory_bag(tmp_path / "bag", trajectory)
    run = extract_run(open_bag(tmp_path / "bag"))
    assert run.conditions == conditions and run.enable_step == SCENARIO.enable_step
    result = report(open_bag(tmp_path / "bag"))
    assert result["offline"]["max_state_difference"] == 0.0 and result["not_trustworthy"] is None
    assert result["tss_after_enable"] == pytest.approx(trajectory.tss, rel=1e-12)
    assert result["conditions"]["delay_steps"] == conditions.delay_steps
    # Replayed as if ideal, the same states are not the scheme's: the conditions are what makes them agree.
    ideal = dataclasses.replace(run, conditions=Conditions())
    assert not metrics.offline_twin(ideal)["max_state_difference"] <= 1e-9


def test_report_replays_an_adaptive_run_with_its_estimates_and_a_live_gain_change_has_no_twin(tmp_path):
    conditions = Conditions(delay_steps=1, slave_params=with_mismatch(PAPER_PARAMS, (0.1, 0.0, 0.0, 0.05, 0.0)))
    scenario = Scenario(dt=1e-3, t_final=1.5, enable_at=0.5, conditions=conditions, law=adaptive_law(3.0))
    trajectory = simulate(scenario, PAPER_GAINS)
    write_trajectory_bag(tmp_path / "bag", trajectory)
    run = extract_run(open_bag(tmp_path / "bag"))
    assert run.law == adaptive_law(3.0) and run.adaptation_gain_changes() == [{"step": 0, "adaptation_gain": 3.0}]
    np.testing.assert_array_equal(run.estimates, trajectory.estimates)
    result = report(open_bag(tmp_path / "bag"))
    assert result["law"] == {"name": "adaptive", "adaptation_gain": 3.0} and result["not_trustworthy"] is None
    assert result["offline"]["max_state_difference"] == 0.0 and result["offline"]["max_estimate_difference"] == 0.0
    assert "law: adaptive (docs/adaptive-law.md), adaptation gain 3" in format_report(result)
    # Replayed under the paper's law, the same states are not the scheme's: the law is what makes them agree.
    paper = dataclasses.replace(run, law=PAPER_LAW)
    assert not metrics.offline_twin(paper)["max_state_difference"] <= 1e-9
    # A gain set live while enabled (the estimates say from which step): no twin, as for a live k1 or k3.
    gains = run.adaptation_gains.copy()
    gains[1000:] = 1.0
    changed = dataclasses.replace(run, adaptation_gains=gains)
    assert metrics.offline_twin(changed) is None
    assert changed.adaptation_gain_changes()[1:] == [{"step": 1000, "adaptation_gain": 1.0}]


def test_a_split_bag_is_analysed_as_one(tmp_path):
    trajectory = simulate(Scenario(dt=1e-3, t_final=1.0, enable_at=0.2), PAPER_GAINS)
    write_trajectory_bag(tmp_path / "whole", trajectory)
    write_trajectory_bag(tmp_path / "split", trajectory, options=WriterOptions(max_bag_duration_ns=2 * 10**8))
    whole, parts = open_bag(tmp_path / "whole"), open_bag(tmp_path / "split")
    whole_info, split_info = info(whole), info(parts)
    assert split_info["files"] == [f"split_{i}.mcap" for i in range(5)]
    for key in ("topics", "run", "duration_s", "message_count"):
        assert split_info[key] == whole_info[key], key
    split_report, whole_report = report(parts), report(whole)
    for key in ("tss_after_enable", "offline", "settling_time_s", "not_trustworthy", "incomplete", "steps"):
        assert split_report[key] == whole_report[key], key
    assert whole_report["incomplete"] is None
    log_times = [m.log_time_ns for m in parts.messages()]  # what export and play read
    assert log_times == sorted(log_times) and len(log_times) == whole.message_count  # merged in log-time order


def test_a_bag_shorter_than_its_run_parameters_say_is_incomplete(tmp_path, capsys):
    # As the bag of a run whose slave was killed at step 791 of 3000.
    write_trajectory_bag(
        tmp_path / "short", simulate(Scenario(dt=1e-3, t_final=3.0, enable_at=0.5), PAPER_GAINS), last_step=791
    )
    assert main(["report", str(tmp_path / "short"), "--no-figures", "--json"]) == 1
    out, err = capsys.readouterr()
    assert json.loads(out)["incomplete"] == [
        "the bag holds steps 0..791 of the run's 0..3000 (steps = 3000 of /colpitts_master)",
        "/controller/u lacks 2208 of the run's 3000 control inputs U_0..U_2999",
    ]
    assert err.startswith("colpitts_analysis: error: incomplete: the bag holds steps 0..791") and err.count("\n") == 1
    assert main(["info", str(tmp_path / "short")]) == 0  # a description, not a verdict
    assert "INCOMPLETE: the bag holds steps 0..791" in capsys.readouterr().out
