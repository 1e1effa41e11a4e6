"""The wire form of the ring's messages: CDR of colpitts_msgs OscillatorState, ControlInput, SyncError and
ParameterEstimates, and of rosgraph_msgs Clock.

A ring node publishes and takes these serialized (rclpy's ``publish(bytes)`` and ``raw=True`` subscriptions),
because rclpy's conversion of a message object to the C struct and on to CDR, and back, was most of a publish
and of a take (docs/node-graph.md, "Where a step's time goes"). On the wire nothing changes: the bytes are what
rmw_fastrtps_cpp makes of the message object (tests/test_cdr.py compares them with
``rclpy.serialization.serialize_message``), so ``ros2 topic echo``, a recorder or any subscriber sees the same
messages, of the same types.

The layout (XCDR1, little endian, as Fast DDS writes these types): the 4-byte encapsulation header
``00 01 00 00``; std_msgs/Header: stamp.sec (int32), stamp.nanosec (uint32), frame_id as a uint32 length that
counts its NUL, the characters and the NUL; then the message's own fields, each aligned to its size from the
end of the encapsulation header. Every field after the header here is fixed-size and the first is a uint64, so
the body is one fixed ``struct`` format at the next multiple of 8; a producer with a fixed frame_id packs the
whole message with one precompiled ``struct.Struct``. Padding is written as zeros (the middleware leaves
whatever was in its buffer there; readers skip it).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, no options
_HEADER = "<4siII"  # encapsulation, stamp.sec, stamp.nanosec, frame_id's length (sec is int32: 'i')
_HEADER_SIZE = struct.calcsize(_HEADER)  # the characters of frame_id start here
_LENGTH = struct.Struct("<I")
_ALIGN = 8  # of the body's first field, a uint64
_CLOCK = struct.Struct("<4siI")  # encapsulation, clock.sec, clock.nanosec


def _body_start(frame_length: int) -> int:
    """Offset of the body in the serialized message, for a frame_id whose length with its NUL is ``frame_length``
    (alignment counts from the end of the encapsulation header)."""
    aligned = -(-(_HEADER_SIZE - len(ENCAPSULATION) + frame_length) // _ALIGN) * _ALIGN
    return len(ENCAPSULATION) + aligned


# The body's offset for each frame_id length a ring message has (a few words): looked up, not computed, in a take.
_BODY_STARTS = tuple(_body_start(length) for length in range(256))


def encode_clock(sec: int, nanosec: int) -> bytes:
    """The serialized rosgraph_msgs/Clock of the time (sec, nanosec)."""
    return _CLOCK.pack(ENCAPSULATION, sec, nanosec)


@dataclass(frozen=True)
class MessageLayout:
    """The CDR of a message type made of a std_msgs/Header and fixed-size fields starting with a uint64.

    Parameters
    ----------
    type_name
        The ROS type, for messages (``colpitts_msgs/msg/OscillatorState``).
    fields
        The names of the fields after the header, in order.
    body
        Their ``struct`` format, little endian, with the padding between them written out (``7x`` after a bool
        that a float64 follows).
    """

    type_name: str
    fields: tuple[str, ...]
    body: str
    _body: struct.Struct = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        body = struct.Struct(self.body)
        values = len(body.unpack(bytes(body.size)))
        if not self.body.startswith("<Q") or body.size % _ALIGN or values != len(self.fields):
            raise ValueError(f"{self.type_name}: body {self.body!r} does not fit the fields {self.fields}")
        object.__setattr__(self, "_body", body)

    def encoder(self, frame_id: str) -> Callable[..., bytes]:
        """``encode(sec, nanosec, *fields) -> bytes``: the serialized message with header.frame_id ``frame_id``."""
        frame = frame_id.encode() + b"\x00"
        padding = _body_start(len(frame)) - _HEADER_SIZE - len(frame)
        pack = struct.Struct(f"{_HEADER}{len(frame)}s{padding}x{self.body[1:]}").pack

        def encode(sec: int, nanosec: int, *values: object) -> bytes:
            return pack(ENCAPSULATION, sec, nanosec, len(frame), frame, *values)

        return encode

    def encode(self, sec: int, nanosec: int, frame_id: str, *values: object) -> bytes:
        """The serialized message (a producer that always sends the same frame_id keeps an ``encoder`` instead)."""
        return self.encoder(frame_id)(sec, nanosec, *values)

    def decode_fields(self, data: bytes) -> tuple:
        """The fields after the header, in order, of the serialized message ``data``."""
        length = _LENGTH.unpack_from(data, _HEADER_SIZE - 4)[0]
        start = _BODY_STARTS[length] if length < len(_BODY_STARTS) else _body_start(length)
        return self._body.unpack_from(data, start)

    def decode(self, data: bytes) -> tuple:
        """(stamp.sec, stamp.nanosec, frame_id, *fields) of the serialized message ``data``."""
        if data[: len(ENCAPSULATION)] != ENCAPSULATION:
            raise ValueError(f"{self.type_name}: not little-endian plain CDR: {data[:4].hex()}")
        _, sec, nanosec, length = struct.unpack_from(_HEADER, data)
        frame_id = data[_HEADER_SIZE : _HEADER_SIZE + length - 1].decode()
        return (sec, nanosec, frame_id, *self._body.unpack_from(data, _body_start(length)))


OSCILLATOR_STATE = MessageLayout("colpitts_msgs/msg/OscillatorState", ("step", "t", "x", "y", "z"), "<Qdddd")
CONTROL_INPUT = MessageLayout(
    "colpitts_msgs/msg/ControlInput", ("step", "t", "u", "enabled", "k1", "k2", "k3"), "<Qdd?7xddd"
)
SYNC_ERROR = MessageLayout("colpitts_msgs/msg/SyncError", ("step", "t", "e1", "e2", "e3", "norm"), "<Qddddd")
PARAMETER_ESTIMATES = MessageLayout(
    "colpitts_msgs/msg/ParameterEstimates",
    ("step", "t", "a_hat", "b_hat", "c_hat", "d_hat", "adaptation_gain"),
    "<Qdddddd",
)
