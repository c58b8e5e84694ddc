"""What the mock autopilot is doing: armed or not, booting or rebooting, and what flies
the plant at each control tick.

``FlightStateMachine`` holds the state both flavours share (arming, take-off and landing
bookkeeping, home, the last setpoint, the active ``Control``, reboots) and the rules they
share: arming and disarming checks, the reboot command, the control tick that runs the
flavour's timers (``tick``) and then applies the active control to the plant. The modes
themselves are the flavours' (``px4.py``, ``ardupilot.py``); they reach this part through
the hooks of :class:`~mavdq.sim.autopilot.base.MockAutopilot`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Generic, TypeVar

from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot.commands import (
    ACCEPTED,
    DENIED,
    FAILED,
    MAGIC_FORCE_ARM,
    TEMPORARILY_REJECTED,
    UNSUPPORTED,
    Command,
)
from mavdq.sim.autopilot.controls import (
    AttitudeTarget,
    ClimbRate,
    Control,
    DirectAttitude,
    DirectRates,
    DirectTorque,
    Hold,
    Idle,
)
from mavdq.sim.autopilot.guidance import (
    HoldTarget,
    PositionLoop,
    VerticalLoop,
    quat_from_yaw,
    tilt_cosine,
)
from mavdq.sim.autopilot.telemetry import Snapshot

if TYPE_CHECKING:
    from mavdq.sim.autopilot.codec import AutopilotCodec
    from mavdq.sim.autopilot.config import CommonConfig, FlavourConfig
    from mavdq.sim.autopilot.link import LinkImpairment
    from mavdq.sim.autopilot.streams import StreamScheduler
    from mavdq.sim.physics.plant import Plant

ModeT = TypeVar("ModeT")
"""A flavour's mode: PX4's (main, sub) pair, ArduPilot's mode number."""
EPS = 1e-9
_DIRECT_CONTROLS = frozenset({DirectRates, DirectAttitude, DirectTorque})
"""Client setpoints applied as they arrive (``Control`` classes are final dataclasses)."""
RTL_ARRIVAL_RADIUS_M = 0.5
"""RTL starts its descent once this close to home (|north| + |east|)"""
TAKEOFF_REACHED_M = 0.15
"""a take-off is done within this of its target height"""
WATCHDOG_TEST = (42.0, 24.0, 71.0, 93.0)
"""ArduPilot's PREFLIGHT_REBOOT_SHUTDOWN params 1-4 that lock the main loop up"""


