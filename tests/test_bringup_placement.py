"""Placement, in this process: --nodes and --peers as the launcher reads them, the discovery environment, the
driver's settings as a member takes them (and refuses when they contradict its options), the driver's verdict on a
remote node, and a member's options that are the driver's refused in one line before anything starts."""

from __future__ import annotations

import dataclasses
import json
import os
from argparse import ArgumentTypeError

import pytest

from colpitts_bringup import launcher
from colpitts_bringup.config import RunConfig
from colpitts_bringup.liveness import CUT_OFF_AFTER_S, remote_verdict
from colpitts_bringup.placement import (
    DriverSettings,
    discovery_environment,
    parse_nodes,
    parse_peers,
    settings_message,
)
from colpitts_core import cli_support
from colpitts_core.adaptive import adaptive_law
from colpitts_core.conditions import Conditions
from colpitts_core.model import ColpittsParams
from colpitts_graph.topics import CONTROLLER_NODE, MASTER_NODE, SLAVE_NODE


def test_nodes_are_named_short_and_come_in_the_ring_order():
    assert parse_nodes("controller,slave") == (SLAVE_NODE, CONTROLLER_NODE)
    assert parse_nodes("master") == (MASTER_NODE,)
    with pytest.raises(ArgumentTypeError, match="'plant': choose from master, slave, controller"):
        parse_nodes("plant")
    with pytest.raises(ArgumentTypeError, match="names a node twice"):
        parse_nodes("master,master")


def test_peers_are_addresses_or_host_names_and_set_ros_static_peers():
    assert parse_peers("198.18.0.2,hostb.lab,fe80::1") == ("198.18.0.2", "hostb.lab", "fe80::1")
    with pytest.raises(ArgumentTypeError, match="'a b' is not an IP address or a host name"):
        parse_peers("a b")
    config = RunConfig(discovery="subnet", peers=("198.18.0.2", "hostb"))
    assert discovery_environment(config) == {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
        "ROS_STATIC_PEERS": "198.18.0.2;hostb",
    }
    assert discovery_environment(RunConfig()) == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def _driver(**options) -> RunConfig:
    return RunConfig(nodes=(SLAVE_NODE, CONTROLLER_NODE), **options)


def test_a_member_runs_the_drivers_settings_whatever_its_defaults():
    driver = _driver(
        rate_hz=500.0,
        duration=3.0,
        rtf=0.0,
        enable_at=1.0,
        window=16,
        lead=4,
        master_x0=(1.0, 2.0, 3.0),
        conditions=Conditions(delay_steps=2, slave_params=ColpittsParams(a=31.0), noise_std=0.01, noise_seed=3),
        law=adaptive_law(2.0),
        record_dir="bag",
        namespace="/run_a",
    )
    document = {"/run_a/backstepping_controller": {"ros__parameters": {"k3": 3.0}}}
    text = settings_message(driver, params_document=document, host="b", pid=7)
    settings = DriverSettings.from_message(text)
    assert (settings.nodes, settings.host, settings.pid) == ((SLAVE_NODE, CONTROLLER_NODE), "b", 7)
    member = settings.member_config(RunConfig(nodes=(MASTER_NODE,), join=True, layout="separate"), given={})
    shared = ("duration", "rate_hz", "rtf", "enable_at", "window", "lead", "master_x0", "slave_x0", "conditions", "law")
    assert {f: getattr(member, f) for f in shared} == {f: getattr(driver, f) for f in shared}
    assert member.record_dir == "bag" and member.namespace == "/run_a" and member.params_document == document
    assert member.nodes == (MASTER_NODE,) and member.layout == "separate" and member.join


def test_a_member_given_a_run_option_of_another_value_refuses_naming_both():
    settings = DriverSettings.from_message(settings_message(_driver(), params_document=None, host="b", pid=7))
    member = RunConfig(nodes=(MASTER_NODE,), join=True)
    assert settings.member_config(member, given={"rate_hz": 1000.0}).rate_hz == 1000.0  # the same: fine
    with pytest.raises(ValueError, match=r"--rate 500 \(the driver's: 1000\)"):
        settings.member_config(member, given={"rate_hz": 500.0})
    with pytest.raises(ValueError, match=r"--law or --adaptation-gain \{'name': 'adaptive', 'adaptation_gain': 5.0\} "):
        settings.member_config(member, given={"law": adaptive_law()})
    with pytest.raises(ValueError, match=r"the driver on b \(pid 7\) runs colpitts_slave itself"):
        settings.member_config(RunConfig(nodes=(SLAVE_NODE,), join=True), given={})


