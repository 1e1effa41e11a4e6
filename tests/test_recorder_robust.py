"""The recorder never dies of a message's content, always finishes its bag, and stops cleanly on a low disk.

In-process: the recorder node's callback is fed raw bytes directly; the writer is fed bad times; ``os.statvfs`` is
mocked for the bag's disk. Ctrl-C at start-up is a process (it is about the interpreter's start).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock

from colpitts_analysis.bag import open_bag
from colpitts_analysis.commands import export, info
from colpitts_analysis.text import format_export, format_info
from colpitts_bringup.command_line import parse_args
from colpitts_msgs.msg import OscillatorState
from colpitts_recorder import cli, free_space
from colpitts_recorder.bag_writer import BagWriter, BagWriterError
from colpitts_recorder.message_definitions import message_definition
from colpitts_recorder.metadata import read_metadata
from colpitts_recorder.recorder_node import Recorder

INFO = {"source_timestamp": 123, "received_timestamp": 456, "publication_sequence_number": 1}
SHORT = b"\x00\x01\x00\x00"  # a CDR header and nothing else: 4 bytes


def _clock(sec: int, nanosec: int = 0) -> bytes:
    message = Clock()
    message.clock.sec, message.clock.nanosec = sec, nanosec
    return serialize_message(message)


def _state(step: int, sec: int, nanosec: int = 0) -> bytes:
    message = OscillatorState(step=step, t=float(sec), x=1.0)
    message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
    return serialize_message(message)


@pytest.fixture
def recorder(context, tmp_path):
    writer = BagWriter(tmp_path / "bag")
    writer.open()
    node = Recorder(writer)
    yield node, writer
    node.destroy_node()
    writer.close()


def _finish(node: Recorder, writer: BagWriter) -> dict[str, list[tuple[int, bytes]]]:
    """Finish the bag as ``record`` does; the messages per topic as rosbags reads them: (log time, bytes)."""
    node.finish_bag()
    writer.close()
    got: dict[str, list[tuple[int, bytes]]] = {}
    with AnyReader([writer.bag_dir]) as reader:
        for connection, log_time, raw in reader.messages():
            got.setdefault(connection.topic, []).append((log_time, bytes(raw)))
    return got


def test_a_four_byte_message_is_stored_as_it_came_logged_at_the_clock_and_counted(recorder):
    node, writer = recorder
    node._on_message("/clock", _clock(3, 500), INFO)
    node._on_message("/sync_error", SHORT, INFO)  # was: struct.error out of the callback, the recorder died
    node._on_message("/master/state", _state(0, 3, 500), INFO)
    got = _finish(node, writer)
    assert got["/sync_error"] == [(3_000_000_500, SHORT)]  # the bytes as they came, at the latest /clock
    assert got["/master/state"][0][0] == 3_000_000_500
    metadata = read_metadata(writer.bag_dir)
    assert json.loads(metadata.custom_data["unplaced"]) == {"/sync_error": 1}
    data = info(open_bag(writer.bag_dir))
    assert data["recording"]["unplaced"] == {"/sync_error": 1}
    assert "UNPLACED: 1 message(s) on /sync_error without a valid time" in format_info(data)
    exported = export(open_bag(writer.bag_dir), writer.bag_dir.parent / "csv")  # was: exit 2, "does not decode"
    assert exported["undecodable"] == {"/sync_error": 1} and exported["files"]["/master/state"]["rows"] == 1
    assert "/sync_error                 1 message(s) that do not decode" in format_export(exported)


def test_a_clock_with_a_negative_second_or_a_stamp_past_a_second_leaves_the_bag_finished(recorder):
    node, writer = recorder
    node._on_message("/clock", _clock(2), INFO)
    node._on_message("/clock", _clock(-1), INFO)  # a valid Clock; not a valid log time (MCAP: uint64 ns)
    node._on_message("/master/state", _state(0, 5, 2_000_000_000), INFO)  # nanosec of 2 s
    node._on_message("/clock", _clock(4), {**INFO, "source_timestamp": -7})  # a publisher's clock before 1970
    got = _finish(node, writer)
    assert (writer.bag_dir / "metadata.yaml").is_file()
    assert [t for t, _ in got["/clock"]] == [2 * 10**9, 2 * 10**9, 4 * 10**9]  # the bad one at the latest valid
    assert [t for t, _ in got["/master/state"]] == [2 * 10**9]
    with open(writer.path, "rb") as stream:  # the publish time of the last: the reception time instead
        assert [m.publish_time for _, _, m in make_reader(stream).iter_messages()][-1] == INFO["received_timestamp"]
    assert json.loads(read_metadata(writer.bag_dir).custom_data["unplaced"]) == {"/clock": 1, "/master/state": 1}


def test_the_writer_refuses_a_time_mcap_cannot_hold_and_still_finishes(tmp_path):
    with BagWriter(tmp_path / "bag") as writer:
        writer.add_topic("/clock", message_definition("rosgraph_msgs/msg/Clock"), offered_qos_profiles=[])
        writer.write("/clock", _clock(1), log_time_ns=10**9, publish_time_ns=0)
        for bad in (-1, 2**64, 1.5, True):
            with pytest.raises(BagWriterError, match=r"/clock: the log time \(ns\) must"):
                writer.write("/clock", _clock(1), log_time_ns=bad, publish_time_ns=0)
        with pytest.raises(BagWriterError, match=r"/clock: the publish time \(ns\) must"):
            writer.write("/clock", _clock(1), log_time_ns=0, publish_time_ns=-5)
    assert read_metadata(tmp_path / "bag").message_count == 1
    with AnyReader([tmp_path / "bag"]) as reader:
        assert [t for _, t, _ in reader.messages()] == [10**9]


def test_metadata_yaml_is_written_even_if_finishing_the_mcap_fails(tmp_path, monkeypatch):
    writer = BagWriter(tmp_path / "bag")
    writer.open()
    writer.add_topic("/clock", message_definition("rosgraph_msgs/msg/Clock"), offered_qos_profiles=[])
    writer.write("/clock", _clock(1), log_time_ns=10**9, publish_time_ns=0)

    def fail(self):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Writer, "finish", fail)
    with pytest.raises(OSError, match="No space left"):
        writer.close()
    assert read_metadata(tmp_path / "bag").message_count == 1


def _statvfs(free_bytes):
    """A stand-in for os.statvfs reporting ``free_bytes()`` free (a function: the disk fills as it is called)."""

    def statvfs(path):
        return SimpleNamespace(f_bavail=free_bytes() // 4096, f_frsize=4096)

    return statvfs


def test_a_low_disk_stops_the_recording_with_one_line_naming_the_disk(recorder, monkeypatch):
    node, writer = recorder
    monkeypatch.setattr(free_space.os, "statvfs", _statvfs(lambda: 10 * 2**20))
    node._on_message("/clock", _clock(1), INFO)
    node._on_flush()
    assert node.stop_reason is not None
    assert node.stop_reason.startswith(f"the disk of {writer.bag_dir} (mounted on ")
    assert "has 10.0 MiB free, below the recorder's margin of 64.0 MiB (--min-free-space)" in node.stop_reason
    node._on_message("/clock", _clock(2), INFO)  # nothing more is written once stopped
    got = _finish(node, writer)
    assert len(got["/clock"]) == 1
    assert read_metadata(writer.bag_dir).custom_data["stopped_early"] == node.stop_reason
    assert info(open_bag(writer.bag_dir))["incomplete"] == [f"the recorder stopped early: {node.stop_reason}"]


def test_the_recorder_refuses_a_low_disk_before_and_stops_cleanly_during(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(free_space.os, "statvfs", _statvfs(lambda: 2**20))
    assert cli.main([str(tmp_path / "before"), "--min-free-space", str(2 * 2**20)]) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"colpitts_recorder: error: not recording: the disk of {tmp_path / 'before'} (mounted on")
    assert not (tmp_path / "before").exists()
    # Plenty at the start, then the disk fills: the recording stops at the next flush and the bag is finished.
    looks = iter([8 * 2**20] * 2)
    monkeypatch.setattr(free_space.os, "statvfs", _statvfs(lambda: next(looks, 2**20)))
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        status = cli.main([str(tmp_path / "during"), "--min-free-space", str(2 * 2**20), "--flush-period", "0.05"])
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    assert status == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[-1].startswith("colpitts_recorder: error: recording stopped, the bag is finished: the disk of ")
    assert "has 1.0 MiB free" in lines[-1]
    assert "Traceback" not in "".join(lines)
    assert "has 1.0 MiB free" in read_metadata(tmp_path / "during").custom_data["stopped_early"]


def test_the_launcher_refuses_to_record_onto_a_low_disk(tmp_path, monkeypatch):
    monkeypatch.setattr(free_space.os, "statvfs", _statvfs(lambda: 2**20))
    with pytest.raises(ValueError, match=r"^--record: not recording: the disk of .* has 1\.0 MiB free"):
        parse_args(["--record", str(tmp_path / "bag")])


def _wait_for(process: subprocess.Popen, reached) -> None:
    """Until ``reached()``: a stage of the process's start."""
    deadline = time.monotonic() + 60
    while not reached():
        assert process.poll() is None and time.monotonic() < deadline, "the stage was never reached"
        time.sleep(0.002)


def test_ctrl_c_while_the_recorder_imports_is_one_line_not_a_traceback(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "colpitts_recorder", str(tmp_path / "bag")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # numpy is loaded while rclpy is imported: before the recorder's own handling (SIGINT in test_recorder_record).
        maps = Path(f"/proc/{process.pid}/maps")
        _wait_for(process, lambda: "numpy" in maps.read_text())
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err  # was: a KeyboardInterrupt traceback
    assert process.returncode == 130 and err.strip().splitlines() == ["colpitts_recorder: interrupted"]
