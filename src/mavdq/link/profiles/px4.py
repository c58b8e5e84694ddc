"""PX4: OFFBOARD over MAVLink, custom modes packed in HEARTBEAT.custom_mode."""

from __future__ import annotations

import asyncio

from mavdq.link.codec import mavlink
from mavdq.link.endpoint import MavlinkEndpoint
from mavdq.link.errors import LinkError
from mavdq.link.params import ParamEncoding
from mavdq.link.profiles.base import AutopilotProfile, ModeSource, ParamProblem
from mavdq.link.settings import LinkSettings

# PX4 src/modules/commander/px4_custom_mode.h: union px4_custom_mode
# { uint16_t reserved; uint8_t main_mode; uint8_t sub_mode; } -> bits 16-23 main, 24-31 sub.
PX4_MAIN_MODES: dict[int, str] = {
    1: "MANUAL",
    2: "ALTCTL",
    3: "POSCTL",
    4: "AUTO",
    5: "ACRO",
    6: "OFFBOARD",
    7: "STABILIZED",
    8: "RATTITUDE",  # PX4_CUSTOM_MAIN_MODE_RATTITUDE_LEGACY
    9: "SIMPLE",
    10: "TERMINATION",
}
PX4_AUTO_SUB_MODES: dict[int, str] = {
    1: "READY",
    2: "TAKEOFF",
    3: "LOITER",
    4: "MISSION",
    5: "RTL",
    6: "LAND",
    7: "RTGS",  # PX4_CUSTOM_SUB_MODE_AUTO_RESERVED_DO_NOT_USE since 2020
    8: "FOLLOW_TARGET",
    9: "PRECLAND",
    10: "VTOL_TAKEOFF",
}
PX4_MAIN_MODE_OFFBOARD = 6
PX4_MAIN_MODE_AUTO = 4
PX4_AUTO_SUB_MODE_LAND = 6


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """HEARTBEAT.custom_mode for a PX4 main/sub mode (px4_custom_mode.h)."""
    return ((main_mode & 0xFF) << 16) | ((sub_mode & 0xFF) << 24)


def px4_main_sub(custom_mode: int) -> tuple[int, int]:
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