class FlightStateMachine(Generic[ModeT]):
    """Arming, reboots and the control tick (a mixin of ``MockAutopilot``)."""

    arming_refused_result: int = TEMPORARILY_REJECTED
    disarm_refused_text: str = "Disarming denied: not landed"
    unknown_arm_action_result: int = TEMPORARILY_REJECTED
    """COMPONENT_ARM_DISARM with param1 neither 0 nor 1"""
    reboot_refused_result: int = DENIED
    reboot_delay_s: float = 0.4
    """the ack goes out, then the board resets this much later"""

    # from the other parts of MockAutopilot
    plant: Plant
    fcfg: FlavourConfig
    common: CommonConfig
    control_dt: float
    dt: float
    link: LinkImpairment
    streams: StreamScheduler
    codec: AutopilotCodec
    mode: ModeT
    land_mode: ModeT
    rtl_mode: ModeT
    _inbox: list[tuple[float, int, bytes]]
    _outbox: list[tuple[float, int, bytes]]
    statustext: Callable[[int, str], None]
    _stream_scheduler: Callable[[dict[str, float], float], StreamScheduler]
    if TYPE_CHECKING:  # EventScheduler's clock

        @property
        def now(self) -> float: ...

        @property
        def uptime(self) -> float: ...

    def _init_state_machine(self) -> None:
        plant = self.plant
        self.position_loop = PositionLoop(self.common.guidance)
        self.vertical_loop = VerticalLoop(self.common.guidance)
        self.boot_t = float(plant.t)
        self.armed = False
        self.armed_at = -math.inf
        self.taken_off_since_arming = False
        self.landed_since = float(plant.t)
        self.home_ned: tuple[float, float, float] | None = None
        self.last_target: AttitudeTarget | None = None
        self.control: Control = Idle()
        self.takeoff_down = 0.0  # the take-off's target, NED down
        self.rtl_descending = False
        self._snapshot_cache: tuple[float, Snapshot] | None = None
        self.estimator_resets_at_boot = 0
        """the plant estimator's resets before this boot (a new EKF counts from 0)"""
        self._reboot_at = math.inf  # a commanded reboot, after its ack has gone out
        self._down_until = -math.inf  # rebooting: silent, deaf, motors off until then
        self.reboots = 0

    # --- measured state -------------------------------------------------------

    @property
    def estimator_ready(self) -> bool:
        return self.uptime >= self.fcfg.estimator_ready_s - EPS

    def snapshot(self) -> Snapshot:
        """The measured state at the current time (cached: several streams fire together)."""
        plant = self.plant
        t = plant.t
        cached = self._snapshot_cache
        if cached is not None and cached[0] == t:
            return cached[1]
        position, velocity, quaternion, rates, euler = plant.measured_kinematics()
        snap = Snapshot(t - self.boot_t, position, velocity, quaternion, rates, euler, plant.landed)
        self._snapshot_cache = (t, snap)
        return snap

    def last_snapshot(self) -> Snapshot | None:
        """The measured state last taken: None before the first, and after a reboot."""
        cached = self._snapshot_cache
        return None if cached is None else cached[1]

    def landed(self) -> bool:
        """The land detector: ground contact as the plant reports it (no noise on it)."""
        return self.snapshot().landed

    def landed_for(self) -> float:
        """Seconds the armed vehicle has been on the ground (0 while flying or disarmed)."""
        return self.now - self.landed_since

    def landing(self) -> bool:
        """In the flavour's land mode, or in its RTL's final descent."""
        mode = self.mode
        return mode == self.land_mode or (mode == self.rtl_mode and self.rtl_descending)

    def landed_state(self) -> int:
        """EXTENDED_SYS_STATE's MAV_LANDED_STATE."""
        state: int
        if self.landed():
            state = mavlink.MAV_LANDED_STATE_ON_GROUND
        elif self.landing():
            state = mavlink.MAV_LANDED_STATE_LANDING
        elif self.in_takeoff():
            state = mavlink.MAV_LANDED_STATE_TAKEOFF
        else:
            state = mavlink.MAV_LANDED_STATE_IN_AIR
        return state

    # --- arming ---------------------------------------------------------------

    def _cmd_arm_disarm(self, cmd: Command) -> int:
        action = cmd.i(1)
        forced = cmd.i(2) == MAGIC_FORCE_ARM
        if action == 1:
            if self.armed:
                return ACCEPTED
            reason = None if forced else self.arming_refusal()
            if reason is not None:
                self.statustext(mavlink.MAV_SEVERITY_CRITICAL, reason)
                return self.arming_refused_result
            self.arm()
            return ACCEPTED
        if action == 0:
            if not self.armed:
                return ACCEPTED
            if not forced and not self.landed():
                self.statustext(mavlink.MAV_SEVERITY_CRITICAL, self.disarm_refused_text)
                return self.arming_refused_result
            self.disarm()
            return ACCEPTED
        return self.unknown_arm_action_result

    def can_arm(self) -> bool:
        return not self.armed and self.arming_refusal() is None

    def prearm_ok(self) -> bool:
        """SYS_STATUS's MAV_SYS_STATUS_PREARM_CHECK health bit (always set while armed)."""
        return self.arming_refusal() is None

    def arm(self) -> None:
        self.armed = True
        self.armed_at = self.now
        self.taken_off_since_arming = False
        self.landed_since = self.now
        self.plant.set_armed(True)
        self.position_loop.reset()
        self.vertical_loop.reset()
        self.on_armed()
        self.statustext(mavlink.MAV_SEVERITY_INFO, "Armed")

    def disarm(self, reason: str = "") -> None:
        self.armed = False
        self.plant.set_armed(False)
        self.control = Idle()
        self._apply_idle()
        self.on_disarmed()
        self.statustext(mavlink.MAV_SEVERITY_INFO, f"Disarmed{' by ' + reason if reason else ''}")

    # --- reboot ---------------------------------------------------------------

    def _cmd_reboot(self, cmd: Command) -> int:
        """PREFLIGHT_REBOOT_SHUTDOWN: param1 0 does nothing, 1 reboots, refused while armed
        (PX4 Commander.cpp ``(param1 == 1) && !isArmed()``; ArduPilot GCS_Common.cpp
        ``handle_preflight_reboot``: "refuse reboot when armed").

        ArduPilot's watchdog test (params 42, 24, 71, 93: the main loop locks up until the
        watchdog resets the board) reboots at once, armed or not, and is never answered:
        it is how a test makes either face reboot mid-flight, as a brownout would.
        """
        if (cmd.p(1), cmd.p(2), cmd.p(3), cmd.p(4)) == WATCHDOG_TEST:
            self.reboot()
            return FAILED  # never sent: the board is down
        action = cmd.i(1)
        if action == 0:
            return ACCEPTED
        if action != 1:
            return UNSUPPORTED
        if self.armed:
            self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Reboot denied: vehicle armed")
            return self.reboot_refused_result
        self._reboot_at = self.now + self.reboot_delay_s
        return ACCEPTED

    def reboot(self) -> None:
        """Reset the board now: motors off, silent and deaf for ``reboot_s``, then a fresh
        boot (time_boot_ms from 0, disarmed, boot mode, default streams, no home);
        parameters persist, as they do in flash. The vehicle falls if it was flying."""
        now = self.now
        self.reboots += 1
        self._reboot_at = math.inf
        self._down_until = now + self.fcfg.reboot_s
        self._outbox.clear()  # what had not reached the wire is lost
        self._inbox.clear()
        if self.armed:
            self.armed = False
            self.plant.set_armed(False)
        self.control = Idle()
        self._apply_idle()

    def _boot(self) -> None:
        now = self.now
        self._down_until = -math.inf
        self.boot_t = now
        self.home_ned = None
        self.last_target = None
        self.armed_at = -math.inf
        self.taken_off_since_arming = False
        self.landed_since = now
        self.takeoff_down = 0.0
        self.rtl_descending = False
        self.position_loop.reset()
        self.vertical_loop.reset()
        self.link.gap_until = -math.inf
        self._snapshot_cache = None
        self.ground_station_heard_at = None  # no link to a ground station yet
        estimator = self.plant.estimator
        self.estimator_resets_at_boot = 0 if estimator is None else estimator.resets
        self.streams = self._stream_scheduler(self.fcfg.streams_hz, now)
        self.codec.mav.seq = 0
        self.on_reboot()

    # --- the control tick -----------------------------------------------------

    def _control_tick(self, dt: float) -> None:
        now = self.plant.t
        if now >= self._reboot_at:
            self.reboot()
        if self._down_until > -math.inf:
            if now < self._down_until:
                return
            self._boot()
        landed = self.landed()
        if self.armed and not landed:
            self.taken_off_since_arming = True
        if not landed or not self.armed:
            self.landed_since = now
        self.link.update(now, dt, not landed)
        if self.home_ned is None and self.estimator_ready:
            self.home_ned = self.snapshot().position_ned
            self.on_estimator_ready()
        self.tick(dt, landed)
        self._apply_control(dt, landed)

    def _apply_idle(self) -> None:
        self.plant.set_rate_setpoint((0.0, 0.0, 0.0), 0.0)

    def motors_live(self, landed: bool) -> bool:
        """Whether thrust that is asked for now reaches the motors (a face with an arming
        delay or a spool-up says no for a while after arming, on the ground)."""
        return True

    def _apply_control(self, dt: float, landed: bool) -> None:
        control = self.control
        if not self.armed or isinstance(control, Idle):
            self._apply_idle()
            return
        if type(control) in _DIRECT_CONTROLS:
            return  # applied when the setpoint arrived
        s = self.snapshot()
        hover = self.hover_thrust_param()
        if isinstance(control, Hold):
            q, thrust = self.position_loop.update(
                control.target,
                s.position_ned,
                s.velocity_ned,
                dt,
                hover,
                self.max_climb_rate(),
                self.max_descent_rate(),
            )
            if landed and not (
                control.target.climbs_from(s.position_ned[2]) and self.motors_live(landed)
            ):
                self._apply_idle()  # on the ground with nothing to climb to: stay idle
                self.position_loop.reset()
                return
            self.plant.set_attitude_setpoint(q, thrust)
            return
        if isinstance(control, ClimbRate):
            if landed and (control.climb_rate_down >= 0.0 or not self.motors_live(landed)):
                self._apply_idle()
                self.vertical_loop.reset()
                return
            q_now = s.quaternion
            cos_tilt = tilt_cosine(q_now)
            thrust = self.vertical_loop.thrust(
                control.climb_rate_down, s.velocity_ned[2], dt, hover, cos_tilt
            )
            if control.q is not None:
                self.plant.set_attitude_setpoint(control.q, thrust)
            else:
                self.plant.set_rate_setpoint(control.rates, thrust)

    def set_torque_input(self, torque_frd: tuple[float, float, float], thrust_n: float) -> None:
        """The paper's torque-level input, in-process beside the MAVLink one (``input: torque``).

        It stands for an offboard setpoint as a body-rate SET_ATTITUDE_TARGET would (so
        PX4's OFFBOARD and its loss timer behave the same), and where the flavour lets
        client setpoints fly the plant, the torques go straight to the mixer instead of
        the rate loop.
        """
        stand_in = AttitudeTarget(
            self.plant.t,
            mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE,
            (1.0, 0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            0.0,
        )
        self.on_attitude_target(stand_in)
        if isinstance(self.control, (DirectRates, DirectAttitude, DirectTorque)):
            self.control = DirectTorque(torque_frd, thrust_n)
            if self.armed:
                self.plant.set_torque_input(torque_frd, thrust_n)

    # --- what the flavours' modes share ---------------------------------------

    def hold_here(self, climb_rate_down: float | None = None, down: float | None = None) -> Hold:
        """A Hold at the current position and heading."""
        s = self.snapshot()
        n, e, d = s.position_ned
        return Hold(HoldTarget(n, e, d if down is None else down, s.euler[2], climb_rate_down))

    def level_here(self) -> ClimbRate:
        """Level at the current heading, zero rates, climb rate 0 (centred sticks in an
        altitude mode; a GUIDED angle target that timed out)."""
        return ClimbRate(0.0, q=quat_from_yaw(self.snapshot().euler[2]))

    def climb_to(self, altitude: float) -> None:
        """Take off: hold the current position, ``altitude`` metres above home."""
        home_down = self.home_ned[2] if self.home_ned is not None else 0.0
        self.takeoff_down = home_down - altitude
        self.control = self.hold_here(down=self.takeoff_down)

    def takeoff_reached(self) -> bool:
        return self.snapshot().position_ned[2] <= self.takeoff_down + TAKEOFF_REACHED_M

    def rtl_target(self) -> Hold:
        """RTL's first leg: home's north and east at the current height and heading."""
        s = self.snapshot()
        home = self.home_ned or (0.0, 0.0, 0.0)
        return Hold(HoldTarget(home[0], home[1], s.position_ned[2], s.euler[2]))

    def rtl_descend_at_home(self) -> None:
        """RTL's second leg, once home is reached: descend at the land speed."""
        s = self.snapshot()
        home = self.home_ned or (0.0, 0.0, 0.0)
        if (
            abs(s.position_ned[0] - home[0]) + abs(s.position_ned[1] - home[1])
            < RTL_ARRIVAL_RADIUS_M
        ):
            self.rtl_descending = True
            self.control = self.hold_here(climb_rate_down=self.land_speed())

    ground_station_heard_at: float | None  # (MockAutopilot's; a reboot forgets it)
    # the flavour hooks of MockAutopilot
    arming_refusal: Callable[[], str | None]
    in_takeoff: Callable[[], bool]
    on_armed: Callable[[], None]
    on_disarmed: Callable[[], None]
    on_reboot: Callable[[], None]
    on_estimator_ready: Callable[[], None]
    on_attitude_target: Callable[[AttitudeTarget], None]
    tick: Callable[[float, bool], None]
    hover_thrust_param: Callable[[], float]
    max_climb_rate: Callable[[], float]
    max_descent_rate: Callable[[], float]
    land_speed: Callable[[], float]
