"""Open a recorded bag (rosbag2 layout, MCAP storage) for analysis, intact or damaged, and read its messages.

A bag is one or several ``.mcap`` files (``relative_file_paths``: a split
bag), read as one: topics and counts summed, messages merged in log-time
order. An intact bag is checked against its ``metadata.yaml`` (files, topics,
per-topic, per-file and total counts must match the MCAP summaries): a
mismatch is an error. A bag with a ``.mcap`` that is truncated (no summary,
or a torn record) is opened in *damaged* mode: the messages of its complete
chunks are read (as ``recover`` would keep them) and ``damaged`` says what is
wrong, so callers can work on the readable part and say so. A chunk of an
intact file that does not decompress or fails its CRC is a ``BagError`` naming
the file and the chunk's offset (and pointing to ``recover``) when it is read,
or before anything is done by ``verify``. Messages are decoded from the
``ros2msg`` schema stored in the bag (mcap-ros2-support), so no installation
of the types is needed to read a bag; when the installed type has the
recorded RIHS01 hash, rclpy's C deserializer is used instead (5x faster).
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.records import Channel, Schema
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message

from colpitts_recorder.message_definitions import DefinitionNotFoundError, message_class, type_hash
from colpitts_recorder.metadata import METADATA_FILE, BagMetadata, MetadataError, read_metadata
from colpitts_recorder.recover import CORRUPT_DATA_ERRORS, Salvage, salvage_records


class BagError(ValueError):
    """Not a bag, or a bag that cannot be used; the message is one line."""


class UndecodableMessageError(BagError):
    """One message's bytes do not decode as its topic's type (a malformed message, stored as it came)."""


@dataclass(frozen=True)
class TopicSummary:
    """One topic as the ``.mcap`` holds it."""

    name: str
    type: str
    count: int


@dataclass(frozen=True)
class RawMessage:
    """One recorded message: topic, times in ns, serialized CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


