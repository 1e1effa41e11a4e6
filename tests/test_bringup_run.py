"""The graph over DDS through the launcher, in both layouts: scheme, synchronisation, faults, bad input.

``composed`` runs the ring nodes in one container process, ``separate`` one
process per node. Runs are as fast as possible (rtf 0) and short; h = 0.01 s
(rate 100) where the paper's scenario needs tens of seconds of sim time to
synchronise.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from node_processes import PRIVATE_DOMAIN, alive, long_run, start_long_run, wait_until_it_catches

from colpitts_bringup import launcher
from colpitts_bringup.config import DEFAULT_PRIORITY
from colpitts_core import cli_support
from colpitts_core.gains import PAPER_GAINS
from colpitts_core.run_record import RunRecord, enable_timeline, gains_timeline, tss_after_enable
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate
from colpitts_graph.realtime import fifo_below

pytestmark = pytest.mark.ros

PAPER = PAPER_GAINS
NODES = ("colpitts_master", "colpitts_slave", "backstepping_controller")
LAYOUTS = ("composed", "separate")
CONDITIONS_IN_PARAMS = Path(__file__).with_name("delay_in_params.yaml")
SMALL_LOG_SEGMENTS = Path(__file__).with_name("small_log_segments.yaml")


def launch(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "colpitts_bringup", *PRIVATE_DOMAIN, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def run_json(tmp_path: Path, *args: str) -> tuple[dict, dict]:
    """Launch, expect success; the JSON summary and the saved arrays."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    states = tmp_path / "states.npz"
    result = launch(*args, "--json", "--save-states", str(states))
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout), dict(np.load(states))


@pytest.fixture(scope="module", params=LAYOUTS)
def paper_run(request, tmp_path_factory):
    """The paper's scenario at h = 0.01 s: 40 s, enabled by the supervisor's service call at 10 s; each publish log
    in 4 segments, consumed as the run goes."""
    layout = request.param
    summary, states = run_json(
        tmp_path_factory.mktemp(f"paper_{layout}"),
        *("--rate", "100", "--duration", "40", "--enable-at", "10", "--rtf", "0", "--layout", layout),
        *("--params", str(SMALL_LOG_SEGMENTS)),
    )
    assert summary["layout"] == layout
    return summary, states


def test_run_equals_offline_simulator_switched_on_exactly_at_enable_at(paper_run):
    summary, states = paper_run
    k_on = summary["enable_step"]
    assert k_on == 1000  # --enable-at 10 s = step 1000, exactly, though the ring runs as fast as it can
    assert summary["enable_response"] == "enabled from step 1000 (t = 10.000000 s)"
    offline = simulate(Scenario(dt=0.01, t_final=40.0, enable_at=10.0), PAPER)
    scale = np.maximum(1.0, np.abs(offline.slave))
    assert np.max(np.abs(states["slave"] - offline.slave) / scale) <= 1e-9
    assert np.max(np.abs(states["master"] - offline.master) / np.maximum(1.0, np.abs(offline.master))) <= 1e-9
    np.testing.assert_allclose(states["u"], offline.u, rtol=1e-9, atol=1e-12)
    assert summary["tss_after_enable"] == pytest.approx(offline.tss, rel=1e-9)
    assert summary["steps"] == 4000
    # The summary, streamed from the logs as they grew, is what the whole published run gives, to the bit.
    published = RunRecord(
        dt=0.01, delay_steps=0, **{key: states[key] for key in ("master", "slave", "u", "enabled", "gains", "t")}
    )
    assert summary["tss_after_enable"] == tss_after_enable(published)
    assert summary["gains"] == gains_timeline(published) and summary["enable"] == enable_timeline(published)


