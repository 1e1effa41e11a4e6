"""A ring node's publish log on its own host (in this process): a directory of its own, and the master's steps timed
on its own clock."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import rclpy
import yaml

from colpitts_bringup.config import RunConfig
from colpitts_bringup.node_arguments import write_parameter_files
from colpitts_core import scratch
from colpitts_graph.cdr import OSCILLATOR_STATE
from colpitts_graph.publish_log import MASTER_RECORD, RecordReader, SegmentSource
from colpitts_master import master_node
from colpitts_master.master_node import MasterNode

pytestmark = pytest.mark.ros


def test_a_node_started_elsewhere_from_the_launchers_params_file_keeps_its_log_in_its_own_directory(tmp_path):
    launcher_dir = tmp_path / "launcher_host"
    launcher_dir.mkdir()
    (params,) = write_parameter_files(RunConfig(duration=1.0, enable_at=0.5, rate_hz=100.0), log_dir=launcher_dir)
    elsewhere = tmp_path / "params.yaml"  # the file as copied to another host, where the launcher's dir is not
    shutil.copy(params, elsewhere)
    shutil.rmtree(launcher_dir)
    assert "publish_log" not in yaml.safe_load(elsewhere.read_text())["/colpitts_master"]["ros__parameters"]
    rclpy.init(args=["--ros-args", "--params-file", str(elsewhere)])
    try:
        node = MasterNode()
        own = node._log.directory
        assert own is not None and own.is_dir() and not own.is_relative_to(tmp_path)
        node.destroy_node()
        assert not own.exists()  # cleaned up with the node
    finally:
        rclpy.shutdown()


def test_a_publish_log_path_that_is_not_on_this_host_is_refused_in_one_line(tmp_path):
    rclpy.init(args=["--ros-args", "-p", f"publish_log:={tmp_path / 'gone' / 'master.bin'}"])
    try:
        with pytest.raises(ValueError, match=r"^publish_log = '.*/gone/master.bin': its directory does not exist"):
            MasterNode()
    finally:
        rclpy.shutdown()


class _Clock:
    """The master's ``time`` module with a perf_counter the test sets."""

    now = 0.0

    @classmethod
    def perf_counter(cls) -> float:
        return cls.now


def test_the_master_times_each_step_by_the_arrival_of_the_next_slave_state_on_its_own_clock(monkeypatch):
    """Step k: released when M_k is published, finished when S_{k+1} arrives at the master, both on the master's
    clock; under a transport delay S_{k+1} may come before M_k is published (a negative latency, still paired)."""
    monkeypatch.setattr(master_node, "time", _Clock)
    rclpy.init(args=["--ros-args", "-p", "steps:=3", "-p", "rate_hz:=100.0", "-p", "lead:=0", "-p", "window:=4"])
    try:
        node = MasterNode()
        encode = OSCILLATOR_STATE.encoder("slave")

        def slave_state(k: int, at: float) -> None:
            _Clock.now = at
            node.on_slave_state(encode(0, 0, k, k * 0.01, 0.0, 0.0, 0.0))

        _Clock.now = 0.0
        node._t0 = 0.0
        node._publish_due()  # M_0 at 0
        slave_state(0, 0.001)
        slave_state(1, 0.004)  # finishes step 0
        slave_state(2, 0.008)  # finishes step 1, before M_1 is due
        _Clock.now = 0.0101
        node.on_deadline()  # M_1
        slave_state(3, 0.012)  # finishes step 2, before M_2
        _Clock.now = 0.0301
        node.on_deadline()  # M_2 and M_3 (the last: no S follows it)
        node._log.flush()
        source = SegmentSource(node._log.directory / "publish_log.bin")
        records = RecordReader(source, MASTER_RECORD).read()
        node.destroy_node()
    finally:
        rclpy.shutdown()
    assert records["step"].tolist() == [0, 1, 2, 3]
    assert records["published"].tolist() == [0.0, 0.0101, 0.0301, 0.0301]
    assert records["deadline"].tolist() == pytest.approx([0.01, 0.02, 0.03, 0.04], abs=1e-15)
    assert records["finished"][:3].tolist() == [0.004, 0.008, 0.012] and np.isnan(records["finished"][3])


def test_a_node_whose_log_does_not_fit_on_its_hosts_disk_exits_1_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(scratch.tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(scratch, "free_bytes", lambda path: 4096)
    assert master_node.main(["--ros-args", "-p", "rate_hz:=100.0"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.endswith(
        f": error: {tmp_path}: too little space (4.0 KiB free on its disk): "
        "colpitts_master's publish log needs 7288 KiB"
    )
    assert not list(tmp_path.iterdir())
