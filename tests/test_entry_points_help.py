"""Every executable honours ``--help``: the console scripts of every package (setup.py) and the ``python -m``
entry points print a usage and exit 0 without starting anything (no rclpy context, no tuning, no node)."""

from __future__ import annotations

import importlib
import re
import signal
import sys
from pathlib import Path

import pytest

from colpitts_core.cli_support import run_main

SOURCES = Path(__file__).parents[1] / "ros2_ws/src"


def _console_scripts() -> list[str]:
    scripts = []
    for setup in sorted(SOURCES.glob("*/setup.py")):
        scripts += re.findall(r'"\w+ = ([\w.]+:\w+)"', setup.read_text())
    return scripts


# What each package's ``python -m`` runs (its __main__.py), besides the console scripts.
MODULE_MAINS = [
    "colpitts_bringup.launcher:entry_point",
    "colpitts_bringup.param:main",
    "colpitts_analysis.cli:main",
    "colpitts_recorder.cli:main",
    "sso_tuner.cli:main",
]


def test_the_console_scripts_are_the_ones_listed():
    assert len(_console_scripts()) == 8  # a new one is then tested below without a change here


@pytest.mark.parametrize("target", sorted({*_console_scripts(), *MODULE_MAINS}))
@pytest.mark.parametrize("option", ["--help", "-h"])
def test_help_prints_a_usage_and_exits_0_starting_nothing(target, option, monkeypatch, capsys):
    import rclpy

    module, _, function = target.partition(":")
    main = getattr(importlib.import_module(module), function)
    monkeypatch.setattr(sys, "argv", [module.rpartition(".")[2], option])

    def hung(signum, frame):
        raise AssertionError(f"{target} {option} did not return: it started its work")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(60)
    try:
        try:
            status = main()
        except SystemExit as done:  # argparse's --help
            status = done.code
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    out = capsys.readouterr().out
    assert status == 0 and out.startswith("usage: ")
    assert not rclpy.ok()


@pytest.mark.parametrize(
    ("target", "argv"),
    [
        ("colpitts_bringup.param:main", ["get", "backstepping_controller", "k3"]),
        ("colpitts_recorder.cli:main", ["BAG_DIR"]),
        ("colpitts_analysis.cli:main", ["play", "BAG_DIR"]),
        ("sso_tuner.cli:main", ["tune", "--push", "--iterations", "1", "--population", "2"]),
        ("colpitts_master.master_node:main", None),
        ("sso_tuner.tuner_node:main", None),
    ],
)
def test_a_domain_fast_dds_cannot_use_is_one_line_before_ros(target, argv, monkeypatch, capsys, tmp_path):
    import rclpy

    monkeypatch.setenv("ROS_DOMAIN_ID", "233")
    monkeypatch.setattr(sys, "argv", [target, *(argv or [])])
    module, _, function = target.partition(":")
    main = getattr(importlib.import_module(module), function)
    args = None if argv is None else [str(tmp_path / a) if a == "BAG_DIR" else a for a in argv]
    assert run_main(main, args, prog=module) == 2  # param's main raises, as its __main__ wraps it so
    err = capsys.readouterr().err
    assert err.endswith("error: ROS_DOMAIN_ID='233': Fast DDS takes an integer 0..232\n") and len(err.splitlines()) == 1
    assert not rclpy.ok() and not (tmp_path / "BAG_DIR").exists()