class Px4Profile(AutopilotProfile):
    name = "px4"
    autopilot = mavlink.MAV_AUTOPILOT_PX4
    # PX4 copies integer bytes into param_value (mavlink_parameters.cpp send_param).
    param_encoding = ParamEncoding.BYTEWISE
    # PX4 maps thrust t to body thrust -t with no tilt boost (mavlink_receiver.cpp
    # fill_thrust: thrust_body[2] = -thrust), so mavdq compensates tilt itself.
    tilt_compensation_by_controller = True
    takeoff_by_autopilot = False

    def decode_mode(self, heartbeat: ModeSource) -> str:
        if not heartbeat.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return f"UNKNOWN(base_mode={heartbeat.base_mode})"
        main, sub = px4_main_sub(heartbeat.custom_mode)
        name = PX4_MAIN_MODES.get(main, f"MAIN_{main}")
        if main == PX4_MAIN_MODE_AUTO:
            return f"AUTO.{PX4_AUTO_SUB_MODES.get(sub, f'SUB_{sub}')}"
        return name

    offboard_mode_name = "OFFBOARD"

    def is_offboard_mode(self, heartbeat: ModeSource) -> bool:
        return self._offboard(heartbeat.custom_mode) and bool(
            heartbeat.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        )

    @staticmethod
    def _offboard(custom_mode: int) -> bool:
        return px4_main_sub(custom_mode)[0] == PX4_MAIN_MODE_OFFBOARD

    async def enter_offboard(
        self, endpoint: MavlinkEndpoint, setpoint_stream_ready: asyncio.Event
    ) -> None:
        """Wait for the setpoint stream, then DO_SET_MODE(CUSTOM_MODE_ENABLED, main 6).

        PX4 keeps OFFBOARD only while setpoints are younger than COM_OF_LOSS_T, so the
        stream must run first. PX4 src/modules/commander/Commander.cpp (DO_SET_MODE:
        param1 base mode, param2 custom main mode, param3 sub mode).
        """
        limit = self.settings.setpoint_stream_timeout_s
        try:
            await asyncio.wait_for(setpoint_stream_ready.wait(), limit)
        except TimeoutError:
            raise LinkError(
                f"px4: setpoints were not streaming within {limit:g} s; "
                "PX4 arms in OFFBOARD only with them"
            ) from None

        # CURRENT_MODE (development.xml) reports a switch before the 1 Hz HEARTBEAT;
        # both carry the same custom_mode.
        await self._command_until(
            endpoint,
            mavlink.MAV_CMD_DO_SET_MODE,
            (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_OFFBOARD, 0),
            lambda msg: self._offboard(msg.custom_mode),
            "OFFBOARD",
            watch=("HEARTBEAT", "CURRENT_MODE"),
        )

    async def land(self, endpoint: MavlinkEndpoint) -> None:
        """MAV_CMD_NAV_LAND: PX4 switches to AUTO.LAND (Commander.cpp VEHICLE_CMD_NAV_LAND)."""
        land_mode = px4_custom_mode(PX4_MAIN_MODE_AUTO, PX4_AUTO_SUB_MODE_LAND)
        await self._command_until(
            endpoint,
            mavlink.MAV_CMD_NAV_LAND,
            (),
            lambda msg: msg.custom_mode == land_mode,
            "AUTO.LAND",
            watch=("HEARTBEAT", "CURRENT_MODE"),
        )

    async def check_params(self, endpoint: MavlinkEndpoint) -> list[ParamProblem]:
        """COM_OF_LOSS_T within the configured bounds (:func:`offboard_loss_problem`)."""
        value = (await self.params(endpoint).get(COM_OF_LOSS_T)).value
        problem = offboard_loss_problem(value, self.settings)
        return [] if problem is None else [problem]

    async def resume_problems(self, endpoint: MavlinkEndpoint) -> list[ParamProblem]:
        """COM_OBL_RC_ACT must be 5 (Hold). Its default, 0, falls back to POSCTL (PX4
        failsafe.cpp ``fromOffboardLossActParam``), which looks exactly like a pilot's
        POSCTL, so mavdq never resumes from it (mavdq.service.link_watch); Return and Land
        are the autopilot's own way home."""
        value = int((await self.params(endpoint).get(COM_OBL_RC_ACT)).value)
        if value == OFFBOARD_LOSS_HOLD:
            return []
        return [
            ParamProblem(
                COM_OBL_RC_ACT,
                value,
                OFFBOARD_LOSS_HOLD,
                f"--resume: COM_OBL_RC_ACT is {value}, and after a link loss PX4 would not "
                "be in a mode mavdq resumes from (its Position fallback looks like a "
                f"pilot's POSCTL): set COM_OBL_RC_ACT={OFFBOARD_LOSS_HOLD} (Hold) or pass "
                "--set-params",
            )
        ]


COM_OF_LOSS_T = "COM_OF_LOSS_T"
COM_OBL_RC_ACT = "COM_OBL_RC_ACT"
OFFBOARD_LOSS_HOLD = 5
"""COM_OBL_RC_ACT's Hold (PX4 commander_params.c): the link-loss mode --resume resumes from"""


def offboard_loss_problem(value: float, settings: LinkSettings) -> ParamProblem | None:
    """COM_OF_LOSS_T outside ``link.px4``'s bounds, and the value that fixes it.

    PX4 src/modules/commander/commander_params.c: COM_OF_LOSS_T, seconds, default
    1.0, range 0..60: offboard is lost when the newest setpoint is older. Whatever
    carries the parameter (mavdq's link or MAVSDK's) asks this one rule.
    """
    low = settings.px4.offboard_loss_timeout_min_s
    high = settings.px4.offboard_loss_timeout_max_s
    if low <= value <= high:
        return None
    fix = low if value < low else high
    return ParamProblem(
        COM_OF_LOSS_T,
        value,
        fix,
        f"COM_OF_LOSS_T is {value:g} s, expected {low:g}..{high:g} s: "
        f"set COM_OF_LOSS_T={fix:g} or pass --set-params",
    )
