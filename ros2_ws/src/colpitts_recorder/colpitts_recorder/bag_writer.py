"""A rosbag2-layout MCAP bag writer: ``DIR/metadata.yaml`` and ``DIR/DIR_0.mcap`` (``DIR_1.mcap``, ... when it
splits), over foxglove's mcap Writer.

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

Splitting, as rosbag2's ``SequentialWriter`` does: before a message is
written, the storage file is closed and the next one opened when the file
has reached ``max_bag_size`` bytes or the message's log time is more than
``max_bag_duration_ns`` after the file's first; every file is a finished
MCAP with every topic's schema and channel, and ``metadata.yaml`` lists them
in ``relative_file_paths`` and ``files``. A file's size grows as chunks are
sealed, so a file exceeds ``max_bag_size`` by at most a chunk and its summary.

Times are checked before anything is written: a log or publish time outside
MCAP's uint64 nanoseconds is refused, so a bad time can never leave the file
unfinishable. ``close`` writes ``metadata.yaml`` even if finishing the
``.mcap`` failed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO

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
_UINT64 = 2**64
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
    """Storage options of a bag: chunk compression, the chunk size in bytes (uncompressed), and when to split it
    into the next storage file (``max_bag_size`` bytes, ``max_bag_duration_ns`` of log time; 0: never)."""

    compression: str = "zstd"
    chunk_size: int = DEFAULT_CHUNK_SIZE
    max_bag_size: int = 0
    max_bag_duration_ns: int = 0

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {sorted(COMPRESSIONS)}, got {self.compression!r}")
        object.__setattr__(self, "chunk_size", integer("chunk_size (bytes)", self.chunk_size, minimum=1024))
        object.__setattr__(self, "max_bag_size", integer("max_bag_size (bytes)", self.max_bag_size, minimum=0))
        object.__setattr__(
            self, "max_bag_duration_ns", integer("max_bag_duration_ns", self.max_bag_duration_ns, minimum=0)
        )


@dataclass
class _Topic:
    name: str
    definition: MessageDefinition
    offered_qos_profiles: list[dict[str, Any]]
    count: int = 0


@dataclass
class _StorageFile:
    """One ``.mcap`` of the bag being written: its writer, its channel ids and what it holds."""

    path: Path
    stream: BinaryIO
    writer: Writer
    channels: dict[str, int] = field(default_factory=dict)  # topic -> channel id in this file
    schemas: dict[str, int] = field(default_factory=dict)  # type -> schema id in this file
    start_ns: int | None = None
    end_ns: int = 0
    count: int = 0

    def entry(self) -> dict[str, Any]:
        """Its element of ``files`` in ``metadata.yaml``."""
        start = self.start_ns or 0
        duration = self.end_ns - start if self.count else 0
        return file_entry(self.path.name, starting_time_ns=start, duration_ns=duration, message_count=self.count)


def mcap_file_name(bag_dir: Path, index: int = 0) -> str:
    """rosbag2's name of a bag's storage file number ``index``: ``<dir name>_<index>.mcap``."""
    return f"{Path(bag_dir).name}_{index}.mcap"


def _time_ns(what: str, value: int) -> int:
    """``value`` as an MCAP time (uint64 ns), else BagWriterError naming ``what``."""
    if type(value) is int and 0 <= value < _UINT64:  # the common case, at a third of the general check's cost
        return value
    return integer(what, value, BagWriterError, minimum=0, maximum=_UINT64 - 1)


class BagWriter:
    """Write one bag; use as a context manager (the bag is finished on exit, also after an error).

    Parameters
    ----------
    bag_dir : Path
        The bag directory; it must not exist or be empty.
    options : WriterOptions
        Compression, chunk size, splitting.
    custom_data : dict of str to str
        Copied to ``custom_data`` in ``metadata.yaml``; ``custom_data`` may be added to until the bag is closed.
    """

    def __init__(
        self, bag_dir: Path | str, options: WriterOptions | None = None, custom_data: dict[str, str] | None = None
    ) -> None:
        self.bag_dir = Path(bag_dir)
        self.options = options or WriterOptions()
        self.custom_data = dict(custom_data or {})
        self._topics: dict[str, _Topic] = {}
        self._closed: list[dict[str, Any]] = []  # the ``files`` entries of the storage files finished so far
        self._file: _StorageFile | None = None
        self.path = self.bag_dir / mcap_file_name(self.bag_dir)  # the storage file being written (or the last)
        self.metadata: BagMetadata | None = None

    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def open(self) -> None:
        """Create the directory and the first ``.mcap`` file and write its header."""
        check_new_bag_directory(self.bag_dir)
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self._open_file()

    def _open_file(self) -> None:
        self.path = path = self.bag_dir / mcap_file_name(self.bag_dir, len(self._closed))
        stream = open(path, "xb")  # noqa: SIM115 - closed in _close_file()
        writer = Writer(stream, chunk_size=self.options.chunk_size, compression=COMPRESSIONS[self.options.compression])
        writer.start(profile=PROFILE, library=LIBRARY)
        self._file = _StorageFile(path, stream, writer)
        for topic in self._topics.values():  # every file has every topic, as rosbag2 re-creates them on a split
            self._register(topic)

    def has_topic(self, name: str) -> bool:
        """Whether ``name`` has a channel already."""
        return name in self._topics

    def add_topic(
        self, name: str, definition: MessageDefinition, *, offered_qos_profiles: list[dict[str, Any]]
    ) -> None:
        """Add a channel for topic ``name`` of type ``definition.type_name`` (schema shared per type)."""
        self._require_open()
        if name in self._topics:
            raise BagWriterError(f"topic {name!r} was added already")
        self._topics[name] = _Topic(name, definition, offered_qos_profiles)
        self._register(self._topics[name])

    def _register(self, topic: _Topic) -> None:
        file, definition = self._require_open(), topic.definition
        schema_id = file.schemas.get(definition.type_name)
        if schema_id is None:
            schema_id = file.writer.register_schema(
                definition.type_name, definition.encoding, definition.text.encode("utf-8")
            )
            file.schemas[definition.type_name] = schema_id
        metadata = {
            "offered_qos_profiles": qos_text(topic.offered_qos_profiles),
            "topic_type_hash": definition.type_hash,
        }
        file.channels[topic.name] = file.writer.register_channel(topic.name, SERIALIZATION_FORMAT, schema_id, metadata)

    def write(self, topic: str, data: bytes, *, log_time_ns: int, publish_time_ns: int, sequence: int = 0) -> None:
        """Append one serialized (CDR) message of ``topic`` (to the next storage file if this one is full)."""
        self._require_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise BagWriterError(f"unknown topic {topic!r}: add_topic first")
        log_time_ns = _time_ns(f"{topic}: the log time (ns)", log_time_ns)
        publish_time_ns = _time_ns(f"{topic}: the publish time (ns)", publish_time_ns)
        if self._split_due(log_time_ns):
            self._close_file()
            self._open_file()
        file = self._require_open()
        file.writer.add_message(file.channels[topic], log_time_ns, data, publish_time_ns, sequence)
        entry.count += 1
        file.count += 1
        if file.start_ns is None or log_time_ns < file.start_ns:
            file.start_ns = log_time_ns
        file.end_ns = max(file.end_ns, log_time_ns)

    def _split_due(self, log_time_ns: int) -> bool:
        """rosbag2's ``should_split_bagfile``: the file holds messages and is as large or as long as allowed."""
        file, options = self._require_open(), self.options
        if not (options.max_bag_size or options.max_bag_duration_ns) or file.count == 0:
            return False
        too_large = options.max_bag_size > 0 and file.stream.tell() >= options.max_bag_size
        too_long = options.max_bag_duration_ns > 0 and log_time_ns - (file.start_ns or 0) > options.max_bag_duration_ns
        return too_large or too_long

    def flush(self, *, sync: bool = True) -> None:
        """Seal the chunk in progress and push it to the file (``sync``: to the disk, too)."""
        file = self._require_open()
        file.writer.flush()
        if sync:
            os.fsync(file.stream.fileno())

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return {name: t.count for name, t in self._topics.items()}

    def _bag_metadata(self) -> BagMetadata:
        files = self._closed + ([self._file.entry()] if self._file is not None else [])
        with_messages = [f for f in files if f["message_count"]]
        start = min((f["starting_time"]["nanoseconds_since_epoch"] for f in with_messages), default=0)
        end = max(
            (f["starting_time"]["nanoseconds_since_epoch"] + f["duration"]["nanoseconds"] for f in with_messages),
            default=0,
        )
        return BagMetadata(
            relative_file_paths=[f["path"] for f in files],
            starting_time_ns=start,
            duration_ns=end - start,
            message_count=sum(f["message_count"] for f in files),
            topics=[
                TopicInfo(t.name, t.definition.type_name, t.offered_qos_profiles, t.definition.type_hash, t.count)
                for t in self._topics.values()
            ],
            files=files,
            custom_data=dict(self.custom_data),
        )

    def _close_file(self) -> None:
        """Finish the storage file (its metadata record with the bag's metadata so far, summary, footer)."""
        file = self._require_open()
        metadata = self._bag_metadata()
        self._file = None
        self._closed.append(file.entry())
        try:
            file.writer.flush()
            file.writer.add_metadata("rosbag2", {"serialized_metadata": dump_yaml(metadata.as_dict())})
            file.writer.finish()
            file.stream.flush()
            os.fsync(file.stream.fileno())
        finally:
            file.stream.close()

    def close(self) -> BagMetadata | None:
        """Finish the ``.mcap`` and write ``metadata.yaml`` (even if finishing the file failed); idempotent."""
        if self._file is None:
            return self.metadata
        try:
            self._close_file()
        finally:
            self.metadata = self._bag_metadata()
            self.metadata.write(self.bag_dir)
        return self.metadata

    def _require_open(self) -> _StorageFile:
        if self._file is None:
            raise BagWriterError(f"bag {self.bag_dir} is not open")
        return self._file