def test_slave_synchronises_after_enabling(paper_run):
    summary, states = paper_run
    error = np.linalg.norm(states["master"] - states["slave"], axis=1)
    k_on = summary["enable_step"]
    assert np.all(states["u"][:k_on] == 0.0) and np.all(states["enabled"][k_on:])
    assert error[k_on] > 1.0  # chaotic, unsynchronised before
    assert summary["final_error_norm"] == pytest.approx(error[-1])
    assert summary["final_error_norm"] < 1e-6
    assert summary["enable"] == [
        {"step": 0, "t": 0.0, "enabled": False},
        {"step": k_on, "t": pytest.approx(k_on * 0.01), "enabled": True},
    ]
    assert summary["gains"] == [{"step": 0, "t": 0.0, "k1": PAPER.k1, "k2": 0.0, "k3": PAPER.k3}]
    for key in ("achieved_rate_hz", "latency_ms_p50", "latency_ms_p99"):
        assert summary[key] > 0
    assert summary["rtf"] == 0.0 and summary["overruns"] is None and summary["bag"] is None


def test_two_runs_of_each_layout_give_identical_state_sequences(tmp_path):
    # The enable step is exact, so the whole schedule is deterministic: every run, either layout, same bits.
    runs = [
        run_json(
            tmp_path / f"{layout}{i}",
            "--rate",
            "100",
            "--duration",
            "5",
            "--enable-at",
            "1",
            "--rtf",
            "0",
            "--layout",
            layout,
        )
        for layout in LAYOUTS
        for i in range(2)
    ]
    (_, first), *others = runs
    assert all(summary["enable_step"] == 100 for summary, _ in runs)
    for _, other in others:
        for key in ("master", "slave", "u", "enabled", "gains"):
            assert np.array_equal(first[key], other[key]), key
    assert not np.isnan(first["slave"]).any()


# The process holding the slave, and how the launcher names it.
HOLDERS = {
    "separate": ("-m colpitts_slave", "node colpitts_slave"),
    "composed": ("-m colpitts_graph.container", "container colpitts_container (colpitts_master, colpitts_slave"),
}


# How the launcher tells of a slave's process that got the signal: the line awaited; what its log must say if the
# launcher exits first; the failure if the line takes 10 s.
NOTICED = {
    signal.SIGKILL: ("died: killed by SIGKILL", "died: ", "a killed node was not noticed"),
    signal.SIGSTOP: ("is stopped (SIGSTOP?)", "is stopped", "a stopped node was not noticed"),
}


def _signal_the_slave(
    tmp_path: Path, layout: str, sig: signal.Signals
) -> tuple[subprocess.Popen, dict[int, str], float, str]:
    """Send ``sig`` to the slave's process of a long run, wait until the launcher says so (``NOTICED``), then until
    it exits: (launcher, node processes, seconds from the signal to the line, the launcher's log)."""
    log = tmp_path / "launcher.err"
    launcher, children = start_long_run(log, layout)
    command, _ = HOLDERS[layout]
    said, ended, unnoticed = NOTICED[sig]
    try:
        os.kill(next(pid for pid, cmd in children.items() if command in cmd), sig)
        signalled_at = time.monotonic()
        while said not in log.read_text():
            assert launcher.poll() is None or ended in log.read_text(), log.read_text()[-2000:]
            assert time.monotonic() - signalled_at < 10, unnoticed
            time.sleep(0.01)
        noticed_after = time.monotonic() - signalled_at
        launcher.wait(timeout=60)
    finally:
        if launcher.poll() is None:
            launcher.kill()
            # A node stopped by SIGSTOP keeps the SIGTERM of its parent's death pending, and a peer of a stopped
            # participant was seen to hang in its DDS shutdown: leave no process of a failed test behind.
            for pid in children:
                if alive(pid):
                    os.kill(pid, signal.SIGKILL)
    return launcher, children, noticed_after, log.read_text()


