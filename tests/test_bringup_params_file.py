"""The user's ``--params`` file, in this process: what it may set (the gains), what it may not (what the launcher
owns, in any spelling of a node or wildcard), duplicate keys, and files that are not params files at all."""

from __future__ import annotations

from pathlib import Path

import pytest

from colpitts_bringup.config import RunConfig
from colpitts_bringup.node_arguments import node_parameters
from colpitts_bringup.params_file import (
    LAUNCHER_OPTIONS,
    PARAMS_FILE_MAX_BYTES,
    params_in_namespace,
    wildcard_matches,
)
from colpitts_core.conditions import Conditions
from colpitts_core.model import PAPER_PARAMS


def _file(tmp_path: Path, text: str) -> str:
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return str(path)


def _section(node: str, **parameters: object) -> str:
    return f"'{node}':\n  ros__parameters:\n" + "".join(f"    {name}: {value}\n" for name, value in parameters.items())


def _refusal(path: str, *, namespace: str = "/") -> str:
    with pytest.raises(ValueError) as refused:
        RunConfig(params_file=path, namespace=namespace)
    message = str(refused.value)
    assert "\n" not in message and message.startswith("--params: ")
    return message


@pytest.mark.parametrize(
    ("node", "parameter", "value", "option"),
    [
        ("colpitts_master", "rate_hz", "500.0", "use --rate"),
        ("/**", "rate_hz", "100.0", "use --rate"),
        ("**", "rate_hz", "100.0", "use --rate"),
        ("colpitts_slave", "rate_hz", "500.0", "use --rate"),
        ("/colpitts_master", "initial_state", "[1.0, 2.0, 3.0]", "use --master-x0 / --slave-x0"),
        ("/colpitts_slave", "initial_state", "[1.0, 2.0, 3.0]", "use --master-x0 / --slave-x0"),
        ("backstepping_controller", "enable_step", "0", "use --enable-at"),
        ("colpitts_master", "steps", "10", "use --duration"),
        ("colpitts_master", "window", "4", "use --window"),
        ("colpitts_master", "lead", "1", "use --lead"),
        ("colpitts_master", "rtf", "0.0", "use --rtf"),
        ("/*", "min_subscribers", "0", "set by the launcher"),
        ("/**/colpitts_slave", "publish_log", "/tmp/x.bin", "set by the launcher"),
        ("backstepping_controller", "sync_error_min_subscribers", "0", "set by the launcher"),
        ("backstepping_controller", "delay_steps", "2", "use --delay-steps"),
        ("colpitts_slave", "c", "20.0", "use --slave-params or --mismatch"),
        ("backstepping_controller", "law", "adaptive", "use --law"),
        ("/**", "adaptation_gain", "2.0", "use --adaptation-gain"),
        ("backstepping_controller", "estimates_min_subscribers", "0", "set by the launcher"),
    ],
)
def test_what_the_launcher_owns_is_refused_in_one_line_naming_the_option(tmp_path, node, parameter, value, option):
    message = _refusal(_file(tmp_path, _section(node, **{parameter: value})))
    assert f"{parameter} of {node} ({option})" in message


@pytest.mark.parametrize("key", ["colpitts_master", "/colpitts_master", "/run_a/colpitts_master", "/run_a/*", "/*/*"])
def test_every_spelling_of_a_node_in_a_namespace_is_checked(tmp_path, key):
    message = _refusal(_file(tmp_path, _section(key, rate_hz="500.0")), namespace="/run_a")
    assert f"rate_hz of {key} (use --rate)" in message


def test_the_gains_and_rclpys_own_parameters_may_be_set_in_any_spelling(tmp_path):
    text = _section("backstepping_controller", k1="1.0e-4", k3="2.2") + _section("/**", use_sim_time="false")
    RunConfig(params_file=_file(tmp_path, text))
    RunConfig(params_file=_file(tmp_path, _section("/run_a/*", use_sim_time="false")), namespace="/run_a")


def test_a_wildcard_that_matches_no_node_of_the_graph_is_refused(tmp_path):
    assert "names node '/other/*', which is not in the graph" in _refusal(_file(tmp_path, _section("/other/*", k3=2.0)))


def test_wildcards_match_as_rcl_matches_them():
    assert wildcard_matches("/**", "/colpitts_master") and wildcard_matches("/**", "/a/b/colpitts_master")
    assert wildcard_matches("**", "/colpitts_master")
    assert wildcard_matches("/*", "/colpitts_master") and not wildcard_matches("/*", "/a/colpitts_master")
    assert wildcard_matches("/a/*", "/a/colpitts_master") and not wildcard_matches("/b/*", "/a/colpitts_master")
    assert wildcard_matches("/**/colpitts_slave", "/a/colpitts_slave")
    assert not wildcard_matches("/**/colpitts_slave", "/a/colpitts_master")
    assert params_in_namespace({"*": {}, "colpitts_slave": {}}, "/a") == {"/*": {}, "/a/colpitts_slave": {}}


def test_every_parameter_the_launcher_writes_is_one_it_owns(tmp_path):
    # A parameter the launcher starts to set must be refused in --params too (it would override the launcher's).
    config = RunConfig(
        master_x0=(1.0, 2.0, 3.0),
        slave_x0=(0.0, 0.0, 0.0),
        conditions=Conditions(delay_steps=1, noise_std=0.1, slave_params=PAPER_PARAMS),
        record_dir=str(tmp_path / "bag"),
    )
    written = {name for section in node_parameters(config).values() for name in section["ros__parameters"]}
    assert written <= set(LAUNCHER_OPTIONS)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (_section("backstepping_controller", k3="2.0", k1="0.0").replace("k1", "k3"), "key 'k3' twice in one mapping"),
        (_section("colpitts_master", use_sim_time="false") * 2, "key 'colpitts_master' twice in one mapping"),
        (
            _section("colpitts_master", use_sim_time="false") + _section("/colpitts_master", use_sim_time="true"),
            "gives node /colpitts_master twice, as 'colpitts_master' and '/colpitts_master'",
        ),
        (_section("/**", use_sim_time="false") + _section("**", use_sim_time="true"), "gives node /** twice"),
    ],
)
def test_a_node_or_a_parameter_given_twice_is_refused(tmp_path, text, message):
    assert message in _refusal(_file(tmp_path, text))


def test_a_params_file_is_read_within_a_limit_and_must_be_a_regular_file(tmp_path):
    assert _refusal("/dev/zero") == "--params: /dev/zero is not a regular file"
    big = tmp_path / "big.yaml"
    big.write_text("#" * PARAMS_FILE_MAX_BYTES + "\n")
    assert _refusal(str(big)) == f"--params: {big} is larger than 1024 KiB: not a --params-file"
    assert _refusal(str(tmp_path)) == f"--params: {tmp_path} is not a regular file"
