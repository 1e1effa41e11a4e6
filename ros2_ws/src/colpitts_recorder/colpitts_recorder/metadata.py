"""rosbag2 bag metadata (version 9, as Jazzy writes it): QoS profiles, ``metadata.yaml``, reading it back.

Layout and key order follow rosbag2_storage's ``yaml.hpp`` and ``qos.cpp``
(Jazzy): policies as lower-case strings (``keep_last``, ``reliable`` ...),
durations as ``{sec, nsec}``, ``offered_qos_profiles`` as a YAML sequence
in ``metadata.yaml`` and as the YAML text of that sequence in an MCAP
channel's metadata; times in integer nanoseconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
ROS_DISTRO = "jazzy"
# Keys of custom_data (string values, as rosbag2 keeps them) that this project's recorder and recover write.
UNPLACED_KEY = "unplaced"  # JSON {topic: messages logged at the latest /clock for want of a valid time}
STOPPED_EARLY_KEY = "stopped_early"  # the one-line reason the recorder stopped before it was asked to
RECOVERED_KEY = "recovered"  # JSON: what ``recover`` salvaged and lost (colpitts_recorder.recover)
_NS = 1_000_000_000
_QOS_KEYS = (
    "history",
    "depth",
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
    "avoid_ros_namespace_conventions",
)


class MetadataError(ValueError):
    """``metadata.yaml`` is missing, unreadable, or not a rosbag2 MCAP bag description."""


class _Dumper(yaml.SafeDumper):
    """Block style with indented sequences, like yaml-cpp's ``YAML::Dump``."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)


def dump_yaml(data: object) -> str:
    """YAML text of ``data`` in rosbag2's style (block, insertion order, no trailing newline)."""
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False).rstrip("\n")


def _duration(nanoseconds: int) -> dict[str, int]:
    sec, nsec = divmod(int(nanoseconds), _NS)
    return {"sec": sec, "nsec": nsec}


def qos_dict(profile: Any) -> dict[str, Any]:
    """An ``rclpy.qos.QoSProfile`` as rosbag2 v9 writes it (policy names in lower case)."""
    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": _duration(profile.deadline.nanoseconds),
        "lifespan": _duration(profile.lifespan.nanoseconds),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": _duration(profile.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def qos_text(profiles: list[dict[str, Any]]) -> str:
    """The MCAP channel metadata value ``offered_qos_profiles``: YAML text of the sequence."""
    return dump_yaml(profiles) if profiles else ""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag with its message count."""

    name: str
    type: str
    offered_qos_profiles: list[dict[str, Any]]
    type_description_hash: str
    message_count: int
    serialization_format: str = SERIALIZATION_FORMAT


@dataclass(frozen=True)
class BagMetadata:
    """The content of ``metadata.yaml`` (one MCAP file per bag here)."""

    relative_file_paths: list[str]
    starting_time_ns: int
    duration_ns: int
    message_count: int
    topics: list[TopicInfo]
    files: list[dict[str, Any]]
    custom_data: dict[str, str] = field(default_factory=dict)
    compression_format: str = ""
    compression_mode: str = ""
    version: int = METADATA_VERSION
    storage_identifier: str = STORAGE_IDENTIFIER
    ros_distro: str = ROS_DISTRO

    def as_dict(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping in rosbag2's key order."""
        return {
            "version": self.version,
            "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": self.duration_ns},
            "starting_time": {"nanoseconds_since_epoch": self.starting_time_ns},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type,
                        "serialization_format": t.serialization_format,
                        "offered_qos_profiles": t.offered_qos_profiles,
                        "type_description_hash": t.type_description_hash,
                    },
                    "message_count": t.message_count,
                }
                for t in self.topics
            ],
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": list(self.relative_file_paths),
            "files": self.files,
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": self.ros_distro,
        }

    def write(self, bag_dir: Path) -> Path:
        """Write ``bag_dir/metadata.yaml`` atomically (temporary file, then rename)."""
        path = Path(bag_dir) / METADATA_FILE
        tmp = path.with_suffix(".yaml.tmp")
        tmp.write_text(dump_yaml({"rosbag2_bagfile_information": self.as_dict()}) + "\n", encoding="utf-8")
        tmp.replace(path)
        return path


