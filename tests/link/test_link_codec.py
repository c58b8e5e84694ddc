"""Framing: sequence numbers, MAVLink 2, and signing keyed in one place."""

from __future__ import annotations

import os

import pytest
from pymavlink.dialects.v20 import all as mavlink

from mavdq.link import MavlinkCodec, SigningKey
from mavdq.link.codec import _crc_mcrf4xx_binascii, crc_mcrf4xx


def heartbeat() -> mavlink.MAVLink_heartbeat_message:
    return mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)


@pytest.mark.parametrize("length", [0, 1, 7, 40, 255])
def test_crc_matches_pymavlink_x25(length: int) -> None:
    data = os.urandom(length)
    assert crc_mcrf4xx(data) == mavlink._x25crc_slow(data).crc
    assert _crc_mcrf4xx_binascii(data) == mavlink._x25crc_slow(data).crc  # the fallback


def test_sequence_advances_per_encoded_packet_and_wraps() -> None:
    codec = MavlinkCodec()
    codec.mav.seq = 254
    packets = [codec.encode(heartbeat()) for _ in range(3)]
    decoded = MavlinkCodec(1, 1).decode(b"".join(packets))
    assert [m.get_seq() for m in decoded] == [254, 255, 0]
    assert all(p[0] == 0xFD for p in packets)  # MAVLink 2 framing


def test_partial_packets_wait_for_the_rest() -> None:
    data = MavlinkCodec().encode(heartbeat())
    receiver = MavlinkCodec(1, 1)
    assert receiver.decode(data[:4]) == []
    (msg,) = receiver.decode(data[4:])
    assert msg.get_type() == "HEARTBEAT"


def test_signed_link_accepts_its_key_and_rejects_others() -> None:
    key = SigningKey(bytes(range(32)), link_id=3)
    sender, receiver = MavlinkCodec(signing=key), MavlinkCodec(1, 1, signing=key)
    signed = sender.encode(heartbeat())
    assert signed[2] & mavlink.MAVLINK_IFLAG_SIGNED and sender.signing
    (msg,) = receiver.decode(signed)
    assert msg.get_type() == "HEARTBEAT"
    assert (
        receiver.decode(MavlinkCodec().encode(heartbeat()))[0].get_type() == "BAD_DATA"
    )  # unsigned
    other = MavlinkCodec(signing=SigningKey(bytes(32)))
    assert receiver.decode(other.encode(heartbeat()))[0].get_type() == "BAD_DATA"  # wrong key


def test_signing_keys_are_checked() -> None:
    with pytest.raises(ValueError, match="32 bytes"):
        SigningKey(b"short")
    with pytest.raises(ValueError, match="link_id"):
        SigningKey(bytes(32), link_id=256)
