"""The codec's hot paths give exactly what pymavlink's generic ones give.

Any message of the dialect in one whole unsigned datagram is unpacked without the parser
(arrays, char fields and reordered fields included), SET_ATTITUDE_TARGET is framed
without ``msg.pack``; the lockstep flights stay bit-for-bit only if the messages, their
bytes and the parser's counters are the same.
"""

from __future__ import annotations

import random
import struct
from typing import Any

import pytest
from pymavlink.dialects.v20 import all as mavlink

from mavdq.link import MavlinkCodec, SigningKey

SPECIAL = (0.0, -0.0, 1e-40, 3.4e38, float("nan"), float("inf"), float("-inf"))


def _value(rng: random.Random) -> float:
    return rng.choice(SPECIAL) if rng.random() < 0.4 else rng.uniform(-4.0, 4.0)


def _comparable(msg: Any) -> dict[str, Any]:
    """Every attribute, floats by their bits (NaN == NaN), the header by its fields."""
    out: dict[str, Any] = {}
    for name, value in vars(msg).items():
        if name == "_header":
            out[name] = vars(value)
        elif isinstance(value, float):
            out[name] = ("float", struct.pack("<d", value))
        elif isinstance(value, list):
            out[name] = [struct.pack("<d", v) if isinstance(v, float) else v for v in value]
        else:
            out[name] = (type(value), value)
    return out


def _pymavlink_decode(data: bytes) -> tuple[Any, mavlink.MAVLink]:
    mav = mavlink.MAVLink(None, 255, 190)
    mav.robust_parsing = True
    (msg,) = mav.parse_buffer(data)
    return msg, mav


def _telemetry(rng: random.Random) -> tuple[Any, bytes]:
    cls = rng.choice((mavlink.MAVLink_attitude_message, mavlink.MAVLink_local_position_ned_message))
    msg = cls(rng.randrange(2**32), *(_value(rng) for _ in range(6)))
    sender = mavlink.MAVLink(None, rng.randrange(256), rng.randrange(256))
    sender.seq = rng.randrange(256)
    return msg, msg.pack(sender)


def test_hot_telemetry_decodes_as_pymavlink_decodes_it() -> None:
    rng = random.Random(7)
    for _ in range(3000):  # zeros make MAVLink 2 drop trailing payload bytes: covered
        _, data = _telemetry(rng)
        expected, parser = _pymavlink_decode(data)
        codec = MavlinkCodec()
        (got,) = codec.decode(data)
        assert type(got) is type(expected)
        assert _comparable(got) == _comparable(expected)
        assert codec.mav.total_packets_received == parser.total_packets_received
        assert codec.mav.total_bytes_received == parser.total_bytes_received
        assert not codec.mav.buf


_INT_RANGES = {
    "int8_t": (-(2**7), 2**7), "uint8_t": (0, 2**8), "int16_t": (-(2**15), 2**15),
    "uint16_t": (0, 2**16), "int32_t": (-(2**31), 2**31), "uint32_t": (0, 2**32),
    "int64_t": (-(2**63), 2**63), "uint64_t": (0, 2**64),
}  # fmt: skip


def _random_field(kind: str, length: int, rng: random.Random) -> Any:
    if kind == "char":
        size = rng.randrange(length + 1) if length else 1
        return bytes(rng.choice(b"AZaz09_ ") for _ in range(size)) if length else b"x"
    if kind in ("float", "double"):
        one = lambda: 0.0 if rng.random() < 0.3 else _value(rng)  # noqa: E731
    else:
        low, high = _INT_RANGES[kind]
        one = lambda: 0 if rng.random() < 0.3 else rng.randrange(low, high)  # noqa: E731
    return [one() for _ in range(length)] if length else one()


def _random_message(cls: Any, rng: random.Random) -> Any:
    # fieldtypes in declaration order; array_lengths in wire order (orders maps them)
    lengths = [cls.array_lengths[order] for order in cls.orders]
    return cls(
        *(_random_field(kind, n, rng) for kind, n in zip(cls.fieldtypes, lengths, strict=True))
    )