def file_entry(path: str, *, starting_time_ns: int, duration_ns: int, message_count: int) -> dict[str, Any]:
    """One element of ``files`` in ``metadata.yaml``."""
    return {
        "path": path,
        "starting_time": {"nanoseconds_since_epoch": starting_time_ns},
        "duration": {"nanoseconds": duration_ns},
        "message_count": message_count,
    }


def _get(mapping: Any, key: str, kind: type, where: str) -> Any:
    if not isinstance(mapping, dict) or key not in mapping:
        raise MetadataError(f"{where}: missing {key!r}")
    value = mapping[key]
    if kind is int and (isinstance(value, bool) or not isinstance(value, int)):
        raise MetadataError(f"{where}: {key!r} must be an integer, got {value!r}")
    if kind is not int and not isinstance(value, kind):
        raise MetadataError(f"{where}: {key!r} must be a {kind.__name__}, got {value!r}")
    return value


def read_metadata(bag_dir: Path) -> BagMetadata:
    """Parse and check ``bag_dir/metadata.yaml``; ``MetadataError`` names what is wrong."""
    path = Path(bag_dir) / METADATA_FILE
    if not path.is_file():
        raise MetadataError(f"{bag_dir}: no {METADATA_FILE}")
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise MetadataError(f"{path}: not valid YAML ({str(error).splitlines()[0]})") from None
    info = _get(document, "rosbag2_bagfile_information", dict, str(path))
    where = f"{path}"
    version = _get(info, "version", int, where)
    storage = _get(info, "storage_identifier", str, where)
    if storage != STORAGE_IDENTIFIER:
        raise MetadataError(f"{where}: storage_identifier is {storage!r}, only 'mcap' bags are supported")
    files = _get(info, "relative_file_paths", list, where)
    if not files or not all(isinstance(f, str) for f in files):
        raise MetadataError(f"{where}: relative_file_paths must be a non-empty list of file names")
    topics = []
    for i, entry in enumerate(_get(info, "topics_with_message_count", list, where)):
        meta = _get(entry, "topic_metadata", dict, f"{where}: topic {i}")
        qos = meta.get("offered_qos_profiles", [])
        if isinstance(qos, str):  # versions < 9 store the YAML text
            qos = yaml.safe_load(qos) or []
        topics.append(
            TopicInfo(
                name=_get(meta, "name", str, f"{where}: topic {i}"),
                type=_get(meta, "type", str, f"{where}: topic {i}"),
                serialization_format=_get(meta, "serialization_format", str, f"{where}: topic {i}"),
                offered_qos_profiles=qos,
                type_description_hash=str(meta.get("type_description_hash", "")),
                message_count=_get(entry, "message_count", int, f"{where}: topic {i}"),
            )
        )
    return BagMetadata(
        version=version,
        storage_identifier=storage,
        relative_file_paths=files,
        starting_time_ns=_get(_get(info, "starting_time", dict, where), "nanoseconds_since_epoch", int, where),
        duration_ns=_get(_get(info, "duration", dict, where), "nanoseconds", int, where),
        message_count=_get(info, "message_count", int, where),
        topics=topics,
        files=list(info.get("files") or []),
        custom_data=dict(info.get("custom_data") or {}),
        compression_format=str(info.get("compression_format", "")),
        compression_mode=str(info.get("compression_mode", "")),
        ros_distro=str(info.get("ros_distro", "")),
    )


def stopped_early(bag_dir: Path | str) -> str | None:
    """Why the recording of ``bag_dir`` stopped before it was asked to (its ``custom_data``), or None (also for a
    bag without a readable ``metadata.yaml``)."""
    try:
        return read_metadata(Path(bag_dir)).custom_data.get(STOPPED_EARLY_KEY)
    except MetadataError:
        return None
