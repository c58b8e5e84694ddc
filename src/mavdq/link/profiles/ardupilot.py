"""ArduPilot Copter: GUIDED / GUIDED_NOGPS, body-rate SET_ATTITUDE_TARGET with thrust-as-thrust."""

from __future__ import annotations

import asyncio

from mavdq.link.codec import mavlink
from mavdq.link.endpoint import MavlinkEndpoint
from mavdq.link.params import ParamEncoding
from mavdq.link.profiles.base import AutopilotProfile, ModeSource, ParamProblem

# ArduCopter/mode.h: enum class Mode::Number (HEARTBEAT.custom_mode).
COPTER_MODES: dict[int, str] = {
    0: "STABILIZE",
    1: "ACRO",
    2: "ALT_HOLD",
    3: "AUTO",
    4: "GUIDED",
    5: "LOITER",
    6: "RTL",
    7: "CIRCLE",
    9: "LAND",
    11: "DRIFT",
    13: "SPORT",
    14: "FLIP",
    15: "AUTOTUNE",
    16: "POSHOLD",
    17: "BRAKE",
    18: "THROW",
    19: "AVOID_ADSB",
    20: "GUIDED_NOGPS",
    21: "SMART_RTL",
    22: "FLOWHOLD",
    23: "FOLLOW",
    24: "ZIGZAG",
    25: "SYSTEMID",
    26: "AUTOROTATE",
    27: "AUTO_RTL",
    28: "TURTLE",
}
COPTER_MODE_NUMBERS = {name: number for number, name in COPTER_MODES.items()}
GUIDED_MODES = (COPTER_MODE_NUMBERS["GUIDED"], COPTER_MODE_NUMBERS["GUIDED_NOGPS"])  # 4, 20

# ArduCopter/Parameters.cpp GUID_OPTIONS @Bitmask 3: "SetAttitudeTarget interprets
# Thrust As Thrust". Without it GCS_MAVLink_Copter.cpp handle_message_set_attitude_target
# reads thrust as a climb rate (0.5 = hold, 0/1 = full WPNAV descent/climb speed).
GUID_OPTIONS_THRUST_AS_THRUST = 1 << 3


class ArduPilotProfile(AutopilotProfile):
    name = "ardupilot"
    autopilot = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    # ArduPilot casts numerically (GCS_Param.cpp: cast_to_float / user_set_value).
    param_encoding = ParamEncoding.C_CAST
    # With thrust-as-thrust ArduPilot applies its own angle boost to the thrust
    # (DESIGN §7, measured on SITL), so mavdq must not divide by cos φ cos θ again.
    tilt_compensation_by_controller = False
    takeoff_by_autopilot = True

    def decode_mode(self, heartbeat: ModeSource) -> str:
        return COPTER_MODES.get(heartbeat.custom_mode, f"MODE_{heartbeat.custom_mode}")

    @property
    def offboard_mode_name(self) -> str:
        return self.settings.ardupilot.guided_mode

    def is_offboard_mode(self, heartbeat: ModeSource) -> bool:
        # Both take SET_ATTITUDE_TARGET: ModeGuidedNoGPS derives from ModeGuided.
        return heartbeat.custom_mode in GUIDED_MODES

    async def arm(self, endpoint: MavlinkEndpoint) -> None:
        """Arm, then wait out the arming delay (``link.ardupilot.arming_delay_s``: after
        arming, ArduCopter's motors.cpp keeps the motor interlock off ARMING_DELAY_SEC).
        A take-off started at once climbs its reference while the motors stand still,
        and the error it builds is flown off when they start (0.34 m on the mock's
        hover). The spool-up that follows starts with the first thrust (MOT_SPOOL_TIME,
        0.5 s by default), before a shaped take-off has moved."""
        await super().arm(endpoint)
        await asyncio.sleep(self.settings.ardupilot.arming_delay_s)

    async def enter_offboard(
        self, endpoint: MavlinkEndpoint, setpoint_stream_ready: asyncio.Event
    ) -> None:
        """DO_SET_MODE(CUSTOM_MODE_ENABLED, GUIDED or GUIDED_NOGPS); no stream needed first.

        libraries/GCS_MAVLink/GCS_Common.cpp handle_command_do_set_mode: param1 base
        mode, param2 custom mode.
        """
        mode = COPTER_MODE_NUMBERS[self.settings.ardupilot.guided_mode]
        await self._set_mode(endpoint, mode)

    async def takeoff(self, endpoint: MavlinkEndpoint, height_m: float) -> None:
        """MAV_CMD_NAV_TAKEOFF in GUIDED, armed: param7 altitude in metres.

        ArduCopter/GCS_Mavlink.cpp: ``do_user_takeoff(param7 * 100, is_zero(param3))``
        (param3 = 0: the autopilot holds position while it climbs).
        """
        await self.commands(endpoint).long(
            mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(height_m))
        )

    async def land(self, endpoint: MavlinkEndpoint) -> None:
        """LAND mode (ArduCopter/mode.h LAND = 9), confirmed by HEARTBEAT."""
        await self._set_mode(endpoint, COPTER_MODE_NUMBERS["LAND"])

    async def _set_mode(self, endpoint: MavlinkEndpoint, mode: int) -> None:
        await self._command_until(
            endpoint,
            mavlink.MAV_CMD_DO_SET_MODE,
            (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode),
            lambda hb: hb.custom_mode == mode,
            COPTER_MODES[mode],
        )

    async def check_params(self, endpoint: MavlinkEndpoint) -> list[ParamProblem]:
        """GUID_OPTIONS bit 3 (thrust means thrust) and GUID_TIMEOUT within bounds."""
        problems = []
        client = self.params(endpoint)
        value = int((await client.get("GUID_OPTIONS")).value)
        if not value & GUID_OPTIONS_THRUST_AS_THRUST:
            fix = value | GUID_OPTIONS_THRUST_AS_THRUST
            problems.append(
                ParamProblem(
                    "GUID_OPTIONS",
                    value,
                    fix,
                    f"GUID_OPTIONS is {value}, so ArduPilot reads thrust as a climb rate: set "
                    f"GUID_OPTIONS={fix} (bit 3, 'SetAttitudeTarget interprets Thrust As "
                    "Thrust') or pass --set-params",
                )
            )
        # ArduCopter/Parameters.cpp GUID_TIMEOUT (s, 0.1..5, default 3): in angle and
        # rate control, ModeGuided::angle_control_run keeps the last target that long
        # without a new one, then levels and holds altitude.
        low = self.settings.ardupilot.guided_timeout_min_s
        high = self.settings.ardupilot.guided_timeout_max_s
        timeout = (await client.get("GUID_TIMEOUT")).value
        if not low <= timeout <= high:
            fix_s = low if timeout < low else high
            problems.append(
                ParamProblem(
                    "GUID_TIMEOUT",
                    timeout,
                    fix_s,
                    f"GUID_TIMEOUT is {timeout:g} s, expected {low:g}..{high:g} s (ArduPilot "
                    "keeps flying the last body rates that long after setpoints stop): set "
                    f"GUID_TIMEOUT={fix_s:g} or pass --set-params",
                )
            )
        return problems
