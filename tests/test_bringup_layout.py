"""The launcher's layouts and its reading of the publish logs, in this process (no ROS graph)."""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml

from colpitts_bringup.config import RunConfig
from colpitts_bringup.node_arguments import NODE_PACKAGES, node_parameters, node_specs, write_parameter_files
from colpitts_bringup.orchestration import graph_already_there
from colpitts_bringup.run_logs import IncompleteLogError, RunLogs
from colpitts_bringup.summary import summarize
from colpitts_graph.container import ComponentError, load_node_class, main
from colpitts_graph.publish_log import CONTROL_RECORD, MASTER_RECORD, STATE_RECORD, SegmentSource, segment_path
from colpitts_graph.topics import RECORDER_NODE

RING = ("colpitts_master", "colpitts_slave", "backstepping_controller")


def test_composed_is_one_container_of_the_three_node_classes_and_separate_one_process_each(tmp_path):
    params = tmp_path / "p.yaml"
    composed = node_specs(RunConfig(layout="composed"), params_files=[params])
    assert [(s.name, s.module, s.nodes) for s in composed] == [("colpitts_container", "colpitts_graph.container", RING)]
    components = composed[0].args[: composed[0].args.index("--ros-args")]
    assert [load_node_class(c).__name__ for c in components] == ["MasterNode", "SlaveNode", "ControllerNode"]
    separate = node_specs(RunConfig(layout="separate", record_dir=str(tmp_path / "bag")), params_files=[params])
    assert [(s.module, s.nodes) for s in separate] == [
        *((NODE_PACKAGES[n][0], (n,)) for n in RING),
        ("colpitts_recorder", ("colpitts_recorder",)),
    ]
    for spec in (*composed, *separate[:3]):  # the same parameters either way
        assert spec.args[-3:] == ("--ros-args", "--params-file", str(params))
    assert separate[1].label == "node colpitts_slave"
    assert composed[0].label.startswith("container colpitts_container (colpitts_master, colpitts_slave")


def test_node_parameters_are_keyed_by_node_and_switch_on_at_the_exact_step(tmp_path):
    config = RunConfig(duration=3.0, rate_hz=100.0, enable_at=1.5, rtf=0.0, slave_x0=(1.0, 2.0, 3.0))
    document = node_parameters(config)
    master = document["/colpitts_master"]["ros__parameters"]
    slave = document["/colpitts_slave"]["ros__parameters"]
    controller = document["/backstepping_controller"]["ros__parameters"]
    assert controller["enable_step"] == 150 and master["steps"] == 300 and master["rtf"] == 0.0
    assert slave["initial_state"] == [1.0, 2.0, 3.0] and "initial_state" not in master
    # Each node keeps its log on its own host (the file may go to another): the launcher pulls it over a service.
    assert not any("publish_log" in p for p in (master, slave, controller))
    # Matches each publisher waits for: the ring's own subscribers, and the recorder when recording.
    assert (master["min_subscribers"], slave["min_subscribers"], controller["min_subscribers"]) == (1, 2, 1)
    recording = node_parameters(RunConfig(record_dir=str(tmp_path / "bag")))
    assert recording["/colpitts_slave"]["ros__parameters"]["min_subscribers"] == 3