@pytest.mark.parametrize("layout", LAYOUTS)
def test_a_killed_node_ends_the_run_naming_it(tmp_path, layout):
    launcher, children, said_after, err = _signal_the_slave(tmp_path, layout, signal.SIGKILL)
    assert launcher.returncode == 1
    # Noticed within 0.1 s (DEATH_POLL_S); the line comes after the others' stop, which may take its whole 5-s grace
    # (processes.stop) on a busy machine (0.1-0.4 s on a quiet one, 2.1 s seen on CI).
    assert said_after < 0.1 + 5.0 + 1.0
    assert HOLDERS[layout][1] in err and "died: killed by SIGKILL" in err
    assert "Traceback" not in err
    assert not any(alive(pid) for pid in children), "a node outlived the launcher"
    assert launcher.stdout.read() == ""  # no summary of a broken run


@pytest.mark.parametrize("layout", LAYOUTS)
def test_a_stopped_node_ends_the_run_naming_it_as_stopped(tmp_path, layout):
    launcher, children, noticed_after, err = _signal_the_slave(tmp_path, layout, signal.SIGSTOP)
    assert launcher.returncode == 1
    # Named once its heartbeats are 0.5 s late and the kernel says it is stopped (+ the polls of both loops): 0.6-1.0 s
    # on a quiet machine, 1.8 s seen at load 14. Below the 4-s hang timeout, so it is the stop that was noticed.
    assert noticed_after < 3.5
    line = next(line for line in err.splitlines() if "is stopped (SIGSTOP?)" in line)
    assert HOLDERS[layout][1] in line and "colpitts_slave" in line.split("no heartbeat from")[1]
    assert "Traceback" not in err
    assert not any(alive(pid) for pid in children), "a node outlived the launcher"


def test_a_busy_machine_does_not_end_a_healthy_real_time_run(tmp_path):
    # Four CPU-bound processes beside a real-time run on two cores: its heartbeats come late, but its process
    # runs, so it is slow, not dead (the 0.9-s heartbeat rule ended such runs).
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(4)]
    try:
        summary, _ = run_json(
            tmp_path, *("--rate", "100", "--duration", "10", "--enable-at", "1", "--rtf", "1", "--layout", "composed")
        )
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    assert summary["steps"] == 1000 and summary["enable_step"] == 100
    # The summary states the real-time setup the kernel reports: the ring under SCHED_FIFO by default, or why not.
    realtime = summary["realtime"]
    (ring,) = (setup for label, setup in realtime["processes"].items() if label.startswith("container"))
    refused = [why for why in realtime["not_applied"] if "SCHED_FIFO" in why]
    assert ring["fifo_priority"] == DEFAULT_PRIORITY or refused
    assert realtime["processes"]["launcher"]["fifo_priority"] == fifo_below(DEFAULT_PRIORITY, 1) or refused


@pytest.mark.parametrize("layout", LAYOUTS)
def test_a_launcher_killed_with_sigkill_takes_its_nodes_along(tmp_path, layout):
    launcher, children = start_long_run(tmp_path / "launcher.err", layout)
    launcher.kill()
    launcher.wait(timeout=30)
    deadline = time.monotonic() + 30
    while any(alive(pid) for pid in children):  # SIGTERMed by the kernel when their parent died
        assert time.monotonic() < deadline, "a node outlived a SIGKILLed launcher"
        time.sleep(0.1)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_ctrl_c_stops_every_node_cleanly(tmp_path, layout):
    log = tmp_path / "launcher.err"
    with long_run(log, layout) as (launcher, children):
        assert len(children) == {"composed": 1, "separate": 3}[layout]
        launcher.send_signal(signal.SIGINT)
        launcher.wait(timeout=60)
    err = log.read_text()
    assert launcher.returncode == 130 and "colpitts_bringup: error: interrupted" in err
    assert "Traceback" not in err
    assert not any(alive(pid) for pid in children), "a node outlived the launcher"


