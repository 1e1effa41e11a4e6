"""Bad input to the analysis command: one line on stderr, exit status 2, never a traceback; damaged bags readable."""

from __future__ import annotations

import io
import json
import shutil
from collections import Counter
from contextlib import redirect_stderr, redirect_stdout
from types import SimpleNamespace

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from colpitts_analysis.cli import main
from colpitts_recorder.bag_writer import BagWriter
from colpitts_recorder.message_definitions import MessageDefinition, message_definition


@pytest.fixture(scope="module")
def good(simulated_bag):
    return simulated_bag(t_final=1.0, enable_at=0.2, chunk_size=4096)


def _cli(*args):
    """``python -m colpitts_analysis ARGS`` in this process: (returncode, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main([str(arg) for arg in args])
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


def _one_line_error(result, *fragments):
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for fragment in fragments:
        assert fragment in lines[0]


def _copy(good, tmp_path, name="bag"):
    target = tmp_path / name
    shutil.copytree(good, target)
    (target / "run_0.mcap").rename(target / f"{name}_0.mcap")
    text = (target / "metadata.yaml").read_text().replace("run_0.mcap", f"{name}_0.mcap")
    (target / "metadata.yaml").write_text(text)
    return target


def test_missing_file_and_empty_directory(tmp_path):
    _one_line_error(_cli("info", tmp_path / "nope"), "no such bag")
    (tmp_path / "plain.txt").write_text("x")
    _one_line_error(_cli("report", tmp_path / "plain.txt"), "not a bag directory")
    (tmp_path / "empty").mkdir()
    _one_line_error(_cli("info", tmp_path / "empty"), "empty directory")


def test_not_a_bag_directory(tmp_path):
    (tmp_path / "notes.md").write_text("hello")
    _one_line_error(_cli("export", tmp_path), "no metadata.yaml")


def test_missing_metadata_points_to_recover(good, tmp_path):
    bag = _copy(good, tmp_path)
    (bag / "metadata.yaml").unlink()
    _one_line_error(_cli("report", bag), "recover")


@pytest.mark.parametrize(
    "text, fragment",
    [
        (": : [", "not valid YAML"),
        ("rosbag2_bagfile_information: {version: 9}", "storage_identifier"),
        ("just a string", "rosbag2_bagfile_information"),
    ],
)
def test_broken_metadata(good, tmp_path, text, fragment):
    bag = _copy(good, tmp_path)
    (bag / "metadata.yaml").write_text(text)
    _one_line_error(_cli("info", bag), fragment)


def test_inconsistent_metadata(good, tmp_path):
    bag = _copy(good, tmp_path)
    document = yaml.safe_load((bag / "metadata.yaml").read_text())
    document["rosbag2_bagfile_information"]["topics_with_message_count"][1]["message_count"] += 5
    (bag / "metadata.yaml").write_text(yaml.safe_dump(document))
    _one_line_error(_cli("info", bag), "inconsistent metadata.yaml", "/master/state")


def test_metadata_naming_a_missing_file(good, tmp_path):
    bag = _copy(good, tmp_path)
    (bag / "bag_0.mcap").unlink()
    _one_line_error(_cli("report", bag), "does not exist")


def test_not_an_mcap(good, tmp_path):
    bag = _copy(good, tmp_path)
    (bag / "bag_0.mcap").write_bytes(b"PK\x03\x04 surely not mcap")
    _one_line_error(_cli("report", bag), "not an MCAP file")


def test_truncated_mcap_is_reported_on_its_readable_part(good, tmp_path):
    bag = _copy(good, tmp_path)
    data = (bag / "bag_0.mcap").read_bytes()
    (bag / "bag_0.mcap").write_bytes(data[: len(data) // 2])
    result = _cli("report", bag, "--no-figures", "--json")
    assert result.returncode == 1, result.stderr  # numbers of a part of the run: a negative verdict
    warning, verdict = result.stderr.strip().splitlines()
    assert "warning" in warning and "damaged" in warning
    assert verdict.startswith("colpitts_analysis: error: incomplete: the bag holds steps 0..")
    assert "| damaged: bag_0.mcap is damaged" in verdict
    report = json.loads(result.stdout)
    assert report["damaged"]
    assert 100 < report["steps"] < 1000  # a part of the 1000 steps
    assert report["tss_after_enable"] > 0
    text = _cli("info", bag)
    assert text.returncode == 0 and "DAMAGED" in text.stdout and "INCOMPLETE" in text.stdout


def test_unknown_message_type(tmp_path):
    with BagWriter(tmp_path / "odd") as writer:
        writer.add_topic("/master/state", message_definition("std_msgs/msg/String"), offered_qos_profiles=[])
        writer.add_topic("/slave/state", MessageDefinition("acme_msgs/msg/Thing", "", "", ""), offered_qos_profiles=[])
        writer.write("/master/state", serialize_message(String(data="x")), log_time_ns=0, publish_time_ns=0)
        writer.write("/slave/state", b"\x00\x01\x00\x00", log_time_ns=0, publish_time_ns=0)
    _one_line_error(_cli("report", tmp_path / "odd"), "/master/state", "expected colpitts_msgs/msg/OscillatorState")
    _one_line_error(_cli("export", tmp_path / "odd", "--out", tmp_path / "csv"), "unknown message type")
    _one_line_error(_cli("play", tmp_path / "odd", "--topics", "/slave/state"), "cannot play", "acme_msgs")


def test_bad_options(good):
    _one_line_error(_cli("report", good, "--threshold", "-1"), "threshold")
    _one_line_error(_cli("report", good, "--threshold", "nan"), "finite")
    _one_line_error(_cli("frobnicate", good), "invalid choice")
    _one_line_error(_cli("play", good, "--rate", "0"), "rate")
    _one_line_error(_cli("play", good, "--topics", "/nope"), "no topic /nope")


def _flip_a_bit_in_a_chunk(good, tmp_path, which=5):
    """A copy of the bag with one bit flipped in the middle of its chunk number ``which``; that chunk's index."""
    bag = _copy(good, tmp_path)
    path = bag / "bag_0.mcap"
    with open(path, "rb") as stream:
        chunk = sorted(make_reader(stream).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)[which]
    data = bytearray(path.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0x10
    path.write_bytes(bytes(data))
    return bag, chunk


@pytest.mark.parametrize(
    "verb, options",
    [("info", []), ("report", ["--no-figures"]), ("export", ["--out", "csv"]), ("play", ["--topics", "/slave/state"])],
)
def test_a_bit_flipped_chunk_is_one_line_naming_the_file_and_the_chunk(good, tmp_path, verb, options):
    bag, chunk = _flip_a_bit_in_a_chunk(good, tmp_path)
    result = _cli(verb, bag, *(tmp_path / o if o == "csv" else o for o in options))
    _one_line_error(
        result, f"{bag / 'bag_0.mcap'}: corrupt: chunk at offset {chunk.chunk_start_offset}", f"recover {bag}"
    )
    assert not (tmp_path / "csv").exists()  # export found it before writing anything


def test_recover_skips_a_corrupt_chunk_and_says_what_it_lost_and_report_does_too(good, tmp_path):
    bag, chunk = _flip_a_bit_in_a_chunk(good, tmp_path)
    with open(good / "run_0.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
        stream.seek(chunk.chunk_start_offset)
        records = breakup_chunk(next(iter(StreamReader(stream, skip_magic=True, emit_chunks=True).records)))
    lost = Counter(summary.channels[r.channel_id].topic for r in records if isinstance(r, Message))
    result = _cli("recover", bag, "--out", tmp_path / "saved", "--json")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    [line] = result.stderr.strip().splitlines()
    assert f"lost: the chunk at offset {chunk.chunk_start_offset} of bag_0.mcap" in line
    data = json.loads(result.stdout)
    [lost_chunk] = data["lost_chunks"]
    assert lost_chunk["messages"] == dict(lost) and data["problems"] == []
    assert data["total"] == summary.statistics.message_count - sum(lost.values())  # every other chunk is kept
    recovered = json.loads(
        yaml.safe_load((tmp_path / "saved" / "metadata.yaml").read_text())["rosbag2_bagfile_information"][
            "custom_data"
        ]["recovered"]
    )
    assert recovered["lost_chunks"] == data["lost_chunks"]
    report = _cli("report", tmp_path / "saved", "--no-figures")
    assert report.returncode == 1
    assert f"RECOVERED, LOST: the chunk at offset {chunk.chunk_start_offset} of bag_0.mcap" in report.stdout
    assert "INCOMPLETE: the bag holds steps 0.." in report.stdout
    assert "recovered with losses" in report.stderr.strip().splitlines()[-1]
