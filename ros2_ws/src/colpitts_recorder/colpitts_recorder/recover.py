"""Salvage a killed or truncated recording: every complete chunk of its ``.mcap`` into a new, finished bag.

A recorder killed with SIGKILL (or a power loss) leaves a ``.mcap`` without
summary and footer, perhaps ending inside a record, and no ``metadata.yaml``.
The file is read record by record from the start; every chunk that is
complete and whose CRC (if any) matches gives its schemas, channels and
messages; reading stops at the first incomplete or corrupt record. The kept
messages are written, with their original times, into a new bag by
``BagWriter`` (same layout, new ``metadata.yaml``). ROS-free.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from colpitts_recorder.bag_writer import BagWriter, WriterOptions
from colpitts_recorder.message_definitions import MessageDefinition
from colpitts_recorder.metadata import METADATA_FILE, MetadataError, read_metadata


class RecoverError(ValueError):
    """Nothing to recover: no bag, no ``.mcap``, not an MCAP file, or the output exists."""


@dataclass
class Salvage:
    """What a read of a possibly damaged ``.mcap`` gave: records in file order and how it ended."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: int = 0
    complete: bool = False
    problem: str = ""


def find_mcap(bag_dir: Path) -> Path:
    """The ``.mcap`` of a bag directory: from ``metadata.yaml`` if readable, else the only ``*.mcap`` in it."""
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise RecoverError(f"{bag_dir}: not a directory")
    if (bag_dir / METADATA_FILE).is_file():
        try:
            path = bag_dir / read_metadata(bag_dir).relative_file_paths[0]
            if path.is_file():
                return path
        except MetadataError:
            pass  # a damaged metadata.yaml is no reason not to look at the data
    files = sorted(bag_dir.glob("*.mcap"))
    if len(files) != 1:
        found = "no .mcap file" if not files else f"{len(files)} .mcap files"
        raise RecoverError(f"{bag_dir}: {found} to recover from")
    return files[0]


def salvage_records(path: Path, salvage: Salvage) -> Iterator[tuple[Channel, Message]]:
    """Yield ``(channel, message)`` of every complete chunk (and unchunked message) of ``path``, in file order.

    ``salvage`` is filled as the file is read: schemas, channels, the message
    count, whether the file ended properly, and what stopped the reading.
    """
    with open(path, "rb") as stream:
        reader = StreamReader(stream, emit_chunks=True)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    inner = breakup_chunk(record, validate_crc=record.uncompressed_crc != 0)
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
        except (McapError, struct.error, ValueError, EOFError, OSError, KeyError, IndexError) as error:
            # A torn or corrupt record: everything before it is kept.
            salvage.problem = (
                f"torn or corrupt record after {salvage.messages} messages ({error or type(error).__name__})"
            )
    if not salvage.complete and not salvage.problem:
        salvage.problem = "the file ends without a footer"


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
    """The outcome of ``recover``: where, how many messages per topic, and why the source ended."""

    source: Path
    output: Path
    kept: dict[str, int]
    problem: str

    @property
    def total(self) -> int:
        """Messages kept."""
        return sum(self.kept.values())


def recover(
    bag_dir: Path | str, out_dir: Path | str | None = None, *, options: WriterOptions | None = None
) -> RecoverResult:
    """Write the salvageable messages of ``bag_dir`` into the new bag ``out_dir`` (default ``<dir>-recovered``)."""
    bag_dir = Path(bag_dir)
    source = find_mcap(bag_dir)
    out = Path(out_dir) if out_dir is not None else bag_dir.with_name(f"{bag_dir.name}-recovered")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise RecoverError(f"{out} exists and is not an empty directory; not overwriting")
    with open(source, "rb") as stream:
        if stream.read(8)[:5] != b"\x89MCAP":
            raise RecoverError(f"{source}: not an MCAP file")
    salvage = Salvage()
    with BagWriter(out, options, custom_data={"recovered_from": str(source)}) as writer:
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
        kept = writer.counts
    return RecoverResult(source=source, output=out, kept=kept, problem="" if salvage.complete else salvage.problem)
