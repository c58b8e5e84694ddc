"""The mock's own MAVLink framing must give exactly pymavlink's bytes, and parse like it."""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot import build_autopilot, telemetry
from mavdq.sim.autopilot.codec import AutopilotCodec, FramePlan, SigningSetup
from mavdq.sim.autopilot.streams import STREAMABLE


def _reference_pack(msg: Any, seq: int) -> bytes:
    ref = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    ref.seq = seq
    return bytes(msg.pack(ref))


SAMPLES = [
    mavlink.MAVLink_attitude_message(1234, 0.1, -0.2, 3.0, 0.01, 0.0, -0.5),
    mavlink.MAVLink_attitude_quaternion_message(5, 1, 0, 0, 0, 0.1, 0.2, 0.3, (0, 0, 0, 0)),
    mavlink.MAVLink_local_position_ned_message(10, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # all zero
    mavlink.MAVLink_statustext_message(2, b"Arming denied"),
    mavlink.MAVLink_heartbeat_message(2, 12, 29, (3 << 24) | (4 << 16), 3, 3),
    mavlink.MAVLink_param_value_message(b"COM_OF_LOSS_T", 1.0, 9, 10, 0),
    mavlink.MAVLink_command_ack_message(400, 1, 0, 0, 255, 190),
    mavlink.MAVLink_current_mode_message(0, 6 << 16, 6 << 16),
    mavlink.MAVLink_autopilot_version_message(
        1 << 13, 0x010F00FF, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 7, [0] * 18
    ),
]


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: m.get_type())
def test_fast_encode_is_byte_identical_to_pymavlink(msg: Any) -> None:
    codec = AutopilotCodec()
    codec.mav.seq = 250
    assert codec.encode(msg) == _reference_pack(msg, 250)
    assert codec.mav.seq == 251


def test_every_streamed_message_encodes_like_pymavlink_and_decodes() -> None:
    """All builders of both flavours, through the fast path, after the estimator is ready."""
    built: set[int] = set()
    for flavour in ("px4", "ardupilot"):
        autopilot = build_autopilot(flavour, scenario="calm")
        built |= set(autopilot._builders)
        autopilot.advance(autopilot.fcfg.estimator_ready_s + 0.1)
        parser = mavlink.MAVLink(None)
        for msg_id, builder in autopilot._builders.items():
            msg = builder()
            if msg is None:
                continue
            seq = autopilot.codec.mav.seq
            data = autopilot.codec.encode(msg)
            assert data == _reference_pack(msg, seq), mavlink.mavlink_map[msg_id].msgname
            (decoded,) = parser.parse_buffer(data)
            assert decoded.get_msgId() == msg_id
    assert built == set(STREAMABLE.values())  # each flavour its own estimator report