def _interrupted_after(after_s: float, *args: str) -> tuple[subprocess.Popen, str, str]:
    """A 60-s run with ``args``, sent SIGINT ``after_s`` after it was started, but not before its first line ran (a
    signal before that is the interpreter's own start-up, which a loaded machine can stretch past 0.2 s): the
    process, its stdout and stderr."""
    started_at = time.monotonic()
    launcher = subprocess.Popen(
        [sys.executable, "-m", "colpitts_bringup", "--duration", "60", "--enable-at", "1", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    wait_until_it_catches(launcher.pid, signal.SIGTERM)
    time.sleep(max(0.0, after_s - (time.monotonic() - started_at)))
    launcher.send_signal(signal.SIGINT)
    out, err = launcher.communicate(timeout=60)
    return launcher, out, err


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("after_s", [0.2, 1.2])  # while the launcher imports; while the nodes start and import
def test_ctrl_c_during_start_up_is_exit_130_without_a_traceback(layout, after_s):
    launcher, out, err = _interrupted_after(after_s, "--layout", layout)
    assert launcher.returncode == 130
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert err.strip().splitlines()[-1] in ("colpitts_bringup: interrupted", "colpitts_bringup: error: interrupted")
    assert out == ""


@pytest.mark.parametrize("after_s", [1.0, 3.0])  # while the launcher imports; once it runs
def test_ctrl_c_with_json_prints_one_object_saying_interrupted(after_s):
    launcher, out, err = _interrupted_after(after_s, "--json")
    assert launcher.returncode == 130 and "Traceback" not in err
    assert len(out.splitlines()) == 1 and json.loads(out) == {"error": "interrupted"}


@pytest.mark.parametrize("layout", LAYOUTS)
def test_non_finite_control_is_not_published_and_ends_the_run(tmp_path, layout):
    # k3 (x_m - x_s) overflows for x_s = -1e308: U_0 = inf.
    result = launch(
        *("--rate", "100", "--duration", "2", "--enable-at", "0", "--rtf", "0", "--slave-x0=-1e308,0,0"),
        *("--layout", layout),
    )
    assert result.returncode == 1
    assert "[backstepping_controller]: non-finite control input at step 0" in result.stderr
    holder = {"separate": "node backstepping_controller", "composed": "container colpitts_container"}[layout]
    assert holder in result.stderr and "exit status 1" in result.stderr
    # The launcher's line says why the process ended: its own last error line.
    last = result.stderr.strip().splitlines()[-1]
    assert "exit status 1 (its last error line: [ERROR] " in last and "non-finite control input at step 0" in last
    assert "Traceback" not in result.stderr
    assert result.stdout == ""


def test_a_diverging_run_exits_1_saying_where_with_valid_json():
    # |e_0|^2 = (1e300 - 10.45)^2 overflows: the error figures are null, not Infinity.
    result = launch(
        "--rate", "100", "--duration", "1", "--enable-at", "0", "--rtf", "0", "--slave-x0", "1e300,0,0", "--json"
    )
    assert result.returncode == 1
    assert result.stderr.strip().splitlines()[-1] == "colpitts_bringup: error: diverged at step 0 (t = 0.000000 s)"
    summary = json.loads(result.stdout, parse_constant=lambda token: pytest.fail(f"not JSON: {token}"))
    assert summary["diverged_at_step"] == 0
    assert summary["tss_after_enable"] is None and summary["final_error_norm"] is None


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--rate", "0"], "--rate must lie in [1, 1000000]"),
        (["--rate", "1e7"], "--rate must lie in [1, 1000000]"),  # the nodes' own range, before any starts
        (["--rtf", "-1"], "--rtf must be >= 0"),
        (["--duration", "nan"], "must be finite"),
        (["--duration", "1.0005", "--enable-at", "0"], "not a whole number of steps"),
        (["--enable-at", "80"], "enable_at"),
        (["--params", "/no/such/file.yaml"], "no such file"),
        (["--slave-x0", "1,2"], "argument --slave-x0: needs 3 comma-separated values, got 2 in '1,2'"),
        (["--save-states", "/no/such/dir/s.npz"], "no such directory"),
        (["--save-states", "/tmp"], "--save-states: /tmp is a directory"),
        (["--record", str(Path(__file__).parent)], "exists and is not an empty directory; not overwriting"),
        (["--priority", "10", "--rtf", "0"], "--priority needs"),
        (["--lead", "40"], "--lead < --window"),
        (["--layout", "bogus"], "invalid choice: 'bogus'"),
        (["--bogus"], "unrecognized arguments"),
        (["--discovery-window", "-1"], "--discovery-window must lie in [0, 60] s, got -1.0"),
        (["--delay-steps", "-1"], "argument --delay-steps: must be >= 0, got -1"),
        (["--delay-steps", "1.5"], "argument --delay-steps: not an integer: '1.5'"),
        (["--delay-steps", "600", "--rate", "100", "--duration", "6", "--enable-at", "1"], "longer than the run"),
        (["--noise-std", "-0.1"], "argument --noise-std: must be >= 0"),
        (["--noise-std", "inf"], "argument --noise-std: must be finite"),
        (["--slave-params", "30,0.8,-20,0.08,10"], "slave parameter c must be > 0, got -20.0"),
        (["--slave-params", "30,0.8,nan,0.08,10"], "must be finite"),
        (["--mismatch", "0.1", "--slave-params", "1,1,1,1,1"], "not allowed with argument"),
        (["--params", str(CONDITIONS_IN_PARAMS)], "delay_steps of backstepping_controller (use --delay-steps)"),
    ],
)
def test_bad_command_line_is_one_line_and_exit_2(args, message, capsys):
    # In this process: the launcher checks every option before it starts anything (the case below runs it whole).
    assert cli_support.run_main(launcher.main, args, prog=launcher.PROG) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1 and err.startswith("colpitts_bringup: error:")