class Bag:
    """An opened bag; build it with ``open_bag``."""

    def __init__(
        self,
        path: Path,
        metadata: BagMetadata,
        mcap_paths: list[Path],
        damaged: dict[Path, str],
        topics: dict[str, TopicSummary],
        span_ns: tuple[int, int],
    ) -> None:
        self.path = path
        self.metadata = metadata
        self.mcap_paths = mcap_paths
        self._damaged_files = damaged  # file -> what is wrong with it
        self.damaged = "; ".join(f"{file.name} is damaged: {problem}" for file, problem in damaged.items())
        self.topics = topics
        self.start_ns, self.end_ns = span_ns
        self._decoders: dict[str, Callable[[bytes], Any]] = {}
        self._schemas: dict[str, tuple[Schema | None, str]] = {}

    @property
    def message_count(self) -> int:
        """Messages readable from the files."""
        return sum(t.count for t in self.topics.values())

    @property
    def duration_ns(self) -> int:
        """Span of the readable log times."""
        return max(0, self.end_ns - self.start_ns)

    @property
    def size_bytes(self) -> int:
        """Bytes of the ``.mcap`` files."""
        return sum(path.stat().st_size for path in self.mcap_paths)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        """The readable messages (of ``topics``, default all), in log-time order for an intact bag."""
        wanted = set(topics) if topics is not None else None
        files = [self._file_messages(path) for path in self.mcap_paths]
        merged = itertools.chain(*files) if self.damaged else heapq.merge(*files, key=lambda item: item[2].log_time)
        for schema, channel, message in merged:
            if wanted is None or channel.topic in wanted:
                if channel.topic not in self._schemas:
                    self._schemas[channel.topic] = (schema, channel.metadata.get("topic_type_hash", ""))
                yield RawMessage(
                    channel.topic, schema.name if schema else "", message.log_time, message.publish_time, message.data
                )

    def _file_messages(self, path: Path) -> Iterator[tuple[Schema | None, Channel, Any]]:
        if path in self._damaged_files:
            salvage = Salvage()
            for channel, message in salvage_records(path, salvage):
                yield salvage.schemas.get(channel.schema_id), channel, message
            return
        with open(path, "rb") as stream:
            try:
                yield from make_reader(stream, validate_crcs=True).iter_messages(log_time_order=True)
            except CORRUPT_DATA_ERRORS as error:
                raise BagError(self._corruption(path, error)) from None

    def _corruption(self, path: Path, error: BaseException | None) -> str:
        """One line on the corrupt chunks of the intact file ``path``: where they are, and what to do."""
        salvage = Salvage()
        for _ in salvage_records(path, salvage):
            pass
        where = [f"chunk at offset {chunk.offset} ({chunk.error})" for chunk in salvage.lost_chunks]
        if salvage.problem:
            where.append(salvage.problem)
        what = "; ".join(where) or (str(error) or type(error).__name__)
        return f"{path}: corrupt: {what}; salvage the rest with: python -m colpitts_analysis recover {self.path}"

    def verify(self) -> None:
        """``BagError`` naming the first intact file with a chunk that does not decompress or fails its CRC (reads
        every chunk once), so that a verb that writes as it reads (export, play) fails before it starts."""
        for path in self.mcap_paths:
            if path in self._damaged_files:
                continue
            salvage = Salvage()
            for _ in salvage_records(path, salvage):
                pass
            if salvage.lost_chunks or not salvage.complete:
                raise BagError(self._corruption(path, None))

    def decoded(
        self, topics: str | Iterable[str], *, undecodable: dict[str, int] | None = None
    ) -> Iterator[tuple[RawMessage, Any]]:
        """``(raw, decoded message)`` of ``topics`` in one pass; ``BagError`` if a type cannot be decoded, or if a
        message does not decode as its type (``UndecodableMessageError``) unless ``undecodable`` is given: then
        such messages are skipped and counted there per topic."""
        for raw in self.messages([topics] if isinstance(topics, str) else topics):
            decode = self._decoders.get(raw.topic) or self._decoder(raw.topic)
            try:
                message = decode(raw.data)
            except UndecodableMessageError:
                if undecodable is None:
                    raise
                undecodable[raw.topic] = undecodable.get(raw.topic, 0) + 1
                continue
            yield raw, message

    def require_type(self, topic: str, type_name: str) -> None:
        """``BagError`` unless ``topic`` is in the bag with type ``type_name``."""
        summary = self.topics.get(topic)
        if summary is None:
            raise BagError(f"{self.path}: no messages on {topic}")
        if summary.type != type_name:
            raise BagError(f"{self.path}: {topic} has type {summary.type or '(none)'}, expected {type_name}")

    def _decoder(self, topic: str) -> Callable[[bytes], Any]:
        """The fastest faithful decoder: the installed type if its hash matches the recorded one, else the schema."""
        schema, recorded_hash = self._schemas[topic]
        if schema is None or schema.encoding != "ros2msg":
            encoding = schema.encoding if schema else "no schema"
            raise BagError(f"{self.path}: unknown message type on {topic} ({encoding}); cannot decode it")
        decoder = _installed_decoder(schema.name, recorded_hash) or _schema_decoder(schema)
        if decoder is None:
            raise BagError(f"{self.path}: cannot decode {topic} of type {schema.name}")

        def decode(data: bytes) -> Any:
            try:
                return decoder(data)
            except Exception as error:
                raise UndecodableMessageError(
                    f"{self.path}: a message on {topic} does not decode as {schema.name}: {error}"
                ) from None

        self._decoders[topic] = decode
        return decode


def _installed_decoder(type_name: str, recorded_hash: str) -> Callable[[bytes], Any] | None:
    """rclpy's C deserializer for the installed ``type_name``, if it is the recorded type (same RIHS01 hash)."""
    if not recorded_hash or type_hash(type_name) != recorded_hash:
        return None
    try:
        cls = message_class(type_name)
    except DefinitionNotFoundError:
        return None
    return partial(_deserialize, cls=cls)


def _deserialize(data: bytes, *, cls: type) -> Any:
    return deserialize_message(data, cls)


def _schema_decoder(schema: Schema) -> Callable[[bytes], Any] | None:
    """mcap-ros2-support's decoder built from the ``ros2msg`` text in the bag."""
    try:
        return DecoderFactory().decoder_for("cdr", schema)
    except Exception as error:
        raise BagError(f"cannot decode type {schema.name} from its schema: {error}") from None


def _summary(path: Path) -> tuple[dict[str, TopicSummary], tuple[int, int] | None] | None:
    """Topics and time span from the MCAP summary, or None if the file has no usable summary."""
    try:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
    except (*CORRUPT_DATA_ERRORS, OSError):
        return None
    if summary is None or summary.statistics is None:
        return None
    counts = summary.statistics.channel_message_counts
    topics = {}
    for channel_id, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        topics[channel.topic] = TopicSummary(channel.topic, schema.name if schema else "", counts.get(channel_id, 0))
    statistics = summary.statistics
    return topics, (statistics.message_start_time, statistics.message_end_time) if statistics.message_count else None