def test_every_message_of_the_dialect_decodes_as_pymavlink_decodes_it() -> None:
    """Random values (zeros often, so MAVLink 2 truncates), every class: arrays become
    lists, char arrays lose their NULs, fields are put back in declaration order."""
    rng = random.Random(11)
    for cls in mavlink.mavlink_map.values():
        for _ in range(12):
            sender = mavlink.MAVLink(None, rng.randrange(256), rng.randrange(256))
            sender.seq = rng.randrange(256)
            data = _random_message(cls, rng).pack(sender)
            expected, parser = _pymavlink_decode(data)
            codec = MavlinkCodec()
            (got,) = codec.decode(data)
            assert type(got) is type(expected), cls.msgname
            assert _comparable(got) == _comparable(expected), cls.msgname
            assert codec.mav.total_packets_received == parser.total_packets_received
            assert not codec.mav.buf


@pytest.mark.parametrize(
    "damage",
    [
        lambda d: d[:-1] + bytes([d[-1] ^ 1]),  # CRC
        lambda d: d[:12] + bytes([d[12] ^ 1]) + d[13:],  # payload
        lambda d: d[:-3],  # cut short
        lambda d: d + d[:5],  # a second, partial packet behind it
        lambda d: d + d,  # two packets in one datagram
    ],
)
def test_anything_but_one_whole_good_frame_goes_to_the_parser(damage: Any) -> None:
    _, data = _telemetry(random.Random(3))
    data = damage(data)
    mav = mavlink.MAVLink(None, 255, 190)
    mav.robust_parsing = True
    expected = mav.parse_buffer(data) or []
    got = MavlinkCodec().decode(data)
    assert [m.get_type() for m in got] == [m.get_type() for m in expected]


def test_a_pending_partial_packet_keeps_the_parser_in_charge() -> None:
    heartbeat = MavlinkCodec().encode(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    sample, data = _telemetry(random.Random(5))
    codec = MavlinkCodec()
    assert codec.decode(heartbeat[:5]) == []
    got = codec.decode(heartbeat[5:] + data)
    assert [m.get_type() for m in got] == ["HEARTBEAT", sample.get_type()]


def test_a_signing_codec_leaves_everything_to_pymavlink() -> None:
    _, data = _telemetry(random.Random(9))
    (msg,) = MavlinkCodec(signing=SigningKey(bytes(32))).decode(data)
    assert msg.get_type() == "BAD_DATA"  # unsigned, on a link that signs


def _rate_target(rng: random.Random) -> tuple[Any, ...]:
    return (
        rng.randrange(2**32),
        rng.randrange(256),
        rng.randrange(256),
        rng.choice((0, 7, 128, 255)),
        [_value(rng) for _ in range(4)],
        _value(rng),
        _value(rng),
        _value(rng),
        rng.choice((0.0, 0.5, _value(rng))),
    )


def test_setpoint_frames_as_pymavlink_packs_it() -> None:
    rng = random.Random(11)
    for _ in range(3000):
        fields = _rate_target(rng)
        mine = mavlink.MAVLink_set_attitude_target_message(*fields)
        theirs = mavlink.MAVLink_set_attitude_target_message(*fields)
        codec = MavlinkCodec(rng.randrange(256), rng.randrange(256))
        codec.mav.seq = seq = rng.randrange(256)
        reference = mavlink.MAVLink(None, codec.mav.srcSystem, codec.mav.srcComponent)
        reference.seq = seq
        assert codec.encode(mine) == theirs.pack(reference)
        assert _comparable(mine) == _comparable(theirs)
        assert codec.mav.seq == (seq + 1) % 256
    zero = (0, 0, 0, 0, [0.0] * 4, 0.0, 0.0, 0.0, 0.0)  # every payload byte zero: one kept
    reference = mavlink.MAVLink(None, 255, 190)
    expected = mavlink.MAVLink_set_attitude_target_message(*zero).pack(reference)
    assert MavlinkCodec().encode(mavlink.MAVLink_set_attitude_target_message(*zero)) == expected


def test_a_signed_setpoint_is_packed_by_pymavlink() -> None:
    key = SigningKey(bytes(range(32)))
    fields = _rate_target(random.Random(13))
    data = MavlinkCodec(signing=key).encode(mavlink.MAVLink_set_attitude_target_message(*fields))
    (msg,) = MavlinkCodec(1, 1, signing=key).decode(data)
    assert data[2] & mavlink.MAVLINK_IFLAG_SIGNED and msg.get_type() == "SET_ATTITUDE_TARGET"
