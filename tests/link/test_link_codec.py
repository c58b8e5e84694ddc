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


def _signed_heartbeat(secret: bytes, timestamp: int, seq: int = 0) -> bytes:
    """A HEARTBEAT from system 1, component 1, signed with ``secret`` at ``timestamp``."""
    mav = mavlink.MAVLink(None, 1, 1)
    mav.seq = seq
    mav.signing.secret_key = secret
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = timestamp
    return bytes(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(mav))


@pytest.mark.parametrize("codec", ["mavdq", "mock"])
def test_a_forged_packet_from_the_future_does_not_lock_out_the_genuine_stream(
    codec: str,
) -> None:
    # pymavlink stores a stream's timestamp before it checks the signature: one forged
    # packet at 2^48 - 2 made every genuine packet of the stream after it a replay.
    from mavdq.link.signing import signing_timestamp
    from mavdq.sim.autopilot.codec import AutopilotCodec, SigningSetup

    key = bytes(range(32))
    now = signing_timestamp()
    if codec == "mavdq":
        receiver = MavlinkCodec(signing=SigningKey(key))
        decode = receiver.decode
    else:
        mock = AutopilotCodec(2, 1, SigningSetup(key, initial_timestamp=now))
        decode = mock.decode
    assert [m.get_type() for m in decode(_signed_heartbeat(key, now))] == ["HEARTBEAT"]
    (forged,) = decode(_signed_heartbeat(bytes(32), 2**48 - 2, seq=1))
    assert forged.get_type() == "BAD_DATA"
    for i in range(3):
        (genuine,) = decode(_signed_heartbeat(key, now + 100 + i, seq=2 + i))
        assert genuine.get_type() == "HEARTBEAT"


def test_a_replayed_or_stale_signed_packet_is_still_refused() -> None:
    from mavdq.link.signing import NEW_STREAM_BEHIND, signing_timestamp

    key = bytes(range(32))
    now = signing_timestamp()
    receiver = MavlinkCodec(signing=SigningKey(key))
    first = _signed_heartbeat(key, now)
    assert receiver.decode(first)[0].get_type() == "HEARTBEAT"
    assert receiver.decode(first)[0].get_type() == "BAD_DATA"  # the same packet again
    assert receiver.decode(_signed_heartbeat(key, now - 1, seq=1))[0].get_type() == "BAD_DATA"
    # a stream heard for the first time may start at most a minute behind our clock
    late = MavlinkCodec(signing=SigningKey(key))
    behind = late.mav.signing.timestamp - NEW_STREAM_BEHIND - 100
    assert late.decode(_signed_heartbeat(key, behind))[0].get_type() == "BAD_DATA"
    assert late.decode(_signed_heartbeat(key, now, seq=1))[0].get_type() == "HEARTBEAT"
    assert late.mav.signing.timestamp >= now  # a genuine packet moves our clock on
