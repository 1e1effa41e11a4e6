"""One run over two hosts: the master on host A (a member, ``--join --nodes master``), the slave and the controller
on host B (the driver), each host a network namespace, the two joined by a veth pair (198.18.0.1 and .2, the
benchmark-testing range); a third host C on a second link to B for a foreign publisher.

The split run equals the offline scheme (its bag, recorded on the driver's host), switches on at the exact step,
and its data crossed the link (the veth's counters). Ctrl-C on the driver ends both hosts; a member whose driver
is killed ends, naming it; a publisher from the third host that names B as its static peer joins the LOCALHOST
run and is named. Skipped, with the reason, where ``ip netns`` is not permitted.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from netns import Host, NetnsUnavailableError, linked_hosts
from node_processes import PRIVATE_DOMAIN

from colpitts_analysis.bag import open_bag
from colpitts_analysis.cli import main
from colpitts_analysis.run import extract_run
from colpitts_core.gains import PAPER_GAINS
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate

pytestmark = pytest.mark.ros

LAUNCHER = (sys.executable, "-m", "colpitts_bringup", *PRIVATE_DOMAIN)
STARTED = "started: h ="  # the master's log line: the run is on


@pytest.fixture(scope="module")
def hosts() -> Iterator[dict[str, Host]]:
    """A and B on 198.18.0.0/30, C and B on 198.18.0.4/30, for the module."""
    made = linked_hosts(str(os.getpid()), [("a", "b", 0), ("c", "b", 4)])
    try:
        yield_hosts = made.__enter__()
    except NetnsUnavailableError as why:
        pytest.skip(f"no network namespaces here: {why}")
    try:
        yield yield_hosts
    finally:
        made.__exit__(None, None, None)


def start(host: Host, log: Path, *args: str) -> subprocess.Popen:
    """The launcher with ``args`` on ``host``; stderr to ``log``, stdout kept."""
    with log.open("w") as stderr:
        return subprocess.Popen(host.command([*LAUNCHER, *args]), stdout=subprocess.PIPE, stderr=stderr, text=True)


def wait_for(log: Path, text: str, *processes: subprocess.Popen, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in log.read_text():
        assert all(p.poll() is None for p in processes), log.read_text()[-3000:]
        assert time.monotonic() < deadline, f"no {text!r} in {log}"
        time.sleep(0.1)


def split_run(hosts: dict[str, Host], tmp_path: Path, *, member_layout: str, driver_layout: str) -> dict:
    """A split run as fast as possible (100 Hz, 20 s, enabled at 10 s), each host's nodes in its layout, recording on
    the driver's host B: both launchers' status, stdout and stderr, the bag, and what crossed A's end of the link."""
    bag = tmp_path / "bag"
    a, b = hosts["a"], hosts["b"]
    before = a.counters()
    member_log, driver_log = tmp_path / "member.err", tmp_path / "driver.err"
    member = start(a, member_log, "--join", "--nodes", "master", "--layout", member_layout, "--peers", b.address)
    options = ("--rate", "100", "--duration", "20", "--enable-at", "10", "--rtf", "0", "--json")
    driver = start(
        b, driver_log, "--nodes", "slave,controller", "--layout", driver_layout, "--peers", a.address, *options,
        "--record", str(bag),
    )  # fmt: skip
    out, _ = driver.communicate(timeout=240)
    member_out, _ = member.communicate(timeout=30)
    after = a.counters()
    return {
        "driver": (driver.returncode, out, driver_log.read_text()),
        "member": (member.returncode, member_out, member_log.read_text()),
        "bag": bag,
        "crossed": {key: after[key] - before[key] for key in after},
    }


def assert_equals_offline(bag: Path) -> None:
    """The bag's states are the offline scheme's (1e-9 relative), switched on at exactly step 1000."""
    run = extract_run(open_bag(bag))
    offline = simulate(Scenario(dt=0.01, t_final=20.0, enable_at=10.0), PAPER_GAINS)
    assert run.n_steps == 2000 and run.enable_step == 1000
    for recorded, expected in ((run.master, offline.master), (run.slave, offline.slave)):
        assert np.max(np.abs(recorded - expected) / np.maximum(1.0, np.abs(expected))) <= 1e-9


@pytest.fixture(scope="module")
def finished_split_run(hosts, tmp_path_factory):
    """The member's master in a container, the driver's slave and controller one process each."""
    return split_run(hosts, tmp_path_factory.mktemp("split"), member_layout="composed", driver_layout="separate")


