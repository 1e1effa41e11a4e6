"""Salvage a killed, truncated or corrupt recording: every readable chunk of its ``.mcap`` files into a new bag.

A recorder killed with SIGKILL (or a power loss) leaves a ``.mcap`` without
summary and footer, perhaps ending inside a record, and no ``metadata.yaml``;
a disk can flip bits inside a chunk. Each file (all of a split bag's, in
order) is read record by record from the start. A chunk that does not
decompress or whose CRC does not match is skipped and noted (``LostChunk``:
where it was, its log-time range, and the messages per topic that the
message index records after it count), and the reading goes on with the next
record; a torn record (a framing that does not hold, the end of the file)
ends the reading of that file. Schemas and channels come from the chunks and,
when the file still has its summary, from there (so a lost first chunk does
not take its channels along). The kept messages are written, with their
original times, into a new bag by ``BagWriter``; its ``custom_data``
``recovered`` says what was salvaged and what was lost. ROS-free.
"""

from __future__ import annotations

import json
import re
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, MessageIndex, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk
from zstandard import ZstdError

from colpitts_recorder.bag_writer import BagWriter, WriterOptions
from colpitts_recorder.message_definitions import MessageDefinition
from colpitts_recorder.metadata import METADATA_FILE, RECOVERED_KEY, MetadataError, read_metadata

# What reading untrusted bytes as MCAP raises when they are not what they claim: the library's errors, zstd's,
# lz4's (RuntimeError), and the struct/slicing errors of a record cut short.
CORRUPT_DATA_ERRORS = (McapError, ZstdError, RuntimeError, ValueError, struct.error, EOFError, KeyError, IndexError)
_INDEX = re.compile(r"_(\d+)\.mcap$")


class RecoverError(ValueError):
    """Nothing to recover: no bag, no ``.mcap``, not an MCAP file, or the output exists."""


@dataclass
class LostChunk:
    """A chunk that could not be read: its file and offset, log-time range, messages per channel, why."""

    file: str
    offset: int
    log_time_ns: tuple[int, int]
    error: str
    messages: dict[int, int] = field(default_factory=dict)  # channel id -> messages (from its message indexes)


@dataclass
class Salvage:
    """What a read of a possibly damaged ``.mcap`` gave: records in file order and how it ended."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: int = 0
    complete: bool = False
    problem: str = ""
    lost_chunks: list[LostChunk] = field(default_factory=list)

    def lost_by_topic(self, chunk: LostChunk) -> dict[str, int]:
        """The messages of ``chunk`` per topic (``channel N`` for a channel whose definition was lost too)."""
        lost: dict[str, int] = {}
        for channel_id, count in chunk.messages.items():
            channel = self.channels.get(channel_id)
            topic = channel.topic if channel is not None else f"channel {channel_id}"
            lost[topic] = lost.get(topic, 0) + count
        return lost


def _by_index(path: Path) -> tuple[int, str]:
    match = _INDEX.search(path.name)
    return (int(match.group(1)) if match else -1, path.name)


def find_mcaps(bag_dir: Path) -> list[Path]:
    """The ``.mcap`` files of a bag directory, in order: from ``metadata.yaml`` if readable, else every ``*.mcap``
    in it by rosbag2's file index (``NAME_0.mcap``, ``NAME_1.mcap``, ...)."""
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise RecoverError(f"{bag_dir}: not a directory")
    if (bag_dir / METADATA_FILE).is_file():
        try:
            paths = [bag_dir / name for name in read_metadata(bag_dir).relative_file_paths]
            if all(path.is_file() for path in paths):
                return paths
        except MetadataError:
            pass  # a damaged metadata.yaml is no reason not to look at the data
    files = sorted(bag_dir.glob("*.mcap"), key=_by_index)
    if not files:
        raise RecoverError(f"{bag_dir}: no .mcap file to recover from")
    return files


def _seed_from_summary(path: Path, salvage: Salvage) -> None:
    """The schemas and channels of ``path``'s summary, if it has one that can be read."""
    try:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
    except (*CORRUPT_DATA_ERRORS, OSError):
        return
    if summary is not None:
        salvage.schemas.update(summary.schemas)
        salvage.channels.update(summary.channels)


