"""A rosbag2-layout MCAP bag writer: ``DIR/metadata.yaml`` and ``DIR/DIR_0.mcap``, over foxglove's mcap Writer.

What it writes, matching rosbag2_storage_mcap (Jazzy): header profile
``ros2``; one ``ros2msg`` schema per type with the full definition text; one
channel per topic with message encoding ``cdr`` and metadata
``offered_qos_profiles`` (YAML text) and ``topic_type_hash``; messages with
integer-nanosecond log and publish times; at the end a ``rosbag2`` metadata
record holding ``serialized_metadata`` and the summary (statistics, chunk and
message indexes). Chunks are compressed (zstd by default, like rosbag2's
``zstd_fast`` preset; ``none`` is rosbag2's plain default) and kept small,
and ``flush`` seals the open chunk and syncs the file, so a killed recorder
loses at most the chunk in progress (see ``colpitts_recorder.recover``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from colpitts_core.checks import integer
from colpitts_recorder.message_definitions import MessageDefinition
from colpitts_recorder.metadata import (
    SERIALIZATION_FORMAT,
    BagMetadata,
    TopicInfo,
    dump_yaml,
    file_entry,
    qos_text,
)

PROFILE = "ros2"
LIBRARY = f"colpitts_recorder 0.1.0; {LIBRARY_IDENTIFIER}"
# 64 KiB of uncompressed records: ~600 state messages, well under a second of a 1 kHz run.
DEFAULT_CHUNK_SIZE = 64 * 1024
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class BagWriterError(RuntimeError):
    """The bag cannot be created or written (existing directory, unknown topic, closed writer)."""


def check_new_bag_directory(bag_dir: str | Path) -> None:
    """BagWriterError unless ``bag_dir`` can hold a new bag: it does not exist, or is an empty directory."""
    bag_dir = Path(bag_dir)
    if bag_dir.exists() and (not bag_dir.is_dir() or any(bag_dir.iterdir())):
        raise BagWriterError(f"{bag_dir} exists and is not an empty directory; not overwriting")


@dataclass(frozen=True)
class WriterOptions:
    """Storage options of a bag: chunk compression and the chunk size in bytes (uncompressed)."""

    compression: str = "zstd"
    chunk_size: int = DEFAULT_CHUNK_SIZE

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {sorted(COMPRESSIONS)}, got {self.compression!r}")
        object.__setattr__(self, "chunk_size", integer("chunk_size (bytes)", self.chunk_size, minimum=1024))


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    offered_qos_profiles: list[dict[str, Any]]
    type_hash: str
    count: int = 0


def mcap_file_name(bag_dir: Path) -> str:
    """rosbag2's name of the first storage file of a bag: ``<dir name>_0.mcap``."""
    return f"{Path(bag_dir).name}_0.mcap"


class BagWriter:
    """Write one bag; use as a context manager (the bag is finished on exit, also after an error).

    Parameters
    ----------
    bag_dir : Path
        The bag directory; it must not exist or be empty.
    options : WriterOptions
        Compression and chunk size.
    custom_data : dict of str to str
        Copied to ``custom_data`` in ``metadata.yaml``.
    """

    def __init__(
        self, bag_dir: Path | str, options: WriterOptions | None = None, custom_data: dict[str, str] | None = None
    ) -> None:
        self.bag_dir = Path(bag_dir)
        self.options = options or WriterOptions()
        self.custom_data = dict(custom_data or {})
        self.path = self.bag_dir / mcap_file_name(self.bag_dir)
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._file: Any = None
        self._writer: Writer | None = None
        self.metadata: BagMetadata | None = None

    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def open(self) -> None:
        """Create the directory and the ``.mcap`` file and write the header."""
        check_new_bag_directory(self.bag_dir)
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "xb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(
            self._file, chunk_size=self.options.chunk_size, compression=COMPRESSIONS[self.options.compression]
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)

    def has_topic(self, name: str) -> bool:
        """Whether ``name`` has a channel already."""
        return name in self._topics

    def add_topic(
        self, name: str, definition: MessageDefinition, *, offered_qos_profiles: list[dict[str, Any]]
    ) -> None:
        """Add a channel for topic ``name`` of type ``definition.type_name`` (schema shared per type)."""
        writer = self._require_open()
        if name in self._topics:
            raise BagWriterError(f"topic {name!r} was added already")
        schema_id = self._schemas.get(definition.type_name)
        if schema_id is None:
            schema_id = writer.register_schema(
                definition.type_name, definition.encoding, definition.text.encode("utf-8")
            )
            self._schemas[definition.type_name] = schema_id
        metadata = {"offered_qos_profiles": qos_text(offered_qos_profiles), "topic_type_hash": definition.type_hash}
        channel_id = writer.register_channel(name, SERIALIZATION_FORMAT, schema_id, metadata)
        self._topics[name] = _Topic(name, definition.type_name, channel_id, offered_qos_profiles, definition.type_hash)

    def write(self, topic: str, data: bytes, *, log_time_ns: int, publish_time_ns: int, sequence: int = 0) -> None:
        """Append one serialized (CDR) message of ``topic``."""
        writer = self._require_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise BagWriterError(f"unknown topic {topic!r}: add_topic first")
        writer.add_message(entry.channel_id, log_time_ns, data, publish_time_ns, sequence)
        entry.count += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        self._end_ns = max(self._end_ns, log_time_ns)

    def flush(self, *, sync: bool = True) -> None:
        """Seal the chunk in progress and push it to the file (``sync``: to the disk, too)."""
        writer = self._require_open()
        writer.flush()
        if sync:
            os.fsync(self._file.fileno())

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return {name: t.count for name, t in self._topics.items()}

    def _bag_metadata(self) -> BagMetadata:
        total = sum(t.count for t in self._topics.values())
        start = self._start_ns or 0
        duration = self._end_ns - start if total else 0
        return BagMetadata(
            relative_file_paths=[self.path.name],
            starting_time_ns=start,
            duration_ns=duration,
            message_count=total,
            topics=[
                TopicInfo(t.name, t.type, t.offered_qos_profiles, t.type_hash, t.count) for t in self._topics.values()
            ],
            files=[file_entry(self.path.name, starting_time_ns=start, duration_ns=duration, message_count=total)],
            custom_data=self.custom_data,
        )

    def close(self) -> BagMetadata | None:
        """Finish the ``.mcap`` (metadata record, summary, footer) and write ``metadata.yaml``; idempotent."""
        if self._writer is None:
            return self.metadata
        writer, self._writer = self._writer, None
        metadata = self._bag_metadata()
        writer.flush()
        writer.add_metadata("rosbag2", {"serialized_metadata": dump_yaml(metadata.as_dict())})
        writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        metadata.write(self.bag_dir)
        self.metadata = metadata
        return metadata

    def _require_open(self) -> Writer:
        if self._writer is None:
            raise BagWriterError(f"bag {self.bag_dir} is not open")
        return self._writer