def _scan_damaged(path: Path) -> tuple[dict[str, TopicSummary], tuple[int, int] | None, str]:
    salvage = Salvage()
    counts: dict[str, int] = {}
    start, end = None, 0
    for channel, message in salvage_records(path, salvage):
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        start = message.log_time if start is None else min(start, message.log_time)
        end = max(end, message.log_time)
    types = {}
    for channel in salvage.channels.values():
        schema = salvage.schemas.get(channel.schema_id)
        types[channel.topic] = schema.name if schema else ""
    topics = {name: TopicSummary(name, types.get(name, ""), n) for name, n in counts.items()}
    problems = [f"corrupt chunk at offset {chunk.offset} skipped ({chunk.error})" for chunk in salvage.lost_chunks]
    problems.append(salvage.problem or "the file is incomplete")
    return topics, None if start is None else (start, end), "; ".join(problems)


def _merge(
    parts: list[tuple[dict[str, TopicSummary], tuple[int, int] | None]],
) -> tuple[dict[str, TopicSummary], tuple[int, int]]:
    """The topics (counts summed) and the log-time span of several files."""
    topics: dict[str, TopicSummary] = {}
    for file_topics, _ in parts:
        for name, summary in file_topics.items():
            held = topics.get(name)
            count = summary.count + (held.count if held else 0)
            topics[name] = TopicSummary(name, summary.type or (held.type if held else ""), count)
    spans = [span for _, span in parts if span is not None]
    if not spans:
        return topics, (0, 0)
    return topics, (min(s for s, _ in spans), max(e for _, e in spans))


def _check_file_count(path: Path, metadata: BagMetadata, mcap_path: Path, topics: dict[str, TopicSummary]) -> None:
    """``BagError`` if ``files`` in ``metadata.yaml`` gives ``mcap_path`` another message count than its summary."""
    held = sum(t.count for t in topics.values())
    for entry in metadata.files:
        if isinstance(entry, dict) and entry.get("path") == mcap_path.name and entry.get("message_count") != held:
            raise BagError(
                f"{path}: inconsistent {METADATA_FILE}: files gives {mcap_path.name} message_count "
                f"{entry.get('message_count')}, it holds {held}"
            )


def _check_consistent(path: Path, metadata: BagMetadata, topics: dict[str, TopicSummary]) -> None:
    total = sum(t.count for t in topics.values())
    if metadata.message_count != total:
        raise BagError(
            f"{path}: inconsistent {METADATA_FILE}: message_count {metadata.message_count}, the .mcap holds {total}"
        )
    for info in metadata.topics:
        held = topics.get(info.name)
        held_count = held.count if held else 0
        if held_count != info.message_count:
            raise BagError(
                f"{path}: inconsistent {METADATA_FILE}: {info.name} has message_count "
                f"{info.message_count}, the .mcap holds {held_count}"
            )
        if held is not None and held.type != info.type:
            raise BagError(
                f"{path}: inconsistent {METADATA_FILE}: {info.name} is {info.type} there, {held.type} in the .mcap"
            )
    missing = set(topics) - {t.name for t in metadata.topics}
    if missing:
        raise BagError(f"{path}: inconsistent {METADATA_FILE}: topics {sorted(missing)} are not listed")


def open_bag(path: Path | str) -> Bag:
    """Open and check the bag directory ``path``; ``BagError`` with a one-line reason if it is not usable."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag directory")
    if not path.is_dir():
        raise BagError(f"{path}: not a bag directory (a bag is a directory with {METADATA_FILE} and a .mcap)")
    if not any(path.iterdir()):
        raise BagError(f"{path}: empty directory, not a bag")
    if not (path / METADATA_FILE).is_file():
        if any(path.glob("*.mcap")):
            raise BagError(
                f"{path}: no {METADATA_FILE} (an unfinished recording?); "
                f"salvage it with: python -m colpitts_analysis recover {path}"
            )
        raise BagError(f"{path}: not a bag: no {METADATA_FILE}")
    try:
        metadata = read_metadata(path)
    except MetadataError as error:
        raise BagError(str(error)) from None
    mcap_paths = [path / name for name in metadata.relative_file_paths]
    for mcap_path in mcap_paths:
        if not mcap_path.is_file():
            raise BagError(f"{path}: {METADATA_FILE} names {mcap_path.name}, which does not exist")
        with open(mcap_path, "rb") as stream:
            if stream.read(5) != b"\x89MCAP":
                raise BagError(f"{mcap_path}: not an MCAP file")
    parts, damaged = [], {}
    for mcap_path in mcap_paths:
        summary = _summary(mcap_path)
        if summary is None:
            topics, span, damaged[mcap_path] = _scan_damaged(mcap_path)
            summary = topics, span
        else:
            _check_file_count(path, metadata, mcap_path, summary[0])
        parts.append(summary)
    topics, span = _merge(parts)
    if not damaged:
        _check_consistent(path, metadata, topics)
    return Bag(path, metadata, mcap_paths, damaged, topics, span)
