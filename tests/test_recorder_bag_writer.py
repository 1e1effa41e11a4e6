"""The bag writer: rosbag2 layout, metadata v9, MCAP schemas/channels, read back by rosbags and by mcap-ros2."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from colpitts_graph.topics import RING_QOS
from colpitts_msgs.msg import OscillatorState
from colpitts_recorder.bag_writer import BagWriter, BagWriterError, WriterOptions
from colpitts_recorder.message_definitions import (
    DELIMITER,
    DefinitionNotFoundError,
    dependencies,
    full_text,
    message_definition,
)
from colpitts_recorder.metadata import MetadataError, qos_dict, read_metadata

STATE = "colpitts_msgs/msg/OscillatorState"


def _write(bag: Path, n: int, **options: object) -> None:
    with BagWriter(bag, WriterOptions(**options)) as writer:
        writer.add_topic("/master/state", message_definition(STATE), offered_qos_profiles=[qos_dict(RING_QOS)])
        writer.add_topic("/slave/state", message_definition(STATE), offered_qos_profiles=[qos_dict(RING_QOS)])
        writer.add_topic("/unused", message_definition(STATE), offered_qos_profiles=[])
        for k in range(n):
            for topic, x in (("/master/state", float(k)), ("/slave/state", -float(k))):
                msg = OscillatorState(step=k, t=k * 1e-3, x=x, y=0.5, z=2.0)
                writer.write(topic, serialize_message(msg), log_time_ns=10**9 + k * 10**6, publish_time_ns=k)


def test_full_text_appends_each_dependency_once_depth_first():
    text = full_text(STATE)
    blocks = text.split("\n" + DELIMITER)
    assert [b.splitlines()[0] for b in blocks[1:]] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    share = Path(get_package_share_directory("colpitts_msgs"))
    assert blocks[0] == (share / "msg" / "OscillatorState.msg").read_text()  # the type's own .msg comes first
    assert text.count("MSG: builtin_interfaces/Time") == 1


def test_dependencies_skip_primitives_and_comments_and_qualify_local_names():
    text = "# std_msgs/Header not a field\nstring name\nParameterValue value\nbuiltin_interfaces/Time[] stamps\n"
    assert dependencies(text, "rcl_interfaces") == ["builtin_interfaces/Time", "rcl_interfaces/ParameterValue"]


def test_unknown_types_are_reported():
    with pytest.raises(DefinitionNotFoundError, match="no_such_pkg"):
        message_definition("no_such_pkg/msg/Nothing")
    with pytest.raises(DefinitionNotFoundError):
        message_definition("not a type")


def test_metadata_yaml_is_rosbag2_v9(tmp_path):
    bag = tmp_path / "run"
    _write(bag, 50)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["ros_distro"] == "jazzy"
    assert info["message_count"] == 100
    assert info["starting_time"] == {"nanoseconds_since_epoch": 10**9}
    assert info["duration"] == {"nanoseconds": 49 * 10**6}
    assert info["files"] == [
        {
            "path": "run_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": 10**9},
            "duration": {"nanoseconds": 49 * 10**6},
            "message_count": 100,
        }
    ]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == {"/master/state": 50, "/slave/state": 50, "/unused": 0}
    meta = info["topics_with_message_count"][0]["topic_metadata"]
    assert meta["serialization_format"] == "cdr"
    assert meta["type_description_hash"].startswith("RIHS01_")
    qos = meta["offered_qos_profiles"]
    assert qos[0]["history"] == "keep_last" and qos[0]["depth"] == RING_QOS.depth
    assert qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile"
    assert qos[0]["deadline"] == {"sec": 0, "nsec": 0}
    assert read_metadata(bag).topics[1].message_count == 50


def test_mcap_has_ros2_profile_schemas_and_channel_metadata(tmp_path):
    bag = tmp_path / "run"
    _write(bag, 20, compression="lz4")
    with open(bag / "run_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        header, summary = reader.get_header(), reader.get_summary()
        metadata = list(reader.iter_metadata())
    assert header.profile == "ros2"
    assert "colpitts_recorder" in header.library
    (schema,) = summary.schemas.values()  # one schema per type
    assert (schema.name, schema.encoding) == (STATE, "ros2msg")
    assert schema.data.decode() == full_text(STATE)
    channel = next(c for c in summary.channels.values() if c.topic == "/master/state")
    assert channel.message_encoding == "cdr"
    assert yaml.safe_load(channel.metadata["offered_qos_profiles"]) == [qos_dict(RING_QOS)]
    assert channel.metadata["topic_type_hash"] == message_definition(STATE).type_hash
    assert summary.statistics.message_count == 40
    assert summary.statistics.channel_message_counts[channel.id] == 20
    assert all(chunk.compression == "lz4" for chunk in summary.chunk_indexes)
    (record,) = metadata
    assert record.name == "rosbag2"
    assert yaml.safe_load(record.metadata["serialized_metadata"])["message_count"] == 40


def test_both_readers_read_back_the_messages(tmp_path):
    bag = tmp_path / "run"
    _write(bag, 3000, chunk_size=4096)
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        master = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages() if c.topic == "/master/state"]
        assert reader.duration == 2999 * 10**6 + 1
    assert counts == {"/master/state": 3000, "/slave/state": 3000, "/unused": 0}
    assert [m.step for m in master] == list(range(3000))
    assert master[1234].x == 1234.0 and master[1234].header.stamp.sec == 0
    decoded = [m for m in read_ros2_messages(str(bag / "run_0.mcap")) if m.channel.topic == "/slave/state"]
    assert [m.ros_msg.x for m in decoded[:3]] == [0.0, -1.0, -2.0]
    assert decoded[-1].log_time_ns == 10**9 + 2999 * 10**6
    assert decoded[-1].publish_time_ns == 2999


def test_small_chunks_are_sealed_as_they_fill(tmp_path):
    bag = tmp_path / "run"
    _write(bag, 3000, chunk_size=4096)
    with open(bag / "run_0.mcap", "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) > 50
    assert max(c.uncompressed_size for c in chunks) < 2 * 4096


def test_writer_refuses_to_overwrite_and_unknown_topics(tmp_path):
    bag = tmp_path / "run"
    _write(bag, 1)
    with pytest.raises(BagWriterError, match="not overwriting"):
        BagWriter(bag).open()
    with BagWriter(tmp_path / "other") as writer, pytest.raises(BagWriterError, match="unknown topic"):
        writer.write("/nope", b"", log_time_ns=0, publish_time_ns=0)


def test_writer_options_are_validated():
    with pytest.raises(ValueError, match="compression"):
        WriterOptions(compression="gzip")
    with pytest.raises(ValueError, match=re.escape("chunk_size (bytes) must be >= 1024, got 10")):
        WriterOptions(chunk_size=10)
    with pytest.raises(ValueError, match=re.escape("chunk_size (bytes) must be an integer, got True")):
        WriterOptions(chunk_size=True)
    assert type(WriterOptions(chunk_size=np.int64(4096)).chunk_size) is int


def test_read_metadata_rejects_bad_files(tmp_path):
    with pytest.raises(MetadataError, match=r"no metadata\.yaml"):
        read_metadata(tmp_path)
    (tmp_path / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: 9\n")
    with pytest.raises(MetadataError, match="storage_identifier"):
        read_metadata(tmp_path)
    (tmp_path / "metadata.yaml").write_text(": [")
    with pytest.raises(MetadataError, match="not valid YAML"):
        read_metadata(tmp_path)


def _file_summaries(bag: Path) -> dict[str, object]:
    summaries = {}
    for path in sorted(bag.glob("*.mcap")):
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            summaries[path.name] = (reader.get_summary(), list(reader.iter_metadata()))
    return summaries


@pytest.mark.parametrize(
    "split, files",
    [({"max_bag_size": 12_000}, None), ({"max_bag_duration_ns": 500 * 10**6}, 6)],  # 3 s of log time
)
def test_a_split_bag_is_named_and_listed_as_rosbag2_writes_it_and_read_whole(tmp_path, split, files):
    bag = tmp_path / "run"
    _write(bag, 3000, chunk_size=4096, **split)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    names = [f"run_{i}.mcap" for i in range(len(info["relative_file_paths"]))]
    assert info["relative_file_paths"] == names and sorted(p.name for p in bag.glob("*.mcap")) == sorted(names)
    assert len(names) == files if files else len(names) > 3
    assert [f["path"] for f in info["files"]] == names
    assert sum(f["message_count"] for f in info["files"]) == info["message_count"] == 6000
    assert info["starting_time"] == info["files"][0]["starting_time"] == {"nanoseconds_since_epoch": 10**9}
    last = info["files"][-1]
    assert last["starting_time"]["nanoseconds_since_epoch"] + last["duration"]["nanoseconds"] == 10**9 + 2999 * 10**6
    summaries = _file_summaries(bag)
    for entry in info["files"]:
        summary, records = summaries[entry["path"]]
        # Each file is a finished MCAP with every topic and its own rosbag2 metadata record.
        assert sorted(c.topic for c in summary.channels.values()) == ["/master/state", "/slave/state", "/unused"]
        assert summary.statistics.message_count == entry["message_count"]
        assert summary.statistics.message_start_time == entry["starting_time"]["nanoseconds_since_epoch"]
        assert [r.name for r in records] == ["rosbag2"]
        if "max_bag_size" in split:  # split before the message that finds the file full: its data a chunk over
            (index,) = summary.metadata_indexes  # the data ends with the rosbag2 record, the summary follows
            assert split["max_bag_size"] <= index.offset < split["max_bag_size"] + 4096 or entry is info["files"][-1]
        else:
            assert entry["duration"]["nanoseconds"] <= split["max_bag_duration_ns"]
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections if c.msgcount}
        steps = [
            reader.deserialize(raw, c.msgtype).step for c, _, raw in reader.messages() if c.topic == "/slave/state"
        ]
    assert counts == {"/master/state": 3000, "/slave/state": 3000}
    assert steps == list(range(3000))


def test_split_options_are_validated():
    with pytest.raises(ValueError, match=re.escape("max_bag_size (bytes) must be >= 0, got -1")):
        WriterOptions(max_bag_size=-1)
    with pytest.raises(ValueError, match="max_bag_duration_ns must be an integer"):
        WriterOptions(max_bag_duration_ns=0.5)