def test_an_unknown_layout_is_refused():
    with pytest.raises(ValueError, match="--layout must be one of composed, separate"):
        RunConfig(layout="threads")


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("colpitts_master.master_node", "a component is MODULE:CLASS"),
        ("no_such_package.module:Node", "cannot import 'no_such_package.module'"),
        ("colpitts_master.master_node:PAPER_PARAMS", "is not a rclpy Node subclass"),
    ],
)
def test_container_refuses_a_bad_component_in_one_line(spec, message, capsys):
    with pytest.raises(ComponentError, match=message):
        load_node_class(spec)
    assert main(["container", spec, "--ros-args", "-p", "x:=1"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def _write(path: Path, dtype: np.dtype, rows: list[tuple]) -> None:
    with segment_path(path, 0).open("ab") as file:
        file.write(np.array(rows, dtype=dtype).tobytes())


def _logs(tmp_path: Path, n: int, *, late: set[int] = frozenset(), delay: int = 0, of: int | None = None) -> None:
    """Logs of an n-step run at 1 kHz from t0 = 100 s on the master's clock: step k due at 100 + (k + 1) ms,
    finished (S_{k+1} at the master) 0.3 ms after that if k in ``late``, else 0.3 ms before; the slave's and the
    controller's on clocks of their own. U_k computed from the states of step k - ``delay``, the law's from step 2
    on."""
    t0, h = 100.0, 1e-3
    finished = [t0 + (k + 1) * h + (3e-4 if k in late else -3e-4) if k < (of or n) else np.nan for k in range(n + 1)]
    master = [(t0 + k * h, t0 + (k + 1) * h, finished[k], k, k, 0.0, 0.0) for k in range(n + 1)]
    slave = [(5e4 + k * h, np.nan, k, 0.0, 0.0, 0.0) for k in range(n + 1)]
    control = [(-3.0 + k * h, k, k - delay if k >= delay else -1, 0.5 * k, k >= 2, 0.1, 0.0, 2.0) for k in range(n)]
    _write(tmp_path / "colpitts_master", MASTER_RECORD, master)
    _write(tmp_path / "colpitts_slave", STATE_RECORD, slave)
    _write(tmp_path / "backstepping_controller", CONTROL_RECORD, control)


def _run_logs(tmp_path: Path, *, n_steps: int, delay: int = 0) -> RunLogs:
    """The consumer of the logs ``_logs`` writes in ``tmp_path``."""
    sources = {node: SegmentSource(tmp_path / node) for node in RING}
    return RunLogs(sources, n_steps=n_steps, dt=1e-3, delay_steps=delay, rtf=1.0)


def _read(tmp_path: Path, *, n_steps: int, delay: int = 0) -> tuple:
    logs = _run_logs(tmp_path, n_steps=n_steps, delay=delay)
    logs.consume()
    return logs.finish()


def test_run_logs_give_the_published_facts_and_the_timing(tmp_path):
    _logs(tmp_path, 6, late={1, 2, 4})
    facts, stats = _read(tmp_path, n_steps=6)
    assert facts.enable_step == 2 and facts.final_error_norm == 6.0
    assert facts.gains == [{"step": 0, "t": 0.0, "k1": 0.1, "k2": 0.0, "k3": 2.0}]
    assert stats["overruns"] == 3 and stats["late_episodes"] == 2 and stats["caught_up"] is True
    assert stats["lateness_ms_max"] == pytest.approx(0.3)


def test_a_delayed_run_switches_on_at_the_step_whose_states_gave_the_first_enabled_input(tmp_path):
    _logs(tmp_path, 6, delay=2)
    facts, _ = _read(tmp_path, n_steps=6, delay=2)
    assert facts.enable_step == 0
    assert summarize(facts, stats={}, layout="composed", bag=None)["enable_step"] == 0


def test_run_logs_refuse_a_log_with_a_missing_step_or_another_delay(tmp_path):
    _logs(tmp_path, 6)
    with pytest.raises(IncompleteLogError, match="node colpitts_master logged step 6 unfinished: S_7 never reached it"):
        _read(tmp_path, n_steps=7)  # M_6, the last step of 6, is not followed by an S_7
    with pytest.raises(IncompleteLogError, match="logged input 0 as computed from step 0; the run's delay is 1 steps"):
        _read(tmp_path, n_steps=6, delay=1)


def test_run_logs_count_late_steps_from_only_what_was_appended(tmp_path):
    logs = _run_logs(tmp_path, n_steps=8)
    logs.consume()
    assert logs.late == 0  # no logs yet
    _logs(tmp_path, 4, late={0, 3}, of=8)
    logs.consume()
    assert logs.late == 2
    logs.consume()
    assert logs.late == 2  # nothing new, nothing counted twice


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("backstepping_controller:\n  ros__parameters:\n    k3: [1, 2\n", "is not valid YAML at line 4, column 1"),
        ("backstepping_controler:\n  ros__parameters:\n    k3: 2.0\n", "names node 'backstepping_controler'"),
        ("- k3\n", "must map node names to their ros__parameters"),
        ("/colpitts_slave:\n  k3: 2.0\n", "node '/colpitts_slave' needs a ros__parameters mapping"),
    ],
)
def test_a_bad_params_file_is_refused_before_any_process_starts(tmp_path, text, message):
    path = tmp_path / "params.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=re.escape(message)):
        RunConfig(params_file=str(path))


def test_the_shipped_params_file_and_wildcards_are_accepted(tmp_path):
    RunConfig(params_file=str(Path(__file__).parents[1] / "ros2_ws/src/colpitts_bringup/config/paper_gains.yaml"))
    wildcard = tmp_path / "all.yaml"
    wildcard.write_text("/**:\n  ros__parameters:\n    use_sim_time: true\n")
    RunConfig(params_file=str(wildcard))


