"""The sans-IO core of the mock autopilot: bytes in, (time, bytes) out, simulated time only.

``MockAutopilot`` owns the plant, the MAVLink codec, the parameter table, the stream
scheduler and the arming/mode state machine common to both flavours; ``Px4Autopilot``
and ``ArduPilotAutopilot`` add each autopilot's rules. It never touches sockets or the
wall clock: time is ``plant.t`` (the autopilot's boot clock, ``time_boot_ms``).

* ``receive(data, now)``: bytes from the client, arriving at simulated time ``now``
  (processed at once when ``now`` is not ahead of the plant, else when the plant gets there).
* ``advance(until, stop_on_output=False)``: run physics, timers and streams up to
  ``until``; return ``[(delivery_time, packet)]``. A packet emitted at ``t`` is delivered
  at ``t + telemetry.latency_s``. With ``stop_on_output`` it returns as soon as the
  first packet is due, with the plant at that time.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot import telemetry
from mavdq.sim.autopilot.codec import AutopilotCodec, SigningSetup
from mavdq.sim.autopilot.commands import (
    ACCEPTED,
    DENIED,
    FAILED,
    MAGIC_FORCE_ARM,
    TEMPORARILY_REJECTED,
    UNSUPPORTED,
    Command,
)
from mavdq.sim.autopilot.config import AutopilotConfig, FlavourConfig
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
from mavdq.sim.autopilot.guidance import HoldTarget, PositionLoop, VerticalLoop, tilt_cosine
from mavdq.sim.autopilot.link import GAPPED_STREAMS, LinkImpairment
from mavdq.sim.autopilot.params import Encoding, ParamTable
from mavdq.sim.autopilot.streams import NAME_OF, STREAMABLE, StreamScheduler
from mavdq.sim.autopilot.telemetry import Snapshot

EPS = 1e-9
_DIRECT_CONTROLS = frozenset({DirectRates, DirectAttitude, DirectTorque})
"""Client setpoints applied as they arrive (``Control`` classes are final dataclasses)."""


class MockAutopilot:
    """Common behaviour of the PX4 and ArduPilot faces. Build one with ``create_autopilot``."""

    flavour: str = ""
    autopilot_type: int = mavlink.MAV_AUTOPILOT_GENERIC
    param_encoding: Encoding = "c_cast"
    capabilities: int = 0

    def __init__(
        self,
        plant: Any,
        config: AutopilotConfig,
        telemetry_cfg: Any = None,
        signing: SigningSetup | None = None,
    ) -> None:
        """``telemetry_cfg`` defaults to the plant's scenario (``plant.config.telemetry``)."""
        if telemetry_cfg is None:
            telemetry_cfg = plant.config.telemetry
        self.plant = plant
        self.config = config
        self.common = config.common
        self.fcfg: FlavourConfig = config.flavour(self.flavour)  # type: ignore[arg-type]
        self.codec = AutopilotCodec(signing=signing)
        self.params = ParamTable(
            self.fcfg.params, self.param_encoding, float(plant.reported_hover_thrust)
        )
        self.streams = StreamScheduler(
            {STREAMABLE[name]: hz for name, hz in self.fcfg.streams_hz.items()}, plant.t
        )
        self.link = LinkImpairment(
            latency_s=float(getattr(telemetry_cfg, "latency_s", 0.0)),
            gap_probability=float(getattr(telemetry_cfg, "gap_probability", 0.0)),
            gap_max_s=float(getattr(telemetry_cfg, "gap_max_s", 0.0)),
            rng=plant.telemetry_rng,
        )
        self.dt: float = float(plant.physics_dt)
        self.control_dt = 1.0 / self.common.control_rate_hz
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
        self._inbox: list[tuple[float, int, bytes]] = []
        self._outbox: list[tuple[float, int, bytes]] = []
        self._seq = 0
        self._next_control_t = float(plant.t)
        self._last_control_t = float(plant.t)
        self._snapshot_cache: tuple[float, Snapshot] | None = None
        self._reboot_at = math.inf  # a commanded reboot, after its ack has gone out
        self._down_until = -math.inf  # rebooting: silent, deaf, motors off until then
        self.reboots = 0
        self._handlers: dict[int, Callable[[Any], None]] = {
            mavlink.MAVLINK_MSG_ID_COMMAND_LONG: self._on_command_long,
            mavlink.MAVLINK_MSG_ID_COMMAND_INT: self._on_command_int,
            mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: self._on_set_attitude_target,
            mavlink.MAVLINK_MSG_ID_TIMESYNC: self._on_timesync,
            mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._on_param_request_list,
            mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._on_param_request_read,
            mavlink.MAVLINK_MSG_ID_PARAM_SET: self._on_param_set,
            mavlink.MAVLINK_MSG_ID_SET_MODE: self._on_set_mode_message,
            mavlink.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: self._on_request_data_stream,
        }
        self._builders: dict[int, Callable[[], Any | None]] = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._build_heartbeat,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self._build_sys_status,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: lambda: telemetry.attitude(self.snapshot()),
            mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: lambda: telemetry.attitude_quaternion(
                self.snapshot()
            ),
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._build_local_position,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._build_global_position,
            mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: self._build_estimator_status,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: lambda: telemetry.extended_sys_state(
                self.landed_state()
            ),
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self._build_home_position,
            mavlink.MAVLINK_MSG_ID_CURRENT_MODE: self._build_current_mode,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._build_autopilot_version,
            mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: lambda: telemetry.system_time(self.now),
        }
        # The 100 Hz+ streams, framed from field values without a pymavlink message
        # (same bytes as their builders' messages through ``codec.encode``).
        self._framers: dict[int, Callable[[], bytes]] = {
            mavlink.MAVLINK_MSG_ID_ATTITUDE: lambda: self.codec.encode_values(
                telemetry.ATTITUDE, telemetry.attitude_fields(self.snapshot())
            ),
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: lambda: self.codec.encode_values(
                telemetry.LOCAL_POSITION_NED, telemetry.local_position_ned_fields(self.snapshot())
            ),
        }
        plant.set_armed(False)
        self._apply_idle()

    # --- clock and state ------------------------------------------------------

    @property
    def now(self) -> float:
        return self.plant.t  # type: ignore[no-any-return]

    @property
    def uptime(self) -> float:
        return self.now - self.boot_t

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

    def landed(self) -> bool:
        """The land detector: ground contact as the plant reports it (no noise on it)."""
        return self.snapshot().landed

    # --- sans-IO interface ----------------------------------------------------

    def receive(self, data: bytes, now: float) -> None:
        """Bytes from the client at simulated time ``now``."""
        if now <= self.plant.t + EPS:
            self._process_bytes(data)
        else:
            self._seq += 1
            heapq.heappush(self._inbox, (now, self._seq, data))

    def advance(self, until: float, stop_on_output: bool = False) -> list[tuple[float, bytes]]:
        """Run to ``until`` (or to the first delivered packet); return ``[(time, bytes)]``."""
        # The lockstep hot path (issue 3 benchmark): two passes per telemetry tick, so
        # clock, queues and scheduler are read as attributes, not through properties.
        out: list[tuple[float, bytes]] = []
        limit = until - EPS
        plant = self.plant
        dt = self.dt
        outbox = self._outbox  # (reboot clears the queues in place, never replaces them)
        inbox = self._inbox
        while True:
            t = plant.t
            if outbox and outbox[0][0] <= t + EPS:
                due = t + EPS
                while outbox and outbox[0][0] <= due:
                    when, _, packet = heapq.heappop(outbox)
                    out.append((when, packet))
                if stop_on_output:
                    return out
            if t >= limit:
                return out
            # Step on the physics grid: to the first step at or after an event, but never
            # past ``until`` when ``until`` is all that is left.
            steps = math.floor((until - t) / dt + 1e-6)
            if steps <= 0:
                return out  # ``until`` falls inside the current physics step
            target = self._next_control_t
            next_stream = self.streams.next_due  # (a reboot replaces the scheduler)
            if next_stream < target:
                target = next_stream
            if inbox and inbox[0][0] < target:
                target = inbox[0][0]
            if outbox and outbox[0][0] < target:
                target = outbox[0][0]
            if target < limit:
                to_event = math.ceil((target - t) / dt - 1e-6)
                if to_event < steps:
                    steps = to_event if to_event > 1 else 1
            plant.run_steps(steps)
            self._run_events()

    def _run_events(self) -> None:
        t = self.plant.t
        due = t + EPS
        inbox = self._inbox
        while inbox and inbox[0][0] <= due:
            _, _, data = heapq.heappop(inbox)
            self._process_bytes(data)
        if due >= self._next_control_t:
            elapsed = t - self._last_control_t
            self._last_control_t = t
            self._next_control_t += self.control_dt
            if self._next_control_t <= t:
                self._next_control_t = t + self.control_dt
            self._control_tick(max(elapsed, self.dt))
        streams = self.streams
        if due >= streams.next_due:  # StreamScheduler.pop_due's own test, without the call
            for msg_id in streams.pop_due(t):
                self._emit_stream(msg_id)

    # --- output ---------------------------------------------------------------

    def send(self, msg: Any) -> None:
        """Queue a message for the client, delivered after the link's latency."""
        if self._down_until > self.plant.t:
            return  # rebooting: nothing goes out
        self._queue_frame(self.codec.encode(msg))

    def _queue_frame(self, data: bytes) -> None:
        self._seq += 1
        heapq.heappush(self._outbox, (self.plant.t + self.link.latency_s, self._seq, data))

    def _emit_stream(self, msg_id: int) -> None:
        if msg_id in GAPPED_STREAMS and self.link.silenced(self.plant.t):
            return
        if not self.stream_allowed(msg_id):
            return
        framer = self._framers.get(msg_id)
        if framer is not None:
            if self._down_until <= self.plant.t:
                self._queue_frame(framer())
            return
        msg = self._builders[msg_id]()
        if msg is not None:
            self.send(msg)

    def send_message_now(self, msg_id: int) -> bool:
        """Answer MAV_CMD_REQUEST_MESSAGE: False when the message cannot be produced now."""
        builder = self._builders.get(msg_id)
        if builder is None or not self.stream_allowed(msg_id):
            return False
        msg = builder()
        if msg is None:
            return False
        self.send(msg)
        return True

    def statustext(self, severity: int, text: str) -> None:
        self.send(telemetry.statustext(severity, text))

    # --- input ----------------------------------------------------------------

    def _process_bytes(self, data: bytes) -> None:
        if self._down_until > self.plant.t:
            return  # rebooting: nothing is heard
        codec = self.codec
        target = codec.attitude_target(data)
        if target is not None:  # the 100 Hz+ setpoint, unpacked without pymavlink
            self._on_set_attitude_target(target)
            return
        handlers = self._handlers
        for msg in codec.parse(data):  # (decode's fast path has just said "not that")
            handler = handlers.get(msg.get_msgId())  # BAD_DATA (id -1) has none: ignored
            if handler is not None:
                handler(msg)

    def _for_us(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.codec.system_id) and target_component in (
            0,
            self.codec.component_id,
        )

    def _on_command_long(self, msg: Any) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        params = (
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            msg.param5,
            msg.param6,
            msg.param7,
        )
        self._run_command(Command(msg.command, params, msg.get_srcSystem(), msg.get_srcComponent()))

    def _on_command_int(self, msg: Any) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        params = (
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            float(msg.x),
            float(msg.y),
            msg.z,
        )
        self._run_command(
            Command(msg.command, params, msg.get_srcSystem(), msg.get_srcComponent(), True)
        )

    def _run_command(self, cmd: Command) -> None:
        result = self.handle_command(cmd)
        acks = self.fcfg.set_mode_acks if cmd.command == mavlink.MAV_CMD_DO_SET_MODE else 1
        for _ in range(acks):
            self.send(
                mavlink.MAVLink_command_ack_message(
                    cmd.command, result, 0, 0, cmd.source_system, cmd.source_component
                )
            )

    def handle_command(self, cmd: Command) -> int:
        """Common commands; flavours extend it. Anything unknown is UNSUPPORTED."""
        c = cmd.command
        if c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._cmd_set_message_interval(cmd)
        if c == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            return self._cmd_get_message_interval(cmd)
        if c == mavlink.MAV_CMD_REQUEST_MESSAGE:
            return ACCEPTED if self.send_message_now(cmd.i(1)) else FAILED
        if c == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.send_message_now(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            return ACCEPTED
        if c == mavlink.MAV_CMD_GET_HOME_POSITION:
            return (
                ACCEPTED if self.send_message_now(mavlink.MAVLINK_MSG_ID_HOME_POSITION) else FAILED
            )
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._cmd_arm_disarm(cmd)
        if c == mavlink.MAV_CMD_DO_SET_MODE:
            return self.cmd_set_mode(cmd)
        if c == mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            return self._cmd_reboot(cmd)
        return UNSUPPORTED

    # --- reboot (issue 5) --------------------------------------------------------

    reboot_refused_result: int = DENIED
    reboot_delay_s: float = 0.4
    """the ack goes out, then the board resets this much later"""

    def _cmd_reboot(self, cmd: Command) -> int:
        """PREFLIGHT_REBOOT_SHUTDOWN: param1 0 does nothing, 1 reboots, refused while armed
        (PX4 Commander.cpp ``(param1 == 1) && !isArmed()``; ArduPilot GCS_Common.cpp
        ``handle_preflight_reboot``: "refuse reboot when armed").

        ArduPilot's watchdog test (params 42, 24, 71, 93: the main loop locks up until the
        watchdog resets the board) reboots at once, armed or not, and is never answered:
        it is how a test makes either face reboot mid-flight, as a brownout would.
        """
        if (cmd.p(1), cmd.p(2), cmd.p(3), cmd.p(4)) == (42.0, 24.0, 71.0, 93.0):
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
        self.position_loop.reset()
        self.vertical_loop.reset()
        self.link.gap_until = -math.inf
        self._snapshot_cache = None
        self.streams = StreamScheduler(
            {STREAMABLE[name]: hz for name, hz in self.fcfg.streams_hz.items()}, now
        )
        self.codec.mav.seq = 0
        self.on_reboot()

    def _cmd_set_message_interval(self, cmd: Command) -> int:
        """Interval in µs: -1 stops, 0 restores the default (common.xml)."""
        msg_id = cmd.i(1)
        interval_us = cmd.p(2)
        if msg_id not in self._builders or msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return FAILED
        if interval_us == -1:
            self.streams.set_interval(msg_id, None, self.now)
        elif interval_us == 0:
            self.streams.restore_default(msg_id, self.now)
        elif interval_us > 0:
            self.streams.set_interval(msg_id, max(interval_us * 1e-6, self.dt), self.now)
        else:
            return DENIED
        return ACCEPTED

    def _cmd_get_message_interval(self, cmd: Command) -> int:
        msg_id = cmd.i(1)
        if msg_id not in self._builders:
            return FAILED
        interval = self.streams.interval(msg_id)
        self.send(
            mavlink.MAVLink_message_interval_message(
                msg_id, -1 if interval is None else round(interval * 1e6)
            )
        )
        return ACCEPTED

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
        return UNSUPPORTED if self.flavour == "ardupilot" else TEMPORARILY_REJECTED

    def _on_set_attitude_target(self, msg: Any) -> None:
        # every setpoint comes through here (100 Hz+): _for_us, inlined
        ts, tc = msg.target_system, msg.target_component
        if (ts and ts != self.codec.system_id) or (tc and tc != self.codec.component_id):
            return
        q = msg.q
        q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
        rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        thrust = msg.thrust
        # a finite sum means every term is finite (NaN and inf propagate; PX4 and
        # ArduPilot drop non-finite targets); only a huge finite overflow needs the slow check
        total = q0 + q1 + q2 + q3 + rates[0] + rates[1] + rates[2] + thrust
        if not math.isfinite(total) and not all(
            math.isfinite(v) for v in (q0, q1, q2, q3, *rates, thrust)
        ):
            return
        self.on_attitude_target(
            AttitudeTarget(self.plant.t, msg.type_mask, (q0, q1, q2, q3), rates, thrust)
        )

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

    def _on_timesync(self, msg: Any) -> None:
        """Answer requests (tc1 == 0) with our boot time in ns, as PX4 and ArduPilot do."""
        if msg.tc1 != 0:
            return
        now_ns = int(self.uptime * 1e9)
        self.send(mavlink.MAVLink_timesync_message(now_ns, msg.ts1))

    def _on_param_request_list(self, msg: Any) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        for index in range(len(self.params)):
            param = self.params.by_index(index)
            if param is not None:
                self.send(self.params.param_value_message(param))

    def _on_param_request_read(self, msg: Any) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        if msg.param_index >= 0:
            param = self.params.by_index(msg.param_index)
        else:
            param = self.params.by_name(_param_name(msg.param_id))
        if param is not None:
            self.send(self.params.param_value_message(param))

    def _on_param_set(self, msg: Any) -> None:
        """Unknown names are ignored without an answer, as both autopilots do."""
        if not self._for_us(msg.target_system, msg.target_component):
            return
        param = self.params.set_from_wire(_param_name(msg.param_id), msg.param_value)
        if param is not None:
            self.on_param_changed(param.name)
            self.send(self.params.param_value_message(param))

    def _on_set_mode_message(self, msg: Any) -> None:
        """Legacy SET_MODE: the same transition as DO_SET_MODE, without an ack."""
        if msg.target_system not in (0, self.codec.system_id):
            return
        cmd = Command(
            mavlink.MAV_CMD_DO_SET_MODE,
            (float(msg.base_mode), float(msg.custom_mode), 0.0, 0.0, 0.0, 0.0, 0.0),
            msg.get_srcSystem(),
            msg.get_srcComponent(),
        )
        self.set_mode_from_message(cmd)

    def _on_request_data_stream(self, msg: Any) -> None:
        """Legacy streams: ArduPilot honours them, PX4 ignores the message."""

    # --- arming ---------------------------------------------------------------

    arming_refused_result: int = TEMPORARILY_REJECTED
    disarm_refused_text: str = "Disarming denied: not landed"

    def arming_refusal(self) -> str | None:
        """Why arming would be refused now (a STATUSTEXT), or None when it would pass."""
        if not self.estimator_ready:
            return "Arming denied: estimator not ready"
        return None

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

    # --- periodic work --------------------------------------------------------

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

    def landed_for(self) -> float:
        """Seconds the armed vehicle has been on the ground (0 while flying or disarmed)."""
        return self.now - self.landed_since

    def _apply_idle(self) -> None:
        self.plant.set_rate_setpoint((0.0, 0.0, 0.0), 0.0)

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
            if landed and not control.target.climbs_from(s.position_ned[2]):
                self._apply_idle()  # on the ground with nothing to climb to: stay idle
                self.position_loop.reset()
                return
            self.plant.set_attitude_setpoint(q, thrust)
            return
        if isinstance(control, ClimbRate):
            if landed and control.climb_rate_down >= 0.0:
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

    def hold_here(self, climb_rate_down: float | None = None, down: float | None = None) -> Hold:
        """A Hold at the current position and heading."""
        s = self.snapshot()
        n, e, d = s.position_ned
        return Hold(HoldTarget(n, e, d if down is None else down, s.euler[2], climb_rate_down))

    # --- builders common to both ----------------------------------------------

    def _build_heartbeat(self) -> Any:
        base_mode, custom_mode, system_status = self.heartbeat_fields()
        return telemetry.heartbeat(self.autopilot_type, base_mode, custom_mode, system_status)

    def _build_sys_status(self) -> Any:
        return telemetry.sys_status(self.estimator_ready, self.armed or self.prearm_ok())

    def _build_local_position(self) -> Any:
        return telemetry.local_position_ned(self.snapshot())

    def _build_global_position(self) -> Any:
        if not self.estimator_ready or self.home_ned is None:
            return None
        return telemetry.global_position_int(self.snapshot(), self.common.home, self.home_ned[2])

    def _build_estimator_status(self) -> Any:
        return telemetry.estimator_status(self.uptime, self.estimator_ready)

    def _build_home_position(self) -> Any:
        if self.home_ned is None:
            return None
        return telemetry.home_position(self.common.home, self.home_ned, self.uptime)

    def _build_current_mode(self) -> Any:
        return None

    def _build_autopilot_version(self) -> Any:
        v = self.fcfg.version
        return telemetry.autopilot_version(
            self.capabilities, (v.major, v.minor, v.patch), 0x4D4F434B
        )

    # --- flavour hooks --------------------------------------------------------

    def heartbeat_fields(self) -> tuple[int, int, int]:
        """(base_mode, custom_mode, system_status) of HEARTBEAT."""
        raise NotImplementedError

    def mode_name(self) -> str:
        """The current mode as the autopilot's tools name it (logs and tests)."""
        raise NotImplementedError

    def landed_state(self) -> int:
        if self.landed():
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def stream_allowed(self, msg_id: int) -> bool:
        return True

    def cmd_set_mode(self, cmd: Command) -> int:
        return UNSUPPORTED

    def set_mode_from_message(self, cmd: Command) -> None:
        self.cmd_set_mode(cmd)

    def on_attitude_target(self, target: AttitudeTarget) -> None:
        pass

    def on_param_changed(self, name: str) -> None:
        pass

    def on_armed(self) -> None:
        pass

    def on_disarmed(self) -> None:
        pass

    def on_reboot(self) -> None:
        """Back to the flavour's boot state (modes, take-off, landing)."""

    def on_estimator_ready(self) -> None:
        pass

    def tick(self, dt: float, landed: bool) -> None:
        pass

    def hover_thrust_param(self) -> float:
        return 0.5

    def max_climb_rate(self) -> float:
        return 2.5

    def max_descent_rate(self) -> float:
        return 1.5

    def describe_stream_rates(self) -> dict[str, float]:
        """Current stream rates in Hz, by message name (for logs and tests)."""
        rates: dict[str, float] = {}
        for msg_id, name in NAME_OF.items():
            interval = self.streams.interval(msg_id)
            if interval:
                rates[name] = 1.0 / interval
        return rates


def _param_name(raw: bytes | str) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\0", 1)[0]
