"""The launcher's conventions, in this process: ``--json`` always one object, a ROS_DOMAIN_ID Fast DDS cannot use,
a namespace rcl refuses, unwritable outputs, and the run's temporary directory (full disk, left-overs of a
SIGKILLed launcher). Each is refused before any process starts."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from colpitts_bringup import launcher, run_dir
from colpitts_bringup.config import RunConfig
from colpitts_bringup.run_dir import RUN_DIR_PREFIX, RunDirectoryError, remove_stale_run_dirs, run_directory
from colpitts_core import cli_support, scratch

UNWRITABLE = "/sys"  # a directory that exists and takes no new file, even for root


def _launch(argv: list[str], capsys) -> tuple[int, str, str]:
    status = cli_support.run_main(launcher.main, argv, prog=launcher.PROG)
    out, err = capsys.readouterr()
    return status, out, err


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("colpitts_bringup: error: "), err
    return lines[0]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--rate", "0"], "--rate must lie in"),
        (["--bogus"], "unrecognized arguments"),
        (["--namespace", "a__b"], "--namespace: 'a__b' is not a ROS namespace: '__' is reserved"),
        (["--namespace", "/run/__x"], "is not a ROS namespace"),
        (["--save-states", f"{UNWRITABLE}/states.npz"], f"--save-states: cannot write {UNWRITABLE}/states.npz"),
        (["--record", f"{UNWRITABLE}/bag"], f"--record: cannot write {UNWRITABLE}/bag: Permission denied"),
        (["--law", "frob"], "argument --law: invalid choice: 'frob'"),
        (["--law", "adaptive", "--adaptation-gain", "-1"], "adaptation gain must be a finite number >= 0, got '-1'"),
        (["--law", "adaptive", "--adaptation-gain", "nan"], "adaptation gain must be a finite number >= 0, got 'nan'"),
        (["--law", "adaptive", "--adaptation-gain", "inf"], "adaptation gain must be a finite number >= 0, got 'inf'"),
        (["--law", "adaptive", "--adaptation-gain", "abc"], "adaptation gain must be a finite number >= 0, got 'abc'"),
        (["--adaptation-gain", "2"], "--adaptation-gain: the paper's law adapts nothing; use it with --law adaptive"),
    ],
)
def test_a_bad_option_is_one_line_exit_2_and_with_json_one_object_saying_so(argv, message, capsys):
    status, out, err = _launch(argv, capsys)
    assert status == 2 and message in _one_line(err) and out == ""
    status, out, err = _launch([*argv, "--json"], capsys)
    assert status == 2 and message in _one_line(err)
    assert message in json.loads(out)["error"] and len(out.splitlines()) == 1


@pytest.mark.parametrize("domain", ["233", "1000", "abc", "-1"])
def test_a_domain_fast_dds_cannot_use_is_one_line_before_any_process(domain, monkeypatch, capsys):
    monkeypatch.setenv("ROS_DOMAIN_ID", domain)
    status, out, err = _launch(["--duration", "1", "--enable-at", "0"], capsys)
    assert status == 2 and out == ""
    assert _one_line(err) == f"colpitts_bringup: error: ROS_DOMAIN_ID={domain!r}: Fast DDS takes an integer 0..232"


@pytest.mark.parametrize("domain", ["", "0", "232"])
def test_the_domains_fast_dds_can_use_pass(domain):
    cli_support.check_ros_domain_id({"ROS_DOMAIN_ID": domain})


def test_a_bad_namespace_is_refused_by_the_config_too():
    with pytest.raises(ValueError, match="'__' is reserved"):
        RunConfig(namespace="/a__b")


def test_check_writable_takes_new_and_existing_files_and_directories_and_leaves_nothing(tmp_path):
    cli_support.check_writable(tmp_path / "new.npz", what="--out")
    cli_support.check_writable(tmp_path / "a" / "b" / "new.json", what="--out")  # made on the way
    (tmp_path / "old.json").write_text("kept")
    cli_support.check_writable(tmp_path / "old.json", what="--out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.json"] and (tmp_path / "old.json").read_text() == "kept"
    with pytest.raises(ValueError, match=f"^--out: cannot write {UNWRITABLE}/x/y.json: Permission denied$"):
        cli_support.check_writable(f"{UNWRITABLE}/x/y.json", what="--out")


def _dead_pid() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def test_the_directories_of_dead_launchers_are_removed_at_the_next_start(tmp_path):
    dead = tmp_path / f"{RUN_DIR_PREFIX}{_dead_pid()}_abc"
    live = tmp_path / f"{RUN_DIR_PREFIX}{os.getpid()}_def"
    unknown = tmp_path / f"{RUN_DIR_PREFIX}xyz"  # not named by a launcher PID: not ours to judge
    for path in (dead, live, unknown):
        path.mkdir()
        (path / "colpitts_master.bin").write_bytes(b"log")
    with run_directory(n_steps=10, parent=tmp_path) as path:
        assert path.name.startswith(f"{RUN_DIR_PREFIX}{os.getpid()}_") and path.is_dir()
        assert not dead.exists() and live.exists() and unknown.exists()
    assert not path.exists()
    assert remove_stale_run_dirs(tmp_path) == []


def test_a_run_directory_on_a_full_disk_is_one_line_naming_it_and_its_free_space(tmp_path, monkeypatch):
    monkeypatch.setattr(scratch, "free_bytes", lambda path: 4096)
    with pytest.raises(RunDirectoryError) as refused, run_directory(n_steps=70_000, parent=tmp_path):
        pass
    message = f"{tmp_path}: too little space (4.0 KiB free on its disk): the run's logs need "
    assert str(refused.value).startswith(message) and str(refused.value).endswith(" KiB")
    assert not list(tmp_path.iterdir())


def test_no_space_while_the_directory_is_used_is_one_line_naming_it(tmp_path):
    full = pytest.raises(RunDirectoryError, match=r": No space left on device \(.* KiB free on its disk\)$")
    with full, run_directory(n_steps=10, parent=tmp_path) as path:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert not path.exists()


def test_the_launcher_on_a_full_temporary_disk_is_exit_1_in_one_line_and_json(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(scratch.tempfile, "tempdir", None)  # gettempdir() reads TMPDIR again
    monkeypatch.setattr(scratch, "free_bytes", lambda path: 4096)
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        status, out, err = _launch(["--duration", "1", "--enable-at", "0", "--json"], capsys)
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    assert status == 1
    assert _one_line(err).startswith(
        f"colpitts_bringup: error: {tmp_path}: too little space (4.0 KiB free on its disk)"
    )
    assert json.loads(out)["error"].startswith(f"{tmp_path}: too little space")
    assert not list(Path(tmp_path).iterdir())


def test_a_node_that_died_on_a_full_log_disk_is_said_to_have(tmp_path, monkeypatch):
    assert run_dir.full_disk_note(tmp_path) == ""  # this disk has room
    monkeypatch.setattr(run_dir, "free_bytes", lambda path: 0)
    monkeypatch.setattr(scratch, "free_bytes", lambda path: 0)
    note = run_dir.full_disk_note(tmp_path)
    assert note == f"; the run's logs are on a full disk: {tmp_path}: too little space (0.0 KiB free on its disk)"


def test_param_load_reads_a_params_file_within_the_limit(tmp_path, capsys):
    from colpitts_bringup import param

    big = tmp_path / "big.yaml"
    big.write_text("#" * (2 << 20))
    assert cli_support.run_main(param.main, ["load", "x", str(big)], prog=param.PROG) == 2
    assert capsys.readouterr().err == f"{param.PROG}: error: {big} is larger than 1024 KiB: not a --params-file\n"