def test_a_namespaced_run_puts_every_process_its_parameters_and_the_users_in_the_namespace(tmp_path):
    user = tmp_path / "gains.yaml"
    user.write_text(
        "backstepping_controller:\n  ros__parameters:\n    k3: 2.0\n"
        "/colpitts_slave:\n  ros__parameters:\n    use_sim_time: true\n"
        "/**:\n  ros__parameters:\n    use_sim_time: false\n"
    )
    config = RunConfig(namespace="run_a", params_file=str(user), record_dir=str(tmp_path / "bag"), layout="separate")
    assert config.namespace == "/run_a"
    ours, theirs = write_parameter_files(config, log_dir=tmp_path)
    assert set(yaml.safe_load(ours.read_text())) == {f"/run_a/{node}" for node in RING}
    assert yaml.safe_load(theirs.read_text()) == {
        "/run_a/backstepping_controller": {"ros__parameters": {"k3": 2.0}},
        "/run_a/colpitts_slave": {"ros__parameters": {"use_sim_time": True}},
        "/**": {"ros__parameters": {"use_sim_time": False}},
    }
    in_namespace = ("-r", "__ns:=/run_a", "-r", "/clock:=/run_a/clock")
    for spec in node_specs(config, params_files=[ours, theirs]):
        start = spec.args.index("--ros-args")
        assert spec.args[start + 1 : start + 5] == in_namespace, spec
    root = node_specs(RunConfig(record_dir=str(tmp_path / "bag2")), params_files=[ours])
    assert not any("__ns:=" in arg for spec in root for arg in spec.args)


def test_the_bag_split_options_go_to_the_recorder_and_need_record(tmp_path):
    bag = str(tmp_path / "bag")
    config = RunConfig(record_dir=bag, max_bag_size=10**6, max_bag_duration=60.0, namespace="run_a")
    [recorder] = [spec for spec in node_specs(config, params_files=[]) if spec.name == RECORDER_NODE]
    split = ("--max-bag-size", "1000000", "--max-bag-duration", "60.0")
    in_namespace = ("-r", "__ns:=/run_a", "-r", "/clock:=/run_a/clock", "-r", "/diagnostics:=/run_a/diagnostics")
    assert recorder.args == (bag, *split, "--ros-args", *in_namespace)
    [plain] = [spec for spec in node_specs(RunConfig(record_dir=bag), params_files=[]) if spec.name == RECORDER_NODE]
    assert plain.args == (bag,)
    with pytest.raises(ValueError, match="--max-bag-size and --max-bag-duration need --record"):
        RunConfig(max_bag_duration=5.0)
    with pytest.raises(ValueError, match="--max-bag-size must be >= 0"):
        RunConfig(record_dir=bag, max_bag_size=-1)


@pytest.mark.parametrize(("namespace", "message"), [("run a", "is not a ROS namespace"), ("/a//b", "namespace")])
def test_a_bad_namespace_is_refused(namespace, message):
    with pytest.raises(ValueError, match=message):
        RunConfig(namespace=namespace)


def test_a_params_file_for_another_namespace_is_refused(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("/run_b/backstepping_controller:\n  ros__parameters:\n    k3: 2.0\n")
    with pytest.raises(ValueError, match=re.escape("(/run_a/colpitts_master, /run_a/colpitts_slave")):
        RunConfig(namespace="/run_a", params_file=str(path))
    RunConfig(namespace="/run_b", params_file=str(path))


def test_another_graph_is_told_from_this_runs_own_nodes_by_count():
    alone = Counter({"colpitts_supervisor": 1})
    assert graph_already_there(alone, own={"colpitts_supervisor"}) == []
    other = Counter({"colpitts_supervisor": 2, "colpitts_master": 1, "colpitts_slave": 1})
    assert graph_already_there(other, own={"colpitts_supervisor"}) == [
        "colpitts_master",
        "colpitts_slave",
        "colpitts_supervisor",
    ]
    ours = {"colpitts_supervisor", *RING}
    assert graph_already_there(Counter(ours), own=ours) == []
    # A recorder this run does not have is another graph's.
    assert graph_already_there(Counter([*ours, "colpitts_recorder"]), own=ours) == ["colpitts_recorder"]
