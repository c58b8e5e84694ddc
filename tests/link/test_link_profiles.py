"""Autopilot profiles: mode decoding, setpoint encoding, and the flows against a peer."""

from __future__ import annotations

import asyncio
import math

import pytest
from link_peer import ACCEPTED, Linked
from pymavlink.dialects.v20 import all as mavlink

from mavdq.errors import UserError
from mavdq.link import (
    ArduPilotProfile,
    LinkError,
    LinkSettings,
    MavlinkCodec,
    Px4Profile,
    profile_for,
)
from mavdq.link.profiles import RATE_SETPOINT_TYPE_MASK, px4_custom_mode, px4_main_sub

CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def heartbeat(
    custom_mode: int, base_mode: int = CUSTOM, autopilot: int = mavlink.MAV_AUTOPILOT_PX4
) -> object:
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, autopilot, base_mode, custom_mode, 3, 3
    )


# --- choosing ------------------------------------------------------------------------


def test_profile_follows_heartbeat_autopilot_unless_forced(settings: LinkSettings) -> None:
    assert isinstance(profile_for(mavlink.MAV_AUTOPILOT_PX4, settings), Px4Profile)
    assert isinstance(profile_for(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, settings), ArduPilotProfile)
    assert isinstance(
        profile_for(mavlink.MAV_AUTOPILOT_PX4, settings, forced="ardupilot"), ArduPilotProfile
    )
    with pytest.raises(
        UserError,
        match=r"MAV_AUTOPILOT_GENERIC \(0\) has no mavdq profile; pass --autopilot px4\|ardupilot",
    ):
        profile_for(mavlink.MAV_AUTOPILOT_GENERIC, settings)
    with pytest.raises(UserError, match="--autopilot 'inav'"):
        profile_for(mavlink.MAV_AUTOPILOT_PX4, settings, forced="inav")


def test_tilt_compensation_and_takeoff_ownership(settings: LinkSettings) -> None:
    assert Px4Profile(settings).tilt_compensation_by_controller is True
    assert ArduPilotProfile(settings).tilt_compensation_by_controller is False
    assert Px4Profile.takeoff_by_autopilot is False
    assert ArduPilotProfile.takeoff_by_autopilot is True


# --- mode decoding -------------------------------------------------------------------


def test_px4_custom_mode_packing() -> None:
    assert px4_custom_mode(6) == 6 << 16 == 393216
    assert px4_custom_mode(4, 6) == 0x06040000
    assert px4_main_sub(0x06040000) == (4, 6)


@pytest.mark.parametrize(
    ("custom_mode", "name", "offboard"),
    [
        (px4_custom_mode(6), "OFFBOARD", True),
        (px4_custom_mode(3), "POSCTL", False),
        (px4_custom_mode(4, 3), "AUTO.LOITER", False),
        (px4_custom_mode(4, 6), "AUTO.LAND", False),
        (px4_custom_mode(4, 2), "AUTO.TAKEOFF", False),
        (px4_custom_mode(7), "STABILIZED", False),
        (px4_custom_mode(42), "MAIN_42", False),
    ],
)
def test_px4_modes(settings: LinkSettings, custom_mode: int, name: str, offboard: bool) -> None:
    profile = Px4Profile(settings)
    assert profile.decode_mode(heartbeat(custom_mode)) == name
    assert profile.is_offboard_mode(heartbeat(custom_mode)) is offboard


def test_px4_without_custom_mode_flag_is_not_offboard(settings: LinkSettings) -> None:
    profile = Px4Profile(settings)
    hb = heartbeat(px4_custom_mode(6), base_mode=0)
    assert profile.decode_mode(hb) == "UNKNOWN(base_mode=0)"
    assert not profile.is_offboard_mode(hb)


