"""The ArduPilot Copter face: mode numbers, GUIDED rules, streams only when asked.

Sources (ArduPilot):

* mode numbers: ArduCopter/mode.h ``enum class Number``;
* HEARTBEAT base_mode: ArduCopter/GCS_Mavlink.cpp ``base_mode`` (STABILIZE_ENABLED,
  GUIDED_ENABLED in guided-like modes, MANUAL_INPUT_ENABLED, CUSTOM_MODE_ENABLED, ARMED);
* COMPONENT_ARM_DISARM: a refused arm is MAV_RESULT_FAILED (GCS_Common.cpp);
  DO_SET_MODE: ``_set_mode_common`` -> FAILED when the mode refuses, DENIED without
  the custom-mode flag;
* SET_ATTITUDE_TARGET: ArduCopter/GCS_MAVLink_Copter.cpp
  ``handle_message_set_attitude_target`` (GUIDED and GUIDED_NOGPS only; attitude
  unless ignored, body rates only when all three are given; thrust is a climb-rate
  demand, 0.5 = hold, scaled by WPNAV_SPEED_UP/DN, unless GUID_OPTIONS bit 3);
* ModeGuided::angle_control_run (ArduCopter/mode_guided.cpp): after GUID_TIMEOUT
  without a target it levels, zeroes rates and holds altitude; positive thrust or
  climb rate on the ground takes off; ``set_throttle_out(thrust, true, ...)`` applies
  the angle boost in thrust mode;
* EKF_STATUS_REPORT (EXTRA3, or on request) instead of PX4's ESTIMATOR_STATUS:
  AP_NavEKF3_Outputs.cpp ``send_status_report``;
* NAV_TAKEOFF: ``Mode::do_user_takeoff`` (armed, landed, GUIDED-like mode), FAILED otherwise;
* auto-disarm: Copter::auto_disarm_check (DISARM_DELAY on the ground), ModeLand
  disarms on touchdown.

Simplification: the mock has no RC. STABILIZE and ACRO are accepted as modes but
give zero throttle; ALT_HOLD holds altitude level; LOITER, POSHOLD and BRAKE hold
position. Modes it cannot fly (AUTO, CIRCLE, ...) are refused with FAILED.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import all as mavlink

from mavdq.errors import ConfigError
from mavdq.sim.autopilot import telemetry
from mavdq.sim.autopilot.base import MockAutopilot
from mavdq.sim.autopilot.commands import ACCEPTED, DENIED, FAILED, UNSUPPORTED, Command
from mavdq.sim.autopilot.controls import (
    AttitudeTarget,
    ClimbRate,
    DirectAttitude,
    DirectRates,
    Idle,
)
from mavdq.sim.autopilot.state_machine import EPS
from mavdq.sim.autopilot.streams import data_stream_members

if TYPE_CHECKING:
    from mavdq.link.endpoint import Message
    from mavdq.sim.autopilot.params import ParamTable

# ArduCopter/mode.h
STABILIZE, ACRO, ALT_HOLD, AUTO, GUIDED, LOITER, RTL, CIRCLE = 0, 1, 2, 3, 4, 5, 6, 7
LAND, DRIFT, SPORT, FLIP, AUTOTUNE, POSHOLD, BRAKE, THROW = 9, 11, 13, 14, 15, 16, 17, 18
AVOID_ADSB, GUIDED_NOGPS, SMART_RTL, FLOWHOLD, FOLLOW, ZIGZAG = 19, 20, 21, 22, 23, 24
SYSTEMID, AUTOROTATE, AUTO_RTL, TURTLE = 25, 26, 27, 28

MODE_NAMES: dict[int, str] = {
    STABILIZE: "STABILIZE",
    ACRO: "ACRO",
    ALT_HOLD: "ALT_HOLD",
    AUTO: "AUTO",
    GUIDED: "GUIDED",
    LOITER: "LOITER",
    RTL: "RTL",
    CIRCLE: "CIRCLE",
    LAND: "LAND",
    DRIFT: "DRIFT",
    SPORT: "SPORT",
    FLIP: "FLIP",
    AUTOTUNE: "AUTOTUNE",
    POSHOLD: "POSHOLD",
    BRAKE: "BRAKE",
    THROW: "THROW",
    AVOID_ADSB: "AVOID_ADSB",
    GUIDED_NOGPS: "GUIDED_NOGPS",
    SMART_RTL: "SMART_RTL",
    FLOWHOLD: "FLOWHOLD",
    FOLLOW: "FOLLOW",
    ZIGZAG: "ZIGZAG",
    SYSTEMID: "SYSTEMID",
    AUTOROTATE: "AUTOROTATE",
    AUTO_RTL: "AUTO_RTL",
    TURTLE: "TURTLE",
}
# Mode::is_autopilot(): the modes a pilot does not fly (FS_OPTIONS bit 4 keeps the others)
AUTOPILOT_MODES = frozenset({AUTO, GUIDED, GUIDED_NOGPS, RTL, LAND, CIRCLE, SMART_RTL, AUTO_RTL})
FLOWN_MODES = frozenset(
    {STABILIZE, ACRO, ALT_HOLD, GUIDED, LOITER, RTL, LAND, POSHOLD, BRAKE, GUIDED_NOGPS}
)
NEEDS_POSITION = frozenset({GUIDED, LOITER, RTL, POSHOLD, BRAKE, AUTO, CIRCLE, SMART_RTL})
GUIDED_LIKE = frozenset({GUIDED, GUIDED_NOGPS})
NOT_ARMABLE = frozenset({LAND, RTL, BRAKE, SMART_RTL, AUTO_RTL})
USER_TAKEOFF_MODES = frozenset({GUIDED, LOITER, POSHOLD, ALT_HOLD})
# GCS_Mavlink.cpp base_mode(): modes reported with MAV_MODE_FLAG_GUIDED_ENABLED
GUIDED_FLAG_MODES = frozenset(
    {AUTO, AUTO_RTL, RTL, LOITER, AVOID_ADSB, FOLLOW, GUIDED, CIRCLE, POSHOLD, BRAKE, SMART_RTL}
)
GUIDED_OPTION_THRUST_AS_THRUST = 1 << 3  # ModeGuided::Option::SetAttitudeTarget_ThrustAsThrust
UNIT_QUATERNION_TOLERANCE = 1e-3  # Quaternion::is_unit_length


_GCS_ID_PARAMS_4_5 = frozenset({"SYSID_MYGCS", "SYSID_ENFORCE"})
_GCS_ID_PARAMS_4_7 = frozenset({"MAV_GCS_SYSID", "MAV_GCS_SYSID_HI", "MAV_OPTIONS"})
_GCS_ID_PARAMS = _GCS_ID_PARAMS_4_5 | _GCS_ID_PARAMS_4_7
"""the parameters that say whose packets ArduPilot takes, by 4.5's and by 4.7's names"""


def _check_gcs_id_names(params: ParamTable) -> None:
    """One naming of the ground station's ids, 4.5's or 4.7's, whole: a table that mixes
    them would be read as neither ArduPilot reads it."""
    present = {name for name in _GCS_ID_PARAMS if name in params}
    if present not in (_GCS_ID_PARAMS_4_5, _GCS_ID_PARAMS_4_7):
        raise ConfigError(
            "the ArduPilot mock's parameters name the ground station as 4.5 does "
            "(SYSID_MYGCS, SYSID_ENFORCE) or as 4.7 does (MAV_GCS_SYSID, MAV_GCS_SYSID_HI, "
            f"MAV_OPTIONS), all of one; this table has {', '.join(sorted(present)) or 'none'}"
        )


class ArduPilotAutopilot(MockAutopilot[int]):
    """ArduPilot Copter 4.5 as a client on SITL's SERIAL0 (TCP 5760) sees it."""

    flavour = "ardupilot"
    autopilot_type = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    param_encoding = "c_cast"
    capabilities = (
        mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
        | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
        | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
        | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    )
    # GCS_Common.cpp mavlink_id_to_ap_message_id has no ODOMETRY (ArduPilot takes it in,
    # for visual odometry, and never sends it): SET_MESSAGE_INTERVAL and REQUEST_MESSAGE
    # for it fail (set_message_interval, handle_command_request_message).
    unsent_messages = frozenset({mavlink.MAVLINK_MSG_ID_ODOMETRY})
    arming_refused_result = FAILED
    disarm_refused_text = "Disarm: not landed"
    unknown_arm_action_result = UNSUPPORTED
    reboot_refused_result = FAILED  # GCS_Common.cpp handle_preflight_reboot
    reboot_delay_s = 0.2  # ... sends the ack, then hal.scheduler->delay(200) before the reset
    land_mode = LAND
    rtl_mode = RTL

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.mode = STABILIZE
        self.taking_off = False
        self.guided_angle = False  # GUIDED in its angle sub-mode (SET_ATTITUDE_TARGET)
        self.angle_timed_out = False
        self._spool_from: float | None = None
        """when the spool-up after the arming delay began (None: not yet)"""
        self._set_angle_boost(False)
        self.failsafe_gcs = False
        """Copter's failsafe.gcs: the ground station is lost (FS_GCS_ENABLE set)"""
        _check_gcs_id_names(self.params)
        self._enforce_gcs_sysid()
        # The sticks of a ground station keep its link alive as its HEARTBEATs do
        # (GCS_Common.cpp handle_rc_channels_override, handle_manual_control: each ends in
        # sysid_mygcs_seen). What they would steer is not modelled: the mock has no RC.
        self._handlers[mavlink.MAVLINK_MSG_ID_RC_CHANNELS_OVERRIDE] = self._on_rc_override
        self._handlers[mavlink.MAVLINK_MSG_ID_MANUAL_CONTROL] = self._on_manual_control

    def on_param_changed(self, name: str) -> None:
        if name in _GCS_ID_PARAMS:
            self._enforce_gcs_sysid()

    def ground_station_ids(self) -> range:
        """GCS.cpp ``sysid_is_gcs``: SYSID_MYGCS; from 4.7 (a parameter table with 4.7's
        names) MAV_GCS_SYSID alone, or up to MAV_GCS_SYSID_HI when that is above it."""
        params = self.params
        if "MAV_GCS_SYSID" not in params:
            low = int(params.get("SYSID_MYGCS"))
            return range(low, low + 1)
        low = int(params.get("MAV_GCS_SYSID"))
        high = int(params.get("MAV_GCS_SYSID_HI")) if "MAV_GCS_SYSID_HI" in params else low
        return range(low, max(high, low) + 1)

    def from_ground_station(self, msg: Message) -> bool:
        """Any HEARTBEAT from a ground station's system id, whatever its type
        (GCS_Common.cpp handle_heartbeat: ``sysid_is_gcs(msg.sysid)``, then
        ``sysid_mygcs_seen``)."""
        return msg.get_srcSystem() in self.ground_station_ids()

    def _on_rc_override(self, msg: Message) -> None:
        """RC_CHANNELS_OVERRIDE from a ground station's system id counts as hearing it,
        when it is for this vehicle (MAVLink_routing forwards the rest unhandled)."""
        if msg.get_srcSystem() in self.ground_station_ids() and self._for_us(
            msg.target_system, msg.target_component
        ):
            self.ground_station_heard_at = self.now

    def _on_manual_control(self, msg: Message) -> None:
        """MANUAL_CONTROL counts only from a ground station's system id and aimed at this
        vehicle (``target``), as ArduPilot takes it."""
        if msg.get_srcSystem() in self.ground_station_ids() and msg.target == self.codec.system_id:
            self.ground_station_heard_at = self.now

    def _enforce_gcs_sysid(self) -> None:
        """SYSID_ENFORCE 1 (4.7: MAV_OPTIONS bit 0): packets only from the ground station's
        system ids and the vehicle's own (its companion), the rest dropped without an answer
        (GCS_Common.cpp GCS_MAVLINK::accept_packet)."""
        params = self.params
        if "MAV_OPTIONS" in params:
            enforcing = int(params.get("MAV_OPTIONS")) & 1
        else:
            enforcing = int(params.get("SYSID_ENFORCE"))
        if enforcing:
            self.accepted_systems = frozenset({*self.ground_station_ids(), self.codec.system_id})
        else:
            self.accepted_systems = None

    def on_reboot(self) -> None:
        self.mode = STABILIZE
        self.taking_off = False
        self.guided_angle = False
        self.angle_timed_out = False
        self._set_angle_boost(False)
        self.failsafe_gcs = False

    def _set_angle_boost(self, enabled: bool) -> None:
        """ArduPilot boosts thrust by 1/cos(tilt) only for thrust-as-thrust targets."""
        self.angle_boost = enabled
        self.plant.set_angle_boost(enabled)

    # --- telemetry ------------------------------------------------------------

    # ArduPilot reports its EKF in EKF_STATUS_REPORT and has no ESTIMATOR_STATUS
    # (GCS_Common.cpp mavlink_id_to_ap_message_id knows no such id: FAILED, as here).
    estimator_report_id = mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT

    def build_estimator_report(self) -> mavlink.MAVLink_ekf_status_report_message:
        return telemetry.ekf_status_report(self.estimator_ready)

    def heartbeat_fields(self) -> tuple[int, int, int]:
        base = (
            mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
            | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        )
        if self.mode in GUIDED_FLAG_MODES:
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        # GCS_MAVLINK_Copter::vehicle_system_status: CRITICAL in a failsafe (of the mock's,
        # the GCS one), else STANDBY whenever land_complete (armed on the ground too),
        # ACTIVE in the air
        landed = self.landed()
        state = mavlink.MAV_STATE_STANDBY if landed else mavlink.MAV_STATE_ACTIVE
        if self.failsafe_gcs:
            state = mavlink.MAV_STATE_CRITICAL
        return base, self.mode, state

    def in_takeoff(self) -> bool:
        """GCS_MAVLINK_Copter::landed_state: TAKEOFF while a user take-off climbs."""
        return self.taking_off

    def stream_allowed(self, msg_id: int) -> bool:
        """LOCAL_POSITION_NED and GLOBAL_POSITION_INT only with an EKF origin (DESIGN §7)."""
        if msg_id in (
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        ):
            return self.estimator_ready
        return True

    def _on_request_data_stream(self, msg: Message) -> None:
        """GCS_MAVLINK::handle_request_data_stream: a rate for a group of messages."""
        if msg.target_system not in (0, self.codec.system_id):
            return
        rate = msg.req_message_rate if msg.start_stop else 0
        for msg_id in data_stream_members(msg.req_stream_id):
            self.streams.set_interval(msg_id, 1.0 / rate if rate > 0 else None, self.now)

    # --- parameters the mock's own loops use ----------------------------------

    def hover_thrust_param(self) -> float:
        return self.params.get("MOT_THST_HOVER")

    def max_climb_rate(self) -> float:
        return self.params.get("WPNAV_SPEED_UP") / 100.0

    def max_descent_rate(self) -> float:
        return self.params.get("WPNAV_SPEED_DN") / 100.0

    def land_speed(self) -> float:
        return self.params.get("LAND_SPEED") / 100.0

    # --- modes ----------------------------------------------------------------

    def set_mode(self, mode: int) -> int:
        name = MODE_NAMES.get(mode)
        if name is None:
            self.statustext(mavlink.MAV_SEVERITY_WARNING, f"No such mode {mode}")
            return FAILED
        if mode not in FLOWN_MODES:
            self.statustext(
                mavlink.MAV_SEVERITY_WARNING, f"Mode change to {name} failed: not in mock"
            )
            return FAILED
        if mode in NEEDS_POSITION and not self.estimator_ready:
            self.statustext(
                mavlink.MAV_SEVERITY_WARNING, f"Mode change to {name} failed: requires position"
            )
            return FAILED
        self._enter(mode)
        return ACCEPTED

    def _enter(self, mode: int) -> None:
        self.mode = mode
        self.taking_off = False
        self.rtl_descending = False
        self.guided_angle = False
        self.angle_timed_out = False
        self.position_loop.reset()
        self.vertical_loop.reset()
        self._set_angle_boost(False)
        if mode in (STABILIZE, ACRO):
            self.control = Idle()  # no RC: throttle stick at zero
        elif mode == ALT_HOLD:
            self.control = self.level_here()
        elif mode == GUIDED_NOGPS:
            self._start_angle_control()
        elif mode in (GUIDED, LOITER, POSHOLD, BRAKE):
            self.control = self.hold_here()
        elif mode == LAND:
            self.control = self.hold_here(climb_rate_down=self.land_speed())
        elif mode == RTL:
            self.control = self.rtl_target()

    def _start_angle_control(self) -> None:
        """ModeGuided::angle_control_start: level, zero rates, hold altitude."""
        self.guided_angle = True
        self.control = self.level_here()

    def _guided_reset(self) -> None:
        """``copter.mode_guided.init(true)`` after an invalid target."""
        if self.mode == GUIDED:
            self.guided_angle = False
            self.control = self.hold_here()
        else:
            self._start_angle_control()

    def cmd_set_mode(self, cmd: Command) -> int:
        if not cmd.i(1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return DENIED
        return self.set_mode(cmd.i(2))

    def cmd_flight_termination(self, cmd: Command) -> int:
        if cmd.p(1) > 0.5:
            self.disarm("termination")
            return ACCEPTED
        return FAILED

    def cmd_takeoff(self, cmd: Command) -> int:
        """Mode::do_user_takeoff: param7 metres above home."""
        altitude = cmd.p(7)
        if not self.armed or not self.landed() or self.mode not in USER_TAKEOFF_MODES:
            return FAILED
        if not math.isfinite(altitude) or altitude <= 0.0:
            return FAILED
        self.taking_off = True
        self.guided_angle = False
        self.climb_to(altitude)
        return ACCEPTED

    # --- SET_ATTITUDE_TARGET ----------------------------------------------------

    def on_attitude_target(self, target: AttitudeTarget) -> None:
        if self.mode not in GUIDED_LIKE:
            return
        if target.thrust_ignored:
            self._guided_reset()
            return
        q = None
        if not target.attitude_ignored:
            norm = math.sqrt(sum(c * c for c in target.q))
            if abs(norm - 1.0) > UNIT_QUATERNION_TOLERANCE:
                self._guided_reset()
                return
            q = target.q
        ignored = [target.rate_ignored(axis) for axis in range(3)]
        if not any(ignored):
            rates = target.rates
        elif all(ignored):
            rates = (0.0, 0.0, 0.0)
        else:
            self._guided_reset()  # "The body rates are ill-defined"
            return
        self.last_target = target
        self.guided_angle = True
        self.angle_timed_out = False
        self.taking_off = False
        use_thrust = int(self.params.get("GUID_OPTIONS")) & GUIDED_OPTION_THRUST_AS_THRUST
        if use_thrust:
            thrust = min(max(target.thrust, 0.0), 1.0)
            self._set_angle_boost(True)
            self.control = (
                DirectAttitude(q, thrust) if q is not None else DirectRates(rates, thrust)
            )
            self._apply_direct(landed=self.landed())
        else:
            self._set_angle_boost(False)
            thrust = min(max(target.thrust, 0.0), 1.0)
            if abs(thrust - 0.5) < 1e-6:
                climb = 0.0
            elif thrust > 0.5:
                climb = (thrust - 0.5) * 2.0 * self.max_climb_rate()
            else:
                climb = (0.5 - thrust) * 2.0 * -self.max_descent_rate()
            self.control = ClimbRate(-climb, q=q, rates=rates)

    def _apply_direct(self, landed: bool) -> None:
        """Thrust-as-thrust targets: idle on the ground unless the thrust is positive and
        the motors run (:meth:`motors_live`)."""
        control = self.control
        if not self.armed:
            return
        if isinstance(control, DirectAttitude):
            if landed and (control.thrust <= 0.0 or not self.motors_live(landed)):
                self._apply_idle()
                return
            self.plant.set_attitude_setpoint(control.q, control.thrust)
        elif isinstance(control, DirectRates):
            if landed and (control.thrust <= 0.0 or not self.motors_live(landed)):
                self._apply_idle()
                return
            self.plant.set_rate_setpoint(control.rates, control.thrust)

    def motors_live(self, landed: bool) -> bool:
        """On the ground after arming, thrust asked for reaches the motors only after the
        arming delay (motors.cpp: the interlock stays off for ARMING_DELAY_SEC) and then the
        spool-up from that first ask (MOT_SPOOL_TIME: GUIDED holds zero throttle until the
        spool state is THROTTLE_UNLIMITED, mode_guided.cpp angle_control_run). Called only
        when thrust is asked for: the first call after the delay starts the spool-up."""
        if not landed:
            return True
        if self.now - self.armed_at < self.fcfg.arming_delay_s - EPS:
            return False
        if self._spool_from is None:
            self._spool_from = self.now
        return self.now - self._spool_from >= self.params.get("MOT_SPOOL_TIME") - EPS

    # --- arming ---------------------------------------------------------------

    def arming_refusal(self) -> str | None:
        if not self.estimator_ready:
            return "PreArm: EKF3 not ready (need position estimate)"
        if self.mode in NOT_ARMABLE:
            return "Arm: Mode not armable"
        if self.failsafe_gcs:  # AP_Arming_Copter::gcs_failsafe_check
            return "PreArm: GCS failsafe on"
        return None

    def prearm_ok(self) -> bool:
        """Pre-arm checks (AP_Arming::pre_arm_checks) leave the mode to the arm checks."""
        return self.estimator_ready

    def on_armed(self) -> None:
        self._spool_from = None
        if self.mode in (GUIDED, LOITER, POSHOLD, BRAKE):
            self.control = self.hold_here()

    # --- timers ---------------------------------------------------------------

    def tick(self, dt: float, landed: bool) -> None:
        self._failsafe_gcs_check(landed)
        if not self.armed:
            return
        hysteresis = self.common.landed_disarm_hysteresis_s
        if self.landing() and landed and self.landed_for() >= hysteresis:
            self.disarm("landed")
            return
        disarm_delay = self.params.get("DISARM_DELAY")
        if disarm_delay > 0 and landed and self.landed_for() >= disarm_delay:
            self.disarm("auto disarm")
            return
        if self.mode in GUIDED_LIKE and self.guided_angle and not self.angle_timed_out:
            target = self.last_target
            timeout = self.params.get("GUID_TIMEOUT")
            started = target.t if target is not None else self.now
            if self.now - started > timeout:
                # angle_control_run: level, zero rates, climb rate 0, thrust mode off
                self.angle_timed_out = True
                self._set_angle_boost(False)
                self.vertical_loop.reset()
                self.control = self.level_here()
        if self.taking_off and not landed and self.takeoff_reached():
            self.taking_off = False  # reached: GUIDED holds the take-off point
        if self.mode == RTL and not self.rtl_descending:
            self.rtl_descend_at_home()
        if isinstance(self.control, (DirectAttitude, DirectRates)):
            self._apply_direct(landed)

    def _failsafe_gcs_check(self, landed: bool) -> None:
        """ArduCopter/events.cpp failsafe_gcs_check: once the ground station was heard, no
        HEARTBEAT from it for FS_GCS_TIMEOUT is a GCS failsafe (one event per loss, armed
        or not; arming is refused while it lasts), acted on by failsafe_gcs_on_event; its
        HEARTBEAT clears it. (Copter checks at 3.3 Hz, the mock at its control rate.) Its
        RC_CHANNELS_OVERRIDE and MANUAL_CONTROL count as its HEARTBEATs do."""
        action = int(self.params.get("FS_GCS_ENABLE"))
        heard = self.ground_station_heard_at
        if action == 0 or heard is None:
            return
        lost = self.now - heard > self.params.get("FS_GCS_TIMEOUT")
        if lost == self.failsafe_gcs:
            return
        self.failsafe_gcs = lost
        if not lost:
            self.statustext(mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe Cleared")
            return
        self._failsafe_gcs_on_event(action, landed)

    def _failsafe_gcs_on_event(self, action: int, landed: bool) -> None:
        """FS_GCS_ENABLE 1/2/3/6: RTL (3 SmartRTL and 6 DO_LAND_START are not in the mock),
        4/5: Land, 7: Brake, each Land where it needs a position the estimate lacks
        (set_mode_RTL_or_land_with_pause, set_mode_brake_or_land_with_pause). FS_OPTIONS
        (default 16) bit 4 keeps flying a pilot-controlled mode (not ``is_autopilot``),
        bit 3 a landing."""
        options = int(self.params.get("FS_OPTIONS"))
        if not self.armed:
            self.statustext(mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe")
            return
        if landed:  # should_disarm_on_failsafe
            self.statustext(mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe - Disarming")
            self.disarm("GCS failsafe")
            return
        if self.landing() and options & 8:
            self.statustext(mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe - Continuing Landing")
            return
        if options & 16 and self.mode not in AUTOPILOT_MODES:
            self.statustext(mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe - Continuing Pilot Control")
            return
        self.statustext(mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe")
        if action in (4, 5):
            wanted = LAND
        elif action == 7:
            wanted = BRAKE
        else:  # 1, 2 (continue mission, deprecated), 3, 6, and anything else: RTL
            wanted = RTL
        if wanted in NEEDS_POSITION and not self.estimator_ready:
            wanted = LAND
        self._enter(wanted)

    def mode_name(self) -> str:
        return MODE_NAMES.get(self.mode, str(self.mode))