def salvage_records(path: Path, salvage: Salvage) -> Iterator[tuple[Channel, Message]]:
    """Yield ``(channel, message)`` of every readable chunk (and unchunked message) of ``path``, in file order.

    ``salvage`` is filled as the file is read: schemas, channels, the message
    count, the chunks skipped as corrupt, whether the file ended properly, and
    what stopped the reading.
    """
    _seed_from_summary(path, salvage)
    lost: LostChunk | None = None  # the chunk just skipped, whose message indexes follow it
    with open(path, "rb") as stream:
        reader = StreamReader(stream, emit_chunks=True)
        offset = MAGIC_SIZE
        try:
            for record in reader.records:
                start, offset = offset, stream.tell()
                if isinstance(record, MessageIndex):
                    if lost is not None:
                        lost.messages[record.channel_id] = len(record.records)
                    continue
                lost = None
                if isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except CORRUPT_DATA_ERRORS as error:
                        lost = LostChunk(
                            path.name,
                            start,
                            (record.message_start_time, record.message_end_time),
                            str(error) or type(error).__name__,
                        )
                        salvage.lost_chunks.append(lost)
                        continue
                else:
                    inner = [record]
                for item in inner:
                    if isinstance(item, Schema):
                        salvage.schemas[item.id] = item
                    elif isinstance(item, Channel):
                        salvage.channels[item.id] = item
                    elif isinstance(item, Message):
                        channel = salvage.channels.get(item.channel_id)
                        if channel is not None:
                            salvage.messages += 1
                            yield channel, item
                    elif isinstance(item, Footer):
                        salvage.complete = True
        except (*CORRUPT_DATA_ERRORS, OSError) as error:
            # A torn record: everything before it is kept.
            salvage.problem = (
                f"torn or corrupt record at offset {offset} of {path.name} after {salvage.messages} messages "
                f"({str(error) or type(error).__name__})"
            )
    if not salvage.complete and not salvage.problem:
        salvage.problem = f"{path.name} ends without a footer"


def _definition(schema: Schema | None, channel: Channel) -> MessageDefinition:
    if schema is None:
        return MessageDefinition("", "", "", channel.metadata.get("topic_type_hash", ""))
    return MessageDefinition(
        schema.name,
        schema.encoding,
        schema.data.decode("utf-8", errors="replace"),
        channel.metadata.get("topic_type_hash", ""),
    )


@dataclass(frozen=True)
class RecoverResult:
    """The outcome of ``recover``: where, how many messages per topic, what was lost and why the source ended."""

    sources: list[Path]
    output: Path
    kept: dict[str, int]
    lost_chunks: list[dict]  # {file, offset, log_time_ns, messages: {topic: n}, error}
    problems: list[str]  # per source file that did not end properly: why

    @property
    def total(self) -> int:
        """Messages kept."""
        return sum(self.kept.values())

    @property
    def lossless(self) -> bool:
        """Whether every source file was read to its end with no chunk lost."""
        return not self.lost_chunks and not self.problems

    def as_custom_data(self) -> dict:
        """What ``custom_data`` ``recovered`` holds (as JSON)."""
        return {
            "from": [str(path) for path in self.sources],
            "lost_chunks": self.lost_chunks,
            "problems": self.problems,
        }


def recover(
    bag_dir: Path | str, out_dir: Path | str | None = None, *, options: WriterOptions | None = None
) -> RecoverResult:
    """Write the salvageable messages of ``bag_dir`` into the new bag ``out_dir`` (default ``<dir>-recovered``)."""
    bag_dir = Path(bag_dir)
    sources = find_mcaps(bag_dir)
    out = Path(out_dir) if out_dir is not None else bag_dir.with_name(f"{bag_dir.name}-recovered")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise RecoverError(f"{out} exists and is not an empty directory; not overwriting")
    for source in sources:
        with open(source, "rb") as stream:
            if stream.read(8)[:5] != b"\x89MCAP":
                raise RecoverError(f"{source}: not an MCAP file")
    lost_chunks, problems = [], []
    with BagWriter(out, options) as writer:
        for source in sources:
            salvage = Salvage()
            for channel, message in salvage_records(source, salvage):
                if not writer.has_topic(channel.topic):
                    qos = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "") or "[]") or []
                    writer.add_topic(
                        channel.topic,
                        _definition(salvage.schemas.get(channel.schema_id), channel),
                        offered_qos_profiles=qos,
                    )
                writer.write(
                    channel.topic,
                    message.data,
                    log_time_ns=message.log_time,
                    publish_time_ns=message.publish_time,
                    sequence=message.sequence,
                )
            lost_chunks += [
                {
                    "file": chunk.file,
                    "offset": chunk.offset,
                    "log_time_ns": list(chunk.log_time_ns),
                    "messages": salvage.lost_by_topic(chunk),
                    "error": chunk.error,
                }
                for chunk in salvage.lost_chunks
            ]
            if not salvage.complete:
                problems.append(salvage.problem)
        result = RecoverResult(sources, out, writer.counts, lost_chunks, problems)
        writer.custom_data[RECOVERED_KEY] = json.dumps(result.as_custom_data())
    return result