@pytest.mark.parametrize(
    ("custom_mode", "name", "offboard"),
    [
        (0, "STABILIZE", False),
        (4, "GUIDED", True),
        (20, "GUIDED_NOGPS", True),
        (9, "LAND", False),
        (5, "LOITER", False),
        (99, "MODE_99", False),
    ],
)
def test_ardupilot_copter_modes(
    settings: LinkSettings, custom_mode: int, name: str, offboard: bool
) -> None:
    profile = ArduPilotProfile(settings)
    hb = heartbeat(custom_mode, autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert profile.decode_mode(hb) == name
    assert profile.is_offboard_mode(hb) is offboard


# --- setpoint encoding ---------------------------------------------------------------


@pytest.mark.parametrize("profile_type", [Px4Profile, ArduPilotProfile])
def test_rate_setpoint_is_body_rates_with_attitude_ignored(
    settings: LinkSettings, profile_type: type
) -> None:
    msg = profile_type(settings).encode_rate_setpoint(
        (0.1, -0.2, 0.3), 0.55, target_system=1, target_component=1, time_boot_ms=1234
    )
    decoded = MavlinkCodec(1, 1).decode(MavlinkCodec().encode(msg))[0]  # over the wire and back
    assert decoded.get_type() == "SET_ATTITUDE_TARGET"
    assert decoded.type_mask == RATE_SETPOINT_TYPE_MASK == 128
    assert decoded.type_mask & 0b0100_0111 == 0  # all three rates and the thrust are used
    assert (decoded.target_system, decoded.target_component, decoded.time_boot_ms) == (1, 1, 1234)
    assert (
        decoded.body_roll_rate,
        decoded.body_pitch_rate,
        decoded.body_yaw_rate,
    ) == pytest.approx((0.1, -0.2, 0.3))
    assert decoded.thrust == pytest.approx(0.55)
    assert math.isclose(sum(q * q for q in decoded.q), 1.0)


@pytest.mark.parametrize(("thrust", "sent"), [(-0.3, 0.0), (0.0, 0.0), (1.0, 1.0), (1.7, 1.0)])
def test_thrust_is_held_in_zero_to_one(settings: LinkSettings, thrust: float, sent: float) -> None:
    msg = Px4Profile(settings).encode_rate_setpoint(
        (0, 0, 0), thrust, target_system=1, target_component=1
    )
    assert msg.thrust == sent


@pytest.mark.parametrize(("rates", "thrust"), [((math.nan, 0, 0), 0.5), ((0, 0, 0), math.inf)])
def test_non_finite_setpoints_never_reach_the_vehicle(
    settings: LinkSettings, rates: tuple, thrust: float
) -> None:
    with pytest.raises(ValueError, match="finite"):
        Px4Profile(settings).encode_rate_setpoint(
            rates, thrust, target_system=1, target_component=1
        )


# --- PX4 flows -----------------------------------------------------------------------


async def test_px4_offboard_waits_for_the_setpoint_stream(
    px4: Linked, settings: LinkSettings
) -> None:
    profile = Px4Profile(settings)
    ready = asyncio.Event()
    px4.peer.commands[mavlink.MAV_CMD_DO_SET_MODE] = lambda msg: [
        ACCEPTED,
        ACCEPTED,
    ]  # PX4 acks twice
    entering = asyncio.create_task(profile.enter_offboard(px4.endpoint, ready))
    await asyncio.sleep(0.1)
    assert px4.peer.of_type("COMMAND_LONG") == []  # nothing asked before the stream runs
    ready.set()
    await asyncio.wait_for(entering, 2.0)
    sent = px4.peer.of_type("COMMAND_LONG")[-1]
    assert (sent.command, sent.param1, sent.param2, sent.param3) == (
        mavlink.MAV_CMD_DO_SET_MODE,
        CUSTOM,
        6.0,
        0.0,
    )
    assert profile.is_offboard_mode(px4.endpoint.target_heartbeat[0])


async def test_px4_offboard_without_stream_is_refused(px4: Linked, settings: LinkSettings) -> None:
    with pytest.raises(LinkError, match="PX4 arms in OFFBOARD only with them"):
        await Px4Profile(settings).enter_offboard(px4.endpoint, asyncio.Event())
    assert px4.peer.of_type("COMMAND_LONG") == []


async def test_px4_mode_accepted_but_not_shown_says_what_heartbeat_shows(
    px4: Linked, settings: LinkSettings
) -> None:
    def accept_but_stay(msg: object) -> list[int]:
        px4.peer.write(
            px4.peer.pack(
                mavlink.MAVLink_command_ack_message(msg.command, ACCEPTED, 0, 0, 255, 190)
            )
        )
        return []  # the peer's own mode switch never happens

    px4.peer.custom_mode = px4_custom_mode(3)
    px4.peer.heartbeat()
    px4.peer.commands[mavlink.MAV_CMD_DO_SET_MODE] = accept_but_stay
    ready = asyncio.Event()
    ready.set()
    with pytest.raises(
        LinkError,
        match=r"OFFBOARD accepted but not shown by HEARTBEAT within 1 s \(mode POSCTL, disarmed\)",
    ):
        await Px4Profile(settings).enter_offboard(px4.endpoint, ready)


async def test_px4_arm_land_and_no_autopilot_takeoff(px4: Linked, settings: LinkSettings) -> None:
    profile = Px4Profile(settings)
    await profile.arm(px4.endpoint)
    assert px4.peer.of_type("COMMAND_LONG")[-1].param1 == 1.0
    await profile.land(px4.endpoint)
    assert px4.peer.of_type("COMMAND_LONG")[-1].command == mavlink.MAV_CMD_NAV_LAND
    assert profile.decode_mode(px4.endpoint.target_heartbeat[0]) == "AUTO.LAND"
    with pytest.raises(LinkError, match="flown by mavdq's controller"):
        await profile.takeoff(px4.endpoint, 1.0)


@pytest.mark.parametrize(("value", "fix"), [(1.0, None), (0.3, None), (0.0, 0.3), (30.0, 5.0)])
async def test_px4_offboard_loss_timeout_check(
    px4: Linked, settings: LinkSettings, value: float, fix: float | None
) -> None:
    px4.peer.set_param("COM_OF_LOSS_T", value, mavlink.MAV_PARAM_TYPE_REAL32)
    profile = Px4Profile(settings)
    problems = await profile.check_params(px4.endpoint)
    if fix is None:
        assert problems == []
        return
    (problem,) = problems
    assert (problem.name, problem.fix_value) == ("COM_OF_LOSS_T", fix)
    assert f"set COM_OF_LOSS_T={fix:g} or pass --set-params" in problem.message
    await profile.fix_params(px4.endpoint, problems)
    assert px4.peer.param_value("COM_OF_LOSS_T") == pytest.approx(fix)
    assert await profile.check_params(px4.endpoint) == []


# --- ArduPilot flows -----------------------------------------------------------------


async def test_ardupilot_guided_arm_takeoff_land(ardupilot: Linked, settings: LinkSettings) -> None:
    profile = ArduPilotProfile(settings)
    await profile.enter_offboard(ardupilot.endpoint, asyncio.Event())  # no stream needed
    mode_cmd = ardupilot.peer.of_type("COMMAND_LONG")[-1]
    assert (mode_cmd.command, mode_cmd.param1, mode_cmd.param2) == (
        mavlink.MAV_CMD_DO_SET_MODE,
        CUSTOM,
        4.0,
    )
    assert profile.decode_mode(ardupilot.endpoint.target_heartbeat[0]) == "GUIDED"
    await profile.arm(ardupilot.endpoint)
    assert ardupilot.endpoint.target_heartbeat[0].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    await profile.takeoff(ardupilot.endpoint, 1.5)
    takeoff = ardupilot.peer.of_type("COMMAND_LONG")[-1]
    assert (takeoff.command, takeoff.param3, takeoff.param7) == (
        mavlink.MAV_CMD_NAV_TAKEOFF,
        0.0,
        1.5,
    )
    await profile.land(ardupilot.endpoint)
    assert profile.decode_mode(ardupilot.endpoint.target_heartbeat[0]) == "LAND"


@pytest.mark.parametrize(("value", "fix"), [(0, 8), (1, 9), (8, None), (13, None)])
async def test_ardupilot_needs_thrust_as_thrust(
    ardupilot: Linked, settings: LinkSettings, value: int, fix: int | None
) -> None:
    ardupilot.peer.set_param("GUID_OPTIONS", value, mavlink.MAV_PARAM_TYPE_INT32)
    ardupilot.peer.set_param("GUID_TIMEOUT", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)
    profile = ArduPilotProfile(settings)
    problems = await profile.check_params(ardupilot.endpoint)
    if fix is None:
        assert problems == []
        return
    (problem,) = problems
    assert problem.fix_value == fix
    assert (
        f"set GUID_OPTIONS={fix} (bit 3, 'SetAttitudeTarget interprets Thrust As "
        "Thrust') or pass --set-params"
    ) in problem.message
    await profile.fix_params(ardupilot.endpoint, problems)
    assert ardupilot.peer.param_value("GUID_OPTIONS") == fix
    assert await profile.check_params(ardupilot.endpoint) == []


@pytest.mark.parametrize(("timeout", "fix"), [(3.0, 1.0), (0.05, 0.2), (0.5, None), (1.0, None)])
async def test_ardupilot_guided_timeout_within_bounds(
    ardupilot: Linked, settings: LinkSettings, timeout: float, fix: float | None
) -> None:
    """GUID_TIMEOUT is how long GUIDED flies the last body rates after setpoints stop."""
    ardupilot.peer.set_param("GUID_OPTIONS", 8, mavlink.MAV_PARAM_TYPE_INT32)
    ardupilot.peer.set_param("GUID_TIMEOUT", timeout, mavlink.MAV_PARAM_TYPE_REAL32)
    profile = ArduPilotProfile(settings)
    problems = await profile.check_params(ardupilot.endpoint)
    if fix is None:
        assert problems == []
        return
    (problem,) = problems
    assert (problem.name, problem.fix_value) == ("GUID_TIMEOUT", fix)
    assert f"set GUID_TIMEOUT={fix:g} or pass --set-params" in problem.message
    await profile.fix_params(ardupilot.endpoint, problems)
    assert ardupilot.peer.param_value("GUID_TIMEOUT") == pytest.approx(fix)
    assert await profile.check_params(ardupilot.endpoint) == []