def test_a_split_run_equals_offline_switches_on_exactly_and_its_data_crossed_the_link(finished_split_run, hosts):
    status, out, err = finished_split_run["driver"]
    assert status == 0, err[-3000:]
    member_status, member_out, member_err = finished_split_run["member"]
    assert member_status == 0, member_err[-3000:]
    assert "member: ran colpitts_master here" in member_out
    summary = json.loads(out)
    assert summary["enable_response"] == "enabled from step 1000 (t = 10.000000 s)"
    # Where each node ran: the heartbeats' host (both namespaces share the host name, so by its netns address here).
    assert set(summary["nodes"]) == {"/colpitts_master", "/colpitts_slave", "/backstepping_controller"}
    assert_equals_offline(finished_split_run["bag"])
    offline = simulate(Scenario(dt=0.01, t_final=20.0, enable_at=10.0), PAPER_GAINS)
    assert summary["enable_step"] == 1000 and summary["tss_after_enable"] == pytest.approx(offline.tss, rel=1e-9)
    # Host A sent every master state to B (an OscillatorState is 80 bytes of CDR before its UDP and RTPS headers),
    # and received B's slave states back.
    crossed = finished_split_run["crossed"]
    assert crossed["tx_bytes"] > 2001 * 80 and crossed["rx_bytes"] > 2001 * 80, crossed
    assert crossed["tx_packets"] > 100 and crossed["rx_packets"] > 100, crossed
    assert "foreign" not in err and "Traceback" not in err + member_err


def test_each_hosts_nodes_in_one_container_equal_offline_and_the_member_states_its_real_time_setup(hosts, tmp_path):
    """The other way round: the driver's slave and controller share a container, the member's master runs alone
    (one process per node); the member's summary lists its processes' real-time setup as the kernel has it."""
    finished = split_run(hosts, tmp_path, member_layout="separate", driver_layout="composed")
    status, out, err = finished["driver"]
    member_status, member_out, member_err = finished["member"]
    assert status == 0 and member_status == 0, (err + member_err)[-3000:]
    assert_equals_offline(finished["bag"])
    realtime = json.loads(out)["realtime"]["processes"]
    assert "container colpitts_container (colpitts_slave, backstepping_controller)" in realtime
    # As fast as possible: no SCHED_FIFO asked (it would starve the machine), on either host.
    assert "ring priority      none as fast as possible" in member_out
    assert "real-time setup    node colpitts_master: SCHED_OTHER" in member_out
    assert "real-time setup    launcher: SCHED_OTHER" in member_out


def test_report_on_the_split_runs_bag_equals_offline(finished_split_run, capsys):
    """What a user on two machines does next: ``report`` on the driver's bag, the offline twin re-simulated."""
    assert main(["report", str(finished_split_run["bag"]), "--no-figures"]) == 0
    assert "max state difference 0" in capsys.readouterr().out


def long_split_run(hosts: dict[str, Host], tmp_path: Path) -> tuple[subprocess.Popen, subprocess.Popen, Path, Path]:
    """A real-time split run of 600 s, once the master has started."""
    a, b = hosts["a"], hosts["b"]
    member_log, driver_log = tmp_path / "member.err", tmp_path / "driver.err"
    member = start(a, member_log, "--join", "--nodes", "master", "--peers", b.address)
    driver = start(
        b, driver_log, "--nodes", "slave,controller", "--peers", a.address, "--duration", "600", "--enable-at", "1"
    )
    wait_for(member_log, STARTED, member, driver)
    return member, driver, member_log, driver_log


def ended(process: subprocess.Popen, timeout_s: float) -> float:
    """Seconds until ``process`` ended (at most ``timeout_s``, else the test fails)."""
    started = time.monotonic()
    process.wait(timeout=timeout_s)
    return time.monotonic() - started


def test_ctrl_c_on_the_driver_ends_the_run_on_both_hosts(hosts, tmp_path):
    member, driver, member_log, driver_log = long_split_run(hosts, tmp_path)
    driver.send_signal(signal.SIGINT)
    ended(driver, 30)
    ended(member, 30)
    assert driver.returncode == 130, driver_log.read_text()[-2000:]
    assert member.returncode == 1
    assert "the run ended at its driver" in member_log.read_text() and "interrupted" in member_log.read_text()
    assert "Traceback" not in driver_log.read_text() + member_log.read_text()
    time.sleep(0.5)
    assert hosts["a"].pids() == [] and hosts["b"].pids() == []  # nothing left running on either host


def test_a_member_whose_driver_is_killed_ends_within_seconds_naming_it(hosts, tmp_path):
    member, driver, member_log, _ = long_split_run(hosts, tmp_path)
    driver.kill()  # SIGKILL: the driver's nodes go with it (they die with their parent), nothing says goodbye
    ended(member, 30)
    err = member_log.read_text()
    assert member.returncode == 1, err[-2000:]
    assert "lost the run's driver /colpitts_supervisor: no word from it for 3." in err
    time.sleep(0.5)
    assert hosts["a"].pids() == [] and hosts["b"].pids() == []


def test_a_foreign_publisher_from_a_third_host_is_named(hosts, tmp_path):
    """Host C names B (its address on the C-B link) as its static peer: under LOCALHOST discovery it still joins B's
    run, and is foreign."""
    member, driver, _member_log, driver_log = long_split_run(hosts, tmp_path)
    intruder = subprocess.Popen(
        hosts["c"].command([sys.executable, str(Path(__file__).with_name("intruder.py")), "/clock"]),
        env={**os.environ, "ROS_STATIC_PEERS": hosts["b"].addresses[1], "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        ended(driver, 60)
        ended(member, 30)
    finally:
        intruder.kill()
        intruder.wait()
    err = driver_log.read_text()
    assert driver.returncode == 1, err[-2000:]
    assert "a foreign publisher on /clock: node /intruder" in err
    assert member.returncode == 1
