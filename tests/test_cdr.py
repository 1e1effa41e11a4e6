"""colpitts_graph.cdr against rclpy's own serialization (rmw_fastrtps_cpp), bit for bit, both ways."""

from __future__ import annotations

import math
import random
import re
import struct

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from colpitts_graph.cdr import (
    CONTROL_INPUT,
    OSCILLATOR_STATE,
    PARAMETER_ESTIMATES,
    SYNC_ERROR,
    MessageLayout,
    encode_clock,
)
from colpitts_msgs.msg import ControlInput, OscillatorState, ParameterEstimates, SyncError

LAYOUTS = [
    (OSCILLATOR_STATE, OscillatorState),
    (CONTROL_INPUT, ControlInput),
    (SYNC_ERROR, SyncError),
    (PARAMETER_ESTIMATES, ParameterEstimates),
]
SPECIAL_FLOATS = [0.0, -0.0, math.nan, -math.nan, math.inf, -math.inf, 5e-324, 1.7976931348623157e308]
# The nodes' own frame_ids, and every length modulo 8 (the body's alignment after the string).
# The longest beyond the lengths whose body offset is looked up.
FRAME_IDS = ["master", "slave", "controller", "", "a", "ab", "abc", "abcd", "abcdefghijklmnopqrstu", "zé", "f" * 301]


def _bits(value: object) -> object:
    """A float as its 8 bytes (so that -0.0 and NaNs compare exactly), anything else as itself."""
    return struct.pack("<d", value) if isinstance(value, float) else value


def _random_message(rng: random.Random, layout: MessageLayout) -> tuple:
    """(sec, nanosec, frame_id, *fields) with special floats, huge steps and random frame_ids."""

    def number(name: str) -> object:
        if name == "step":
            return rng.choice([0, 1, 2**32, 2**64 - 1, rng.randrange(2**64)])
        if name == "enabled":
            return rng.random() < 0.5
        return rng.choice([*SPECIAL_FLOATS, rng.uniform(-1e3, 1e3), rng.uniform(-1, 1) * 10 ** rng.randint(-300, 300)])

    sec = rng.choice([0, 2**31 - 1, -(2**31), rng.randrange(-(2**31), 2**31)])
    nanosec = rng.choice([0, 999_999_999, 2**32 - 1, rng.randrange(10**9)])
    return (sec, nanosec, rng.choice(FRAME_IDS), *(number(name) for name in layout.fields))


def _message(msg_type: type, layout: MessageLayout, values: tuple) -> object:
    sec, nanosec, frame_id, *fields = values
    msg = msg_type()
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = sec, nanosec, frame_id
    for name, value in zip(layout.fields, fields):
        setattr(msg, name, value)
    return msg


def _values(msg: object, layout: MessageLayout) -> tuple:
    stamp = msg.header.stamp
    return (stamp.sec, stamp.nanosec, msg.header.frame_id, *(getattr(msg, name) for name in layout.fields))


def _padding(layout: MessageLayout, frame_id: str) -> set[int]:
    """The byte offsets that are padding (the middleware leaves its buffer's old bytes there)."""
    end = 16 + len(frame_id.encode()) + 1  # encapsulation, sec, nanosec, length, the characters and the NUL
    probe = OscillatorState()
    probe.header.frame_id = frame_id
    start = len(serialize_message(probe)) - 5 * 8  # the body's offset: OscillatorState's body is 5 float64
    padding, offset = set(range(end, start)), start
    for count, code in re.findall(r"(\d*)([a-zA-Z?])", layout.body):
        size = int(count or 1) * struct.calcsize(f"<{code}")
        if code == "x":
            padding |= set(range(offset, offset + size))
        offset += size
    return padding


@pytest.mark.parametrize(("layout", "msg_type"), LAYOUTS, ids=lambda x: getattr(x, "type_name", ""))
def test_encode_and_decode_agree_with_rclpy_bit_for_bit(layout, msg_type):
    rng = random.Random(layout.type_name)
    for _ in range(300):
        values = _random_message(rng, layout)
        ours, theirs = layout.encode(*values), serialize_message(_message(msg_type, layout, values))
        assert len(ours) == len(theirs)
        padding = _padding(layout, values[2])
        assert [b for i, b in enumerate(ours) if i not in padding] == [
            b for i, b in enumerate(theirs) if i not in padding
        ], values
        assert all(ours[i] == 0 for i in padding)
        assert list(map(_bits, layout.decode(theirs))) == list(map(_bits, values))
        assert list(map(_bits, layout.decode_fields(theirs))) == list(map(_bits, values[3:]))
        assert list(map(_bits, _values(deserialize_message(ours, msg_type), layout))) == list(map(_bits, values))


def test_the_clock_encodes_as_rclpy_serializes_it():
    rng = random.Random("clock")
    times = [(0, 0), (2**31 - 1, 2**32 - 1), (-(2**31), 999_999_999)]
    times += [(rng.randrange(-(2**31), 2**31), rng.randrange(2**32)) for _ in range(300)]
    for sec, nanosec in times:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = sec, nanosec
        assert encode_clock(sec, nanosec) == serialize_message(msg)
        back = deserialize_message(encode_clock(sec, nanosec), Clock)
        assert (back.clock.sec, back.clock.nanosec) == (sec, nanosec)


def test_a_producers_encoder_is_encode_with_its_frame_id():
    encode = OSCILLATOR_STATE.encoder("slave")
    assert encode(1, 2, 3, 0.5, -0.0, math.inf, 4.0) == OSCILLATOR_STATE.encode(
        1, 2, "slave", 3, 0.5, -0.0, math.inf, 4.0
    )


def test_out_of_range_values_are_refused_as_rclpy_refuses_them():
    with pytest.raises(struct.error):
        OSCILLATOR_STATE.encode(0, 0, "master", -1, 0.0, 0.0, 0.0, 0.0)  # step is a uint64
    with pytest.raises(struct.error):
        OSCILLATOR_STATE.encode(2**31, 0, "master", 0, 0.0, 0.0, 0.0, 0.0)  # stamp.sec is an int32


def test_a_body_that_does_not_fit_its_fields_is_refused():
    with pytest.raises(ValueError, match="does not fit"):
        MessageLayout("x/msg/Y", ("step", "u", "enabled"), "<Qd?")  # 17 bytes: the next field would be misaligned
