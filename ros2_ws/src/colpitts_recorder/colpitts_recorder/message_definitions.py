"""Message types as installed: full definitions and type hashes (as rosbag2 finds them), Python classes, stamps.

rosbag2's ``LocalMessageDefinitionSource`` (rosbag2_cpp, Jazzy) reads
``share/<pkg>/msg/<Type>.msg`` through the ament index, finds the field types
the text names, and appends each dependency once, depth first, in sorted
order, after a delimiter line of 80 ``=`` and ``MSG: <pkg>/<Type>``. The MCAP
schema of a topic holds that text with encoding ``ros2msg``. The RIHS01 type
hash comes from the ``<Type>.json`` that rosidl generates beside the ``.msg``.

Nothing here needs a node or an executor: reading a bag (colpitts_analysis) imports this, not the recorder node.
"""

from __future__ import annotations

import importlib
import json
import re
import struct
from dataclasses import dataclass
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

SCHEMA_ENCODING = "ros2msg"
DELIMITER = "=" * 80 + "\n"
_MAX_DEPTH = 50

# The same patterns as rosbag2: "pkg/Type" or "pkg/msg/Type"; a field type at the start of a line.
_TYPENAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset(
    {"bool", "byte", "char", "float32", "float64", "string"}
    | {f"{sign}int{bits}" for sign in ("", "u") for bits in (8, 16, 32, 64)}
)


class DefinitionNotFoundError(LookupError):
    """No installed ``.msg`` file for a type (or for one of its dependencies)."""


@dataclass(frozen=True)
class MessageDefinition:
    """What a bag stores about a type: ``ros2msg`` full text and the RIHS01 hash (``""`` if unknown)."""

    type_name: str
    encoding: str
    text: str
    type_hash: str


def _split(type_name: str) -> tuple[str, str, str]:
    match = _TYPENAME.match(type_name)
    if match is None:
        raise DefinitionNotFoundError(f"not a ROS message type name: {type_name!r}")
    package, namespace, name = match.groups()
    return package, namespace or "msg", name


def _interface_file(type_name: str, suffix: str) -> Path:
    package, namespace, name = _split(type_name)
    try:
        share = Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError):
        raise DefinitionNotFoundError(f"unknown message type {type_name!r}: package {package!r} not found") from None
    path = share / namespace / f"{name}{suffix}"
    if not path.is_file():
        raise DefinitionNotFoundError(f"unknown message type {type_name!r}: no {path}")
    return path


def dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types named in a ``.msg`` text, sorted, as ``pkg/Type``."""
    found = set()
    for field_type in _FIELD_TYPE.findall(text):
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


def full_text(type_name: str) -> str:
    """The full ``ros2msg`` definition of ``type_name`` with its dependencies, as rosbag2 writes it."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFoundError(f"definition of {type_name!r} nests too deep")
        text = _interface_file(name, ".msg").read_text(encoding="utf-8")
        result = text
        for dep in dependencies(text, _split(name)[0]):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return result

    return append(type_name, _MAX_DEPTH)


def type_hash(type_name: str) -> str:
    """The RIHS01 hash of ``type_name`` from its rosidl ``.json`` type description, or ``""``."""
    package, namespace, name = _split(type_name)
    try:
        description = json.loads(_interface_file(type_name, ".json").read_text(encoding="utf-8"))
    except (DefinitionNotFoundError, ValueError):
        return ""
    wanted = f"{package}/{namespace}/{name}"
    for entry in description.get("type_hashes", []):
        if entry.get("type_name") == wanted:
            return str(entry.get("hash_string", ""))
    return ""


def message_definition(type_name: str) -> MessageDefinition:
    """Full text and hash of ``type_name``; ``DefinitionNotFoundError`` if it is not installed."""
    return MessageDefinition(type_name, SCHEMA_ENCODING, full_text(type_name), type_hash(type_name))


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type``; ``DefinitionNotFoundError`` if it is not installed."""
    package, _, name = type_name.rpartition("/")
    try:
        return getattr(importlib.import_module(package.replace("/", ".")), name)
    except (ImportError, AttributeError, ValueError):
        raise DefinitionNotFoundError(f"unknown message type {type_name!r}: no Python module for it") from None


def is_stamped(message_type: type) -> bool:
    """Whether messages of ``message_type`` begin with a ``std_msgs/Header`` (so ``leading_time_ns`` is its stamp)."""
    fields = message_type.get_fields_and_field_types()
    return next(iter(fields.values()), None) == "std_msgs/Header"


def _leading_time(data: bytes) -> tuple[int, int]:
    """(sec, nanosec) of the builtin_interfaces/Time a serialized message begins with: CDR encapsulation header,
    then int32 sec, uint32 nanosec."""
    order = "<" if data[1] & 1 else ">"  # encapsulation kind: odd = little-endian
    return struct.unpack_from(f"{order}iI", data, 4)


def leading_time_ns(data: bytes) -> int:
    """The builtin_interfaces/Time a serialized message begins with (rosgraph_msgs/msg/Clock's ``clock``, a
    stamped message's ``header.stamp``), in ns."""
    sec, nanosec = _leading_time(data)
    return sec * 1_000_000_000 + nanosec


def stamp_ns(data: bytes) -> int | None:
    """``leading_time_ns`` if ``data`` begins with a time that a log time can be, else None: bytes too short for
    one, a negative second (MCAP log times are unsigned), or a ``nanosec`` of a second or more.

    Any ``builtin_interfaces/Time`` with ``sec >= 0`` and ``nanosec < 10**9`` is taken (up to 2**31 - 1 s: within
    MCAP's uint64 and rosbag2's int64 nanoseconds), however far from the run's time it is.
    """
    if len(data) < 12:
        return None
    sec, nanosec = _leading_time(data)
    return sec * 1_000_000_000 + nanosec if sec >= 0 and nanosec < 1_000_000_000 else None
