"""``report`` and ``info`` on what the recorder saw publish: a foreign publisher makes a bag NOT TRUSTWORTHY, and a
node's conditions come only from its own run_parameters event (bags written in memory, as the recorder would)."""

from __future__ import annotations

import dataclasses

import pytest
from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter import Parameter

from colpitts_analysis.bag import open_bag
from colpitts_analysis.cli import main
from colpitts_analysis.commands import info, report
from colpitts_analysis.simulated_bag import write_trajectory_bag
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.gains import PAPER_GAINS
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate
from colpitts_graph.condition_parameters import condition_parameters
from colpitts_graph.identity import Endpoint, PublisherIdentity, publisher_status
from colpitts_graph.topics import SLAVE_NODE

SCENARIO = Scenario(dt=1e-3, t_final=1.0, enable_at=0.5)
OWN = [
    ("/master/state", "/colpitts_master"),
    ("/slave/state", "/colpitts_slave"),
    ("/controller/u", "/backstepping_controller"),
    ("/clock", "/colpitts_master"),
    ("/run_parameters", "/colpitts_master"),
    ("/run_parameters", "/colpitts_slave"),
    ("/run_parameters", "/backstepping_controller"),
]


@pytest.fixture(scope="module")
def trajectory():
    return simulate(SCENARIO, PAPER_GAINS)


def _statuses(*foreign: tuple[str, str, int]) -> list:
    """The publishers channel as the recorder writes it: the run's own endpoints, then ``foreign`` (topic, node,
    GID byte), each judged by the identity rule."""
    identity = PublisherIdentity({topic: {node for t, node in OWN if t == topic} for topic, _ in OWN})
    endpoints = [Endpoint(topic, node, bytes([i] * 16)) for i, (topic, node) in enumerate(OWN)]
    endpoints += [Endpoint(topic, node, bytes([gid] * 16)) for topic, node, gid in foreign]
    return [publisher_status(e, identity.check(e, now=0.0)) for e in endpoints]


def _forged_slave_event() -> ParameterEvent:
    """A run_parameters event for the slave stating a 5 % mismatch that never ran."""
    mismatch = Conditions(slave_params=with_mismatch(PAPER_PARAMS, (0.05,) * 5))
    forged = dataclasses.replace(SCENARIO, conditions=mismatch)
    values = condition_parameters(forged)[SLAVE_NODE]
    return ParameterEvent(
        node="/colpitts_slave", new_parameters=[Parameter(n, value=v).to_parameter_msg() for n, v in values.items()]
    )


def test_a_foreign_clock_publisher_recorded_is_named_by_info_and_report_which_exits_1(tmp_path, trajectory, capsys):
    bag = tmp_path / "bag"
    write_trajectory_bag(bag, trajectory, publishers=_statuses(("/clock", "/intruder", 99)))
    [reason] = report(open_bag(bag))["not_trustworthy"]
    assert reason.startswith("a foreign publisher on /clock: node /intruder (GID 63.63.")
    assert info(open_bag(bag))["not_trustworthy"] == [reason]
    assert main(["report", str(bag), "--no-figures"]) == 1
    assert f"NOT TRUSTWORTHY: {reason}" in capsys.readouterr().out
    assert main(["info", str(bag)]) == 0  # info states the facts; the verdict (exit 1) is report's
    assert f"NOT TRUSTWORTHY: {reason}" in capsys.readouterr().out


def test_the_run_s_own_publishers_recorded_leave_the_bag_trusted(tmp_path, trajectory):
    bag = tmp_path / "bag"
    write_trajectory_bag(bag, trajectory, publishers=_statuses())
    assert report(open_bag(bag))["not_trustworthy"] is None


@pytest.mark.parametrize("recorded", [True, False], ids=["publishers recorded", "an older bag"])
def test_a_forged_run_parameters_event_gives_no_conditions_and_names_the_forgery(tmp_path, trajectory, recorded):
    bag = tmp_path / "bag"
    publishers = _statuses(("/run_parameters", "/forger", 98)) if recorded else None
    write_trajectory_bag(bag, trajectory, extra_run_parameters=[_forged_slave_event()], publishers=publishers)
    result = report(open_bag(bag))
    assert result["conditions"]["slave_params"] is None  # not the mismatch the forged event states
    assert "2 run_parameters events name /colpitts_slave: its conditions are not taken" in result["not_trustworthy"]
    if recorded:
        assert any(
            r.startswith("a foreign publisher on /run_parameters: node /forger") for r in result["not_trustworthy"]
        )