def test_a_bad_command_line_ends_the_launcher_process_with_one_line_and_exit_2():
    result = launch("--rate", "0", timeout=60)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr == "colpitts_bringup: error: --rate must lie in [1, 1000000] steps per second, got 0.0\n"


@pytest.mark.parametrize("layout", LAYOUTS)
def test_a_parameter_no_node_has_in_params_is_named_and_exit_2(tmp_path, layout):
    params = tmp_path / "typo.yaml"
    params.write_text("backstepping_controller:\n  ros__parameters:\n    k_3: 2.0\n")
    result = launch("--duration", "1", "--enable-at", "0", "--rtf", "0", "--layout", layout, "--params", str(params))
    assert result.returncode == 2 and result.stdout == ""
    named = "/backstepping_controller has no parameter 'k_3' (its parameters: adaptation_gain, delay_steps, "
    assert named in result.stderr
    assert result.stderr.strip().splitlines()[-1].endswith("refused its parameters (its line above says why)")
    assert "Traceback" not in result.stderr


# The launcher with its refusal of --params bypassed: the master is given rate_hz 500 after the launcher's files.
_BYPASSED_PARAMS = """
import sys
import yaml
from colpitts_bringup import launcher, node_arguments, orchestration

def with_bypass(config, *, log_dir):
    extra = log_dir / "bypass.yaml"
    extra.write_text(yaml.safe_dump({"/colpitts_master": {"ros__parameters": {"rate_hz": 500.0}}}))
    return (*node_arguments.write_parameter_files(config, log_dir=log_dir), extra)

orchestration.write_parameter_files = with_bypass
sys.exit(launcher.entry_point())
"""


def test_a_node_that_ran_with_other_parameters_than_the_summary_states_fails_the_run():
    args = ("--rate", "100", "--duration", "1", "--enable-at", "0", "--rtf", "0", "--json")
    result = subprocess.run(
        [sys.executable, "-c", _BYPASSED_PARAMS, *PRIVATE_DOMAIN, *args],
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert result.returncode == 1, result.stderr[-3000:]
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith("colpitts_bringup: error: the run is not the one its summary states: ")
    assert "colpitts_master ran with rate_hz = 500.0, the summary states 100.0" in line
    assert "Traceback" not in result.stderr
    summary = json.loads(result.stdout)  # the summary as stated, and why it is not to be trusted
    assert summary["dt"] == 0.01 and summary["error"] == line.removeprefix("colpitts_bringup: error: ")
