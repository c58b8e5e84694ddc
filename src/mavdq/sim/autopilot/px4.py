"""The PX4 face: custom main/sub modes, offboard rules, failsafes, auto-disarm.

Sources (PX4-Autopilot):

* modes and their HEARTBEAT packing: src/modules/commander/px4_custom_mode.h,
  src/modules/mavlink/mavlink_messages.cpp ``get_mavlink_navigation_mode``;
* DO_SET_MODE, ARM_DISARM, NAV_TAKEOFF/LAND/RTL and their results:
  src/modules/commander/Commander.cpp ``handle_command`` (refusals are
  TEMPORARILY_REJECTED);
* offboard availability: HealthAndArmingChecks/checks/offboardCheck.cpp (the newest
  setpoint must be younger than COM_OF_LOSS_T);
* offboard-loss action: failsafe/failsafe.cpp ``fromOffboardLossActParam``;
* auto-disarm: Commander.cpp ``handleAutoDisarm`` (COM_DISARM_PRFLT before take-off,
  COM_DISARM_LAND after landing);
* SET_ATTITUDE_TARGET: src/modules/mavlink/mavlink_receiver.cpp
  ``handle_message_set_attitude_target`` (attitude unless ignored, else body rates
  when roll and pitch rates are both given; thrust t becomes body thrust -t, and an
  ignored thrust (THROTTLE_IGNORE) is zero: the setpoint is zero-initialised and its
  thrust filled only when given).

Simplification, said plainly: the mock has no RC. A ground station cannot switch to the
modes that need manual control (MANUAL, ALTCTL, POSCTL, ACRO, STABILIZED). The offboard
loss fallback enters them as PX4 1.15 does (failsafe.cpp ``fromOffboardLossActParam``:
COM_OBL_RC_ACT 0 Position, the default, is POSCTL, 1 ALTCTL, 2 STABILIZED; manual control
already absent at arming is no RC-loss failsafe, DESIGN §7), flown with centred sticks:
POSCTL holds the position, ALTCTL and STABILIZED level the vehicle and hold its height
(real STABILIZED would have no throttle). PX4 1.17 and later carry out NAV_RCL_ACT there
instead when there is no manual control. PX4's COM_FAIL_ACT_T hold delay before
Return/Land is not modelled. A lost ground station (no MAV_TYPE_GCS HEARTBEAT for
COM_DL_LOSS_T after Commander last saw one, :mod:`.gcs_heartbeat`, once one was heard) is
NAV_DLL_ACT, off by default as on PX4. The mock boots in AUTO.LOITER ("Hold").
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot.base import MockAutopilot
from mavdq.sim.autopilot.commands import (
    ACCEPTED,
    DENIED,
    TEMPORARILY_REJECTED,
    Command,
)
from mavdq.sim.autopilot.controls import (
    AttitudeTarget,
    DirectAttitude,
    DirectRates,
    Idle,
)
from mavdq.sim.autopilot.gcs_heartbeat import GcsHeartbeatStatus

# px4_custom_mode.h
MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO = 1, 2, 3, 4
MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED, MAIN_RATTITUDE = 5, 6, 7, 8
SUB_READY, SUB_TAKEOFF, SUB_LOITER, SUB_MISSION = 1, 2, 3, 4
SUB_RTL, SUB_LAND, SUB_RTGS, SUB_FOLLOW_TARGET, SUB_PRECLAND = 5, 6, 7, 8, 9

Mode = tuple[int, int]  # (main, sub)
OFFBOARD: Mode = (MAIN_OFFBOARD, 0)
HOLD: Mode = (MAIN_AUTO, SUB_LOITER)
TAKEOFF: Mode = (MAIN_AUTO, SUB_TAKEOFF)
LAND: Mode = (MAIN_AUTO, SUB_LAND)
RTL: Mode = (MAIN_AUTO, SUB_RTL)
POSCTL: Mode = (MAIN_POSCTL, 0)
ALTCTL: Mode = (MAIN_ALTCTL, 0)
STABILIZED: Mode = (MAIN_STABILIZED, 0)
MANUAL_INPUT_MODES = frozenset(
    {MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_ACRO, MAIN_STABILIZED, MAIN_RATTITUDE}
)
MODE_NAMES: dict[Mode, str] = {
    OFFBOARD: "OFFBOARD",
    HOLD: "HOLD",
    TAKEOFF: "TAKEOFF",
    LAND: "LAND",
    RTL: "RTL",
    POSCTL: "POSCTL",
    ALTCTL: "ALTCTL",
    STABILIZED: "STABILIZED",
}
AUTO_FLAGS = (
    mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
)
# MAV_STANDARD_MODE for CURRENT_MODE (PX4 src/modules/mavlink/streams/CURRENT_MODE.hpp)
STANDARD_MODES: dict[Mode, int] = {
    LAND: mavlink.MAV_STANDARD_MODE_LAND,
    TAKEOFF: mavlink.MAV_STANDARD_MODE_TAKEOFF,
    RTL: mavlink.MAV_STANDARD_MODE_SAFE_RECOVERY,
    POSCTL: mavlink.MAV_STANDARD_MODE_POSITION_HOLD,
    ALTCTL: mavlink.MAV_STANDARD_MODE_ALTITUDE_HOLD,
}
_ATTITUDE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
_THRUST_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
_ROLL_PITCH_RATE_IGNORE = (
    mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
    | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
)
_YAW_RATE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE


def custom_mode_word(mode: Mode) -> int:
    """HEARTBEAT custom_mode: main mode in bits 16-23, sub mode in bits 24-31."""
    main, sub = mode
    return (sub << 24) | (main << 16)


class Px4Autopilot(MockAutopilot[Mode]):
    """PX4 v1.14+ as an offboard client on the onboard UDP link (14540) sees it."""

    flavour = "px4"
    autopilot_type = mavlink.MAV_AUTOPILOT_PX4
    param_encoding = "bytewise"
    # PX4 src/modules/mavlink/mavlink_main.cpp: capabilities in AUTOPILOT_VERSION
    # (no FTP here: the mock has no file server).
    capabilities = (
        mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
        | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
        | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    )
    arming_refused_result = TEMPORARILY_REJECTED
    disarm_refused_text = "Disarming denied: not landed"
    unknown_arm_action_result = TEMPORARILY_REJECTED
    land_mode = LAND
    rtl_mode = RTL

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.mode: Mode = HOLD
        self.intended_mode: Mode = HOLD
        """the mode the user (a command) chose; a failsafe's mode leaves it as it was"""
        self._reset_data_link()
        self.plant.set_angle_boost(False)  # PX4 does not boost thrust with tilt (DESIGN §7)

    # --- telemetry ------------------------------------------------------------

    def heartbeat_fields(self) -> tuple[int, int, int]:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.mode[0] in (MAIN_AUTO, MAIN_OFFBOARD):
            base |= AUTO_FLAGS
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        state = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return base, custom_mode_word(self.mode), state

    def _build_current_mode(self) -> mavlink.MAVLink_current_mode_message:
        word = custom_mode_word(self.mode)
        standard = STANDARD_MODES.get(self.mode, mavlink.MAV_STANDARD_MODE_NON_STANDARD)
        return mavlink.MAVLink_current_mode_message(standard, word, word)

    def in_takeoff(self) -> bool:
        return self.mode == TAKEOFF

    # --- parameters the mock's own loops use ----------------------------------

    def hover_thrust_param(self) -> float:
        return self.params.get("MPC_THR_HOVER")

    def max_climb_rate(self) -> float:
        if self.mode == TAKEOFF:
            return self.params.get("MPC_TKO_SPEED")
        return self.params.get("MPC_Z_VEL_MAX_UP")

    def max_descent_rate(self) -> float:
        return self.params.get("MPC_Z_VEL_MAX_DN")

    def land_speed(self) -> float:
        return self.params.get("MPC_LAND_SPEED")

    # --- offboard -------------------------------------------------------------

    def offboard_signal(self) -> bool:
        """offboardCheck.cpp: a setpoint that sets attitude or body rates, and is recent."""
        target = self.last_target  # only targets that count are kept (on_attitude_target)
        if target is None:
            return False
        return self.plant.t < target.t + self.params.get("COM_OF_LOSS_T")

    def on_attitude_target(self, target: AttitudeTarget) -> None:
        # every setpoint comes through here (100 Hz+): the type_mask bits read directly
        mask = target.type_mask
        if mask & _ATTITUDE_IGNORE:
            if mask & _ROLL_PITCH_RATE_IGNORE:
                return  # PX4 publishes no offboard_control_mode for such a message
        else:
            w, x, y, z = target.q
            norm = math.sqrt(w * w + x * x + y * y + z * z)
            if norm < 1e-6:
                return  # no attitude in it: nothing PX4's attitude loop could follow
            q = (w / norm, x / norm, y / norm, z / norm)
            target = AttitudeTarget(target.t, mask, q, target.rates, target.thrust)
        if mask & _THRUST_IGNORE:
            # PX4 fills the setpoint's thrust only when it is not ignored, in a setpoint
            # it zero-initialises: an ignored thrust is zero thrust, not the last one.
            target = AttitudeTarget(target.t, mask, target.q, target.rates, 0.0)
        self.last_target = target
        if self.mode == OFFBOARD:
            self._apply_offboard(target)

    def _apply_offboard(self, target: AttitudeTarget) -> None:
        mask = target.type_mask
        if not mask & _ATTITUDE_IGNORE:
            self.control = DirectAttitude(target.q, target.thrust)
            if self.armed:
                self.plant.set_attitude_setpoint(target.q, target.thrust)
        else:
            rates = target.rates
            if mask & _YAW_RATE_IGNORE:
                rates = (rates[0], rates[1], 0.0)
            self.control = DirectRates(rates, target.thrust)
            if self.armed:
                self.plant.set_rate_setpoint(rates, target.thrust)

    # --- modes ----------------------------------------------------------------

    def set_mode(self, mode: Mode) -> int:
        """User intention change: ACCEPTED or TEMPORARILY_REJECTED (Commander.cpp).

        Disarmed, PX4 takes any mode it has ("Always allow mode change while disarmed",
        UserModeIntention::change): OFFBOARD without setpoints, or HOLD before the
        estimate, is refused at arming instead (:meth:`arming_refusal`). The manual modes
        stay refused: the mock has no RC to fly them with."""
        if mode[0] in MANUAL_INPUT_MODES:
            self.statustext(
                mavlink.MAV_SEVERITY_CRITICAL, "Switching mode denied: no manual control"
            )
            return TEMPORARILY_REJECTED
        if mode != OFFBOARD and mode not in (HOLD, TAKEOFF, LAND, RTL):
            self.statustext(
                mavlink.MAV_SEVERITY_CRITICAL, "Switching mode denied: mode not available"
            )
            return TEMPORARILY_REJECTED
        if self.armed and mode == OFFBOARD and not self.offboard_signal():
            self.statustext(
                mavlink.MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not available"
            )
            return TEMPORARILY_REJECTED
        if self.armed and mode != OFFBOARD and not self.estimator_ready:
            self.statustext(
                mavlink.MAV_SEVERITY_CRITICAL, "Switching mode denied: no local position"
            )
            return TEMPORARILY_REJECTED
        self.intended_mode = mode
        self._enter(mode)
        return ACCEPTED

    def _enter(self, mode: Mode, takeoff_altitude: float | None = None) -> None:
        changed = mode != self.mode
        self.mode = mode
        self.position_loop.reset()
        self.rtl_descending = False
        if mode == OFFBOARD:
            if self.last_target is not None:
                self._apply_offboard(self.last_target)
        elif mode == HOLD:
            self.control = self.hold_here()
        elif mode == LAND:
            self.control = self.hold_here(climb_rate_down=self.land_speed())
        elif mode == TAKEOFF:
            self.climb_to(takeoff_altitude or self.params.get("MIS_TAKEOFF_ALT"))
        elif mode == RTL:
            self.control = self.rtl_target()
        elif mode == POSCTL:  # centred sticks (no RC): hold the position
            self.control = self.hold_here()
        elif mode in (ALTCTL, STABILIZED):  # centred sticks: level, hold the height
            self.control = self.level_here()
        if changed:
            self.send_message_now(mavlink.MAVLINK_MSG_ID_CURRENT_MODE)  # PX4 sends it on change

    def cmd_set_mode(self, cmd: Command) -> int:
        base_mode = cmd.i(1)
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return DENIED  # the mock supports only custom modes
        main, sub = cmd.i(2) & 0xFF, cmd.i(3) & 0xFF
        if main == MAIN_AUTO and sub == 0:
            sub = SUB_MISSION  # Commander.cpp: AUTO without sub mode means MISSION
        return self.set_mode((main, sub))

    def set_mode_from_message(self, cmd: Command) -> None:
        """SET_MODE carries the packed custom_mode word (as in HEARTBEAT)."""
        word = cmd.i(2)
        main, sub = (word >> 16) & 0xFF, (word >> 24) & 0xFF
        if cmd.i(1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.set_mode((main, sub if main == MAIN_AUTO else 0))

    def cmd_flight_termination(self, cmd: Command) -> int:
        if cmd.p(1) > 0.5 and self.armed:
            self.disarm("flight termination")
            return ACCEPTED
        return DENIED

    def cmd_takeoff(self, cmd: Command) -> int:
        """param7 is the take-off altitude AMSL (PX4 Navigator takeoff); NaN -> MIS_TAKEOFF_ALT."""
        if not self.estimator_ready:
            return TEMPORARILY_REJECTED
        altitude = None
        amsl = cmd.p(7)
        if amsl == amsl and abs(amsl) > 1e-3:  # finite and set
            relative = amsl - self.common.home.altitude_m
            altitude = relative if relative > 0.0 else None
        self.intended_mode = TAKEOFF
        self._enter(TAKEOFF, takeoff_altitude=altitude)
        return ACCEPTED

    # --- arming ---------------------------------------------------------------

    def arming_refusal(self) -> str | None:
        if not self.estimator_ready:
            return "Arming denied: system not ready (estimator)"
        if self.params.get("NAV_DLL_ACT") > 0 and not self.ground_station_connected:
            # rcAndDataLinkCheck.cpp: with NAV_DLL_ACT set, a ground station is required
            return "Preflight Fail: No connection to the ground control station"
        if self.mode == OFFBOARD and not self.offboard_signal():
            return "Arming denied: no offboard signal"
        return None

    def on_armed(self) -> None:
        if self.mode == OFFBOARD and self.last_target is not None:
            self._apply_offboard(self.last_target)
        elif self.mode == HOLD:
            self.control = self.hold_here()

    def on_disarmed(self) -> None:
        if self.mode == OFFBOARD:
            self.control = Idle()

    def on_reboot(self) -> None:
        self.mode = HOLD
        self.intended_mode = HOLD
        self._reset_data_link()

    def _reset_data_link(self) -> None:
        self.ground_station_connected = False
        """Commander's ``not gcs_connection_lost`` (:meth:`_data_link_check`)"""
        self._gcs_heartbeat = GcsHeartbeatStatus(self.boot_t)
        self._ground_station_was_connected = False
        self._ground_station_failsafe_done = False

    # --- timers and failsafes -------------------------------------------------

    def tick(self, dt: float, landed: bool) -> None:
        self._data_link_check()
        if not self.armed:
            return
        if self.mode == OFFBOARD and not self.offboard_signal():
            self._offboard_lost()
            if not self.armed:  # (its failsafe may disarm; mypy keeps the narrowing above)
                return  # type: ignore[unreachable]
        if not self.ground_station_connected:
            self._ground_station_lost_failsafe()
            if not self.armed:
                return  # type: ignore[unreachable]
        if self.taken_off_since_arming:
            if landed:
                disarm_land = self.params.get("COM_DISARM_LAND")
                if disarm_land > 0.0 and self.landed_for() >= disarm_land:
                    self.disarm("auto disarm on land")
                    return
        else:
            preflight = self.params.get("COM_DISARM_PRFLT")
            if preflight > 0.0 and self.now - self.armed_at >= preflight:
                self.disarm("auto disarm preflight")
                return
        if self.mode == TAKEOFF and not landed:
            if self.takeoff_reached():
                self.intended_mode = HOLD  # AUTO.TAKEOFF hands over to HOLD (COM_TAKEOFF_ACT 0)
                self._enter(HOLD)
        elif self.mode == RTL and not self.rtl_descending:
            self.rtl_descend_at_home()

    def _data_link_check(self) -> None:
        """Commander's data link check: connected while it saw a ground station within
        COM_DL_LOSS_T (telemetry_status's heartbeat flag, which outlives the HEARTBEAT by
        about 2.5 s: :mod:`.gcs_heartbeat`), lost from boot until one comes
        (``gcs_connection_lost`` starts true), and said when a connection goes or comes
        back."""
        connected = self._gcs_heartbeat.connected(
            self.now, self.ground_station_heard_at, self.params.get("COM_DL_LOSS_T")
        )
        if connected == self.ground_station_connected:
            return
        self.ground_station_connected = connected
        if connected:
            self._ground_station_failsafe_done = False
            if self._ground_station_was_connected:
                self.statustext(mavlink.MAV_SEVERITY_INFO, "GCS connection regained")
            self._ground_station_was_connected = True
        else:
            self.statustext(mavlink.MAV_SEVERITY_INFO, "Connection to ground station lost")

    def _ground_station_lost_failsafe(self) -> None:
        """failsafe.cpp: while the ground station is lost, NAV_DLL_ACT (1 Hold, 2 Return,
        3 Land, 5 Terminate, 6 Disarm; 0, 4, 7 and the rest: nothing, as
        ``fromNavDllOrRclActParam``'s default), once per loss. Never in a landing
        (``dll_loss_ignored_land``), nor in the modes COM_DLL_EXCEPT names (bit 1 auto
        modes, bit 2 Offboard), judged by the mode the user chose, not the one a failsafe
        flies: an offboard-loss fallback to POSCTL stays excepted as offboard."""
        if self._ground_station_failsafe_done:
            return
        action = int(self.params.get("NAV_DLL_ACT"))
        if action not in (1, 2, 3, 5, 6):
            return
        exceptions = int(self.params.get("COM_DLL_EXCEPT"))
        intended = self.intended_mode
        if intended == LAND or (intended == RTL and action == 2):
            return  # never in a landing; a Return the user chose is not entered again
        if self.mode != intended and (self.mode == LAND or (self.mode == RTL and action == 1)):
            return  # another failsafe's action at least as severe (Hold < Return < Land)
        if intended == OFFBOARD and exceptions & 4:
            return
        if intended in (HOLD, TAKEOFF, RTL) and exceptions & 2:
            return
        self._ground_station_failsafe_done = True
        self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Failsafe: no connection to ground station")
        if action == 2:
            self._enter(RTL)
        elif action == 3:
            self._enter(LAND)
        elif action == 1:
            self._enter(HOLD)
        else:  # 5 Terminate, 6 Disarm
            self._enter(HOLD)
            self.disarm("ground station loss failsafe")

    def _offboard_lost(self) -> None:
        """failsafe.cpp fromOffboardLossActParam (PX4 1.15; module docstring)."""
        action = int(self.params.get("COM_OBL_RC_ACT"))
        self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Failsafe: offboard control signal lost")
        if action == 1:
            self._enter(ALTCTL)
        elif action == 2:
            self._enter(STABILIZED)
        elif action == 3:
            self._enter(RTL)
        elif action == 4:
            self._enter(LAND)
        elif action == 5:
            self._enter(HOLD)
        elif action in (6, 7):
            self._enter(HOLD)
            self.disarm("offboard loss failsafe")
        else:  # 0 Position, and anything unknown (the switch's default)
            self._enter(POSCTL)

    def mode_name(self) -> str:
        return MODE_NAMES.get(self.mode, f"{self.mode[0]}/{self.mode[1]}")