def test_a_remote_node_is_cut_off_only_when_neither_it_nor_its_member_is_heard_from():
    def verdict(node_s: float, member_s: float | None) -> str | None:
        return remote_verdict(MASTER_NODE, host="a", node_silent_s=node_s, member_silent_s=member_s)

    assert verdict(CUT_OFF_AFTER_S + 5, 0.1) is None  # a busy node whose member still beats: its member judges
    assert verdict(0.1, CUT_OFF_AFTER_S + 5) is None  # a member gone quiet, its node beating
    assert verdict(CUT_OFF_AFTER_S - 0.1, None) is None
    cut = verdict(CUT_OFF_AFTER_S + 0.2, CUT_OFF_AFTER_S + 0.3)
    assert cut == (
        "node colpitts_master on a: no heartbeat from it nor from the launcher that started it for 1.7 s: cut off, "
        "or its host is down"
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--join"], "--join needs --nodes"),
        (["--join", "--nodes", "master", "--record", "bag"], "--join: --record belong(s) to the run's driver"),
        (["--join", "--nodes", "master", "--params", "p.yaml"], "--join: --params belong(s) to the run's driver"),
        (["--nodes", "plant"], "argument --nodes: 'plant': choose from master, slave, controller"),
        (["--peers", "a;b"], "argument --peers: 'a;b' is not an IP address or a host name"),
        (["--discovery", "everywhere"], "invalid choice: 'everywhere'"),
    ],
)
def test_placement_options_that_cannot_work_are_one_line_exit_2(argv, message, capsys):
    status = cli_support.run_main(launcher.main, [*argv, "--json"], prog=launcher.PROG)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert status == 2 and len(lines) == 1 and message in lines[0], err
    assert message in json.loads(out)["error"]


def test_a_member_with_every_node_or_none_is_not_a_config():
    with pytest.raises(ValueError, match="--nodes: each of"):
        dataclasses.replace(RunConfig(), nodes=())


def test_a_run_over_hosts_gets_udp_sockets_with_room_and_a_run_on_one_host_the_graphs_profile(tmp_path, monkeypatch):
    """The Fast DDS profile of a run (``colpitts_bringup.transport``), in the environment of the ``with`` block
    only: a split run's for its driver and its members, the graph's on one host, the user's own over either."""
    import xml.etree.ElementTree as ET

    from colpitts_bringup.transport import RECEIVE_BUFFER_BYTES, run_profile
    from colpitts_graph.dds_profile import PROFILES_ENV as PROFILE_ENV
    from colpitts_graph.dds_profile import PROFILES_FILE

    monkeypatch.delenv(PROFILE_ENV, raising=False)
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    for config in (_driver(), RunConfig(nodes=(MASTER_NODE,), join=True)):
        with run_profile(config, run_dir=tmp_path) as path:
            assert path != str(PROFILES_FILE) and os.environ[PROFILE_ENV] == path
            profile = ET.parse(path).getroot()
            (buffer,) = profile.findall(".//{*}receiveBufferSize")
            assert int(buffer.text) == RECEIVE_BUFFER_BYTES
            assert profile.findall(".//{*}data_writer/{*}times/{*}heartbeatPeriod")  # the graph's own, kept
        assert PROFILE_ENV not in os.environ
    with run_profile(RunConfig(), run_dir=tmp_path) as path:
        assert path == os.environ[PROFILE_ENV] == str(PROFILES_FILE)
    assert PROFILE_ENV not in os.environ
    monkeypatch.setenv(PROFILE_ENV, "/etc/mine.xml")
    with run_profile(_driver(), run_dir=tmp_path) as path:
        assert path == os.environ[PROFILE_ENV] == "/etc/mine.xml"