@pytest.mark.parametrize(
    "plan, values",
    [
        (telemetry.ATTITUDE, (1234, 0.1, -0.2, 3.0, 0.01, 0.0, -0.5)),
        (telemetry.ATTITUDE, (1234, 0.1, -0.2, 3.0, 0.01, 0.5, 0.0)),  # trailing zeros cut
        (telemetry.LOCAL_POSITION_NED, (10, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),  # all but t zero
        (telemetry.LOCAL_POSITION_NED, (0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),  # all zero: 1 byte
        (telemetry.LOCAL_POSITION_NED, (2**32 - 1, 1.5, -2.5, -3.0, 0.1, 0.2, -0.3)),
    ],
)
def test_framing_from_values_is_byte_identical_to_pymavlink(plan: Any, values: tuple) -> None:
    codec = AutopilotCodec()
    codec.mav.seq = 255
    assert codec.encode_values(plan, values) == _reference_pack(plan.message(*values), 255)
    assert codec.mav.seq == 0


def test_framing_from_values_signs_when_signing_is_on() -> None:
    codec = AutopilotCodec(signing=SigningSetup(bytes(range(32)), initial_timestamp=5))
    data = codec.encode_values(telemetry.ATTITUDE, (1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
    receiver = mavlink.MAVLink(None)
    receiver.signing.secret_key = bytes(range(32))
    (msg,) = receiver.parse_buffer(data)
    assert msg.get_type() == "ATTITUDE" and data[2] & mavlink.MAVLINK_IFLAG_SIGNED


def test_frame_plans_refuse_messages_whose_wire_order_differs() -> None:
    with pytest.raises(ValueError, match="wire order"):
        FramePlan.for_message(mavlink.MAVLink_attitude_target_message)  # q[4] is an array


def test_streamed_frames_are_the_builders_messages() -> None:
    """ATTITUDE and LOCAL_POSITION_NED skip the message object: same bytes either way."""
    for flavour in ("px4", "ardupilot"):
        autopilot = build_autopilot(flavour, scenario="noisy")
        autopilot.advance(autopilot.fcfg.estimator_ready_s + 0.5)
        for msg_id, framer in autopilot._framers.items():
            seq = autopilot.codec.mav.seq
            data = framer()
            assert data == _reference_pack(autopilot._builders[msg_id](), seq)


def _attitude_target_frame(client: Any, thrust: float = 0.55) -> bytes:
    return bytes(
        client.set_attitude_target_encode(123, 1, 1, 128, [1, 0, 0, 0], 0.1, 0.2, 0.3, thrust).pack(
            client
        )
    )


def test_fast_attitude_target_decode_agrees_with_pymavlink() -> None:
    client = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    frame = _attitude_target_frame(client)
    (fast,) = AutopilotCodec().decode(frame)
    (ref,) = mavlink.MAVLink(None).parse_buffer(frame)
    for name in ("time_boot_ms", "body_roll_rate", "body_pitch_rate", "body_yaw_rate", "thrust"):
        assert getattr(fast, name) == getattr(ref, name)
    assert list(fast.q) == list(ref.q)
    assert (fast.target_system, fast.target_component, fast.type_mask) == (1, 1, 128)
    assert (fast.get_srcSystem(), fast.get_srcComponent()) == (255, 190)


def test_corrupt_or_split_frames_fall_back_to_pymavlink() -> None:
    client = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    frame = bytearray(_attitude_target_frame(client))
    frame[12] ^= 0xFF  # payload byte: CRC no longer matches
    codec = AutopilotCodec()
    # pymavlink reports it as BAD_DATA, which the autopilot ignores
    assert [m.get_type() for m in codec.decode(bytes(frame))] == ["BAD_DATA"]
    good = _attitude_target_frame(client, thrust=0.7)
    assert codec.decode(good[:9]) == []
    (msg,) = codec.decode(good[9:])  # the rest completes the frame in pymavlink's buffer
    assert msg.get_type() == "SET_ATTITUDE_TARGET" and abs(msg.thrust - 0.7) < 1e-6


def test_signing_uses_pymavlink_and_rejects_unsigned_input() -> None:
    secret = bytes(range(32))
    codec = AutopilotCodec(signing=SigningSetup(secret, link_id=1, initial_timestamp=1000))
    data = codec.encode(SAMPLES[0])
    assert data[2] & mavlink.MAVLINK_IFLAG_SIGNED
    receiver = mavlink.MAVLink(None)
    receiver.signing.secret_key = secret
    (msg,) = receiver.parse_buffer(data)
    assert msg.get_type() == "ATTITUDE"
    unsigned = _attitude_target_frame(mavlink.MAVLink(None, srcSystem=255, srcComponent=190))
    assert [m.get_type() for m in codec.decode(unsigned)] != ["SET_ATTITUDE_TARGET"]
    with pytest.raises(ValueError, match="32 bytes"):
        AutopilotCodec(signing=SigningSetup(b"short"))


def test_a_stream_split_off_frame_boundaries_decodes_and_keeps_no_parsed_bytes() -> None:
    """TCP and serial reads rarely end on a frame: every message still comes out once,
    and the parser holds only the unparsed tail (pymavlink alone would keep it all)."""
    client = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    frames = [
        bytes(client.command_long_encode(1, 1, 511, 0, 30, 10000, 0, 0, 0, 0, i).pack(client))
        for i in range(400)
    ]
    stream = b"".join(frames)
    codec = AutopilotCodec()
    decoded = []
    for start in range(0, len(stream), 37):  # 37-byte reads: never on a 41-byte boundary
        decoded += codec.decode(stream[start : start + 37])
        assert len(codec.mav.buf) < 300, len(codec.mav.buf)
    assert [m.param7 for m in decoded] == [float(i) for i in range(400)]
