"""What the mock autopilot says on MAVLink: the handlers of what arrives, the commands
common to both flavours, and the builders of what it sends.

``MavlinkHandlers`` turns decoded messages into calls on the flight state machine
(:mod:`.state_machine`) and the flavour hooks of
:class:`~mavdq.sim.autopilot.base.MockAutopilot`; it keeps no state of its own beyond
its dispatch tables (``_handlers`` by message id, ``_builders`` and ``_framers`` by
streamed message id).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Generic

from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot import telemetry
from mavdq.sim.autopilot.commands import ACCEPTED, DENIED, FAILED, UNSUPPORTED, Command
from mavdq.sim.autopilot.controls import AttitudeTarget
from mavdq.sim.autopilot.state_machine import ModeT
from mavdq.sim.autopilot.telemetry import Snapshot

if TYPE_CHECKING:
    from mavdq.link.endpoint import Message
    from mavdq.sim.autopilot.codec import AutopilotCodec, FastAttitudeTarget
    from mavdq.sim.autopilot.config import CommonConfig, Flavour, FlavourConfig
    from mavdq.sim.autopilot.params import ParamTable
    from mavdq.sim.autopilot.streams import StreamScheduler
    from mavdq.sim.physics.plant import Plant


class MavlinkHandlers(Generic[ModeT]):
    """Inbound handlers, command dispatch and telemetry builders (a mixin of ``MockAutopilot``)."""

    # from the other parts of MockAutopilot
    plant: Plant
    codec: AutopilotCodec
    params: ParamTable
    streams: StreamScheduler
    common: CommonConfig
    flavour: Flavour
    fcfg: FlavourConfig
    dt: float
    armed: bool
    home_ned: tuple[float, float, float] | None
    autopilot_type: int
    capabilities: int
    land_mode: ModeT
    rtl_mode: ModeT
    _down_until: float
    accepted_systems: frozenset[int] | None
    ground_station_heard_at: float | None
    from_ground_station: Callable[[Message], bool]
    unsent_messages: frozenset[int]
    estimator_ready: bool
    estimator_resets_at_boot: int
    send: Callable[[Message], None]
    send_message_now: Callable[[int], bool]
    snapshot: Callable[[], Snapshot]
    last_snapshot: Callable[[], Snapshot | None]
    if TYPE_CHECKING:  # EventScheduler's clock

        @property
        def now(self) -> float: ...

        @property
        def uptime(self) -> float: ...

    def _init_handlers(self) -> None:
        self._handlers: dict[int, Callable[[Message], None]] = {
            mavlink.MAVLINK_MSG_ID_COMMAND_LONG: self._on_command_long,
            mavlink.MAVLINK_MSG_ID_COMMAND_INT: self._on_command_int,
            mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: self._on_set_attitude_target,
            mavlink.MAVLINK_MSG_ID_TIMESYNC: self._on_timesync,
            mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._on_param_request_list,
            mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._on_param_request_read,
            mavlink.MAVLINK_MSG_ID_PARAM_SET: self._on_param_set,
            mavlink.MAVLINK_MSG_ID_SET_MODE: self._on_set_mode_message,
            mavlink.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: self._on_request_data_stream,
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._on_heartbeat,
        }
        self._builders: dict[int, Callable[[], Message | None]] = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._build_heartbeat,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self._build_sys_status,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: lambda: telemetry.attitude(self.snapshot()),
            mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: lambda: telemetry.attitude_quaternion(
                self.snapshot()
            ),
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._build_local_position,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._build_global_position,
            mavlink.MAVLINK_MSG_ID_ODOMETRY: self._build_odometry,
            self.estimator_report_id: self.build_estimator_report,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: lambda: telemetry.extended_sys_state(
                self.landed_state()
            ),
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self._build_home_position,
            mavlink.MAVLINK_MSG_ID_CURRENT_MODE: self._build_current_mode,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._build_autopilot_version,
            mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: lambda: telemetry.system_time(self.now),
        }
        for msg_id in self.unsent_messages:
            del self._builders[msg_id]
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

    def statustext(self, severity: int, text: str) -> None:
        self.send(telemetry.statustext(severity, text))

    # --- input ----------------------------------------------------------------

    def _process_bytes(self, data: bytes) -> None:
        if self._down_until > self.plant.t:
            return  # rebooting: nothing is heard
        codec = self.codec
        # Senders whose packets are handled (None: all), dropped without an answer
        # otherwise, as ArduPilot's GCS_MAVLINK::accept_packet drops them. RADIO and
        # RADIO_STATUS, which it always takes, have no handler here.
        only = self.accepted_systems
        target = codec.attitude_target(data)
        if target is not None:  # the 100 Hz+ setpoint, unpacked without pymavlink
            if only is None or target.src_system in only:
                self._on_set_attitude_target(target)
            return
        handlers = self._handlers
        for msg in codec.parse(data):  # (decode's fast path has just said "not that")
            handler = handlers.get(msg.get_msgId())  # BAD_DATA (id -1) has none: ignored
            if handler is not None and (only is None or msg.get_srcSystem() in only):
                handler(msg)

    def _on_heartbeat(self, msg: Message) -> None:
        """A ground station's HEARTBEAT keeps the link to one alive (the flavour says whose
        counts: :meth:`~mavdq.sim.autopilot.base.MockAutopilot.from_ground_station`)."""
        if self.from_ground_station(msg):
            self.ground_station_heard_at = self.now

    def _for_us(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.codec.system_id) and target_component in (
            0,
            self.codec.component_id,
        )

    def _on_command_long(self, msg: Message) -> None:
        self._on_command(msg, msg.param5, msg.param6, msg.param7, is_int=False)

    def _on_command_int(self, msg: Message) -> None:
        """COMMAND_INT's x and y (degE7 or local) become floats in params 5 and 6."""
        self._on_command(msg, float(msg.x), float(msg.y), msg.z, is_int=True)

    def _on_command(self, msg: Message, p5: float, p6: float, p7: float, is_int: bool) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        params = (msg.param1, msg.param2, msg.param3, msg.param4, p5, p6, p7)
        cmd = Command(msg.command, params, msg.get_srcSystem(), msg.get_srcComponent(), is_int)
        result = self.handle_command(cmd)
        acks = self.fcfg.set_mode_acks if cmd.command == mavlink.MAV_CMD_DO_SET_MODE else 1
        for _ in range(acks):
            self.send(
                mavlink.MAVLink_command_ack_message(
                    cmd.command, result, 0, 0, cmd.source_system, cmd.source_component
                )
            )

    def handle_command(self, cmd: Command) -> int:
        """The MAV_RESULT of a command; the flavours answer through their hooks.

        Anything unknown is UNSUPPORTED, as both autopilots answer it.
        """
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
        if c == mavlink.MAV_CMD_NAV_TAKEOFF:
            return self.cmd_takeoff(cmd)
        if c == mavlink.MAV_CMD_NAV_LAND:
            return self.set_mode(self.land_mode)
        if c == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.set_mode(self.rtl_mode)
        if c == mavlink.MAV_CMD_DO_FLIGHTTERMINATION:
            return self.cmd_flight_termination(cmd)
        return UNSUPPORTED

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

    def _on_set_attitude_target(self, msg: FastAttitudeTarget | Message) -> None:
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

    def _on_timesync(self, msg: Message) -> None:
        """Answer requests (tc1 == 0) with our boot time in ns, as PX4 and ArduPilot do."""
        if msg.tc1 != 0:
            return
        now_ns = int(self.uptime * 1e9)
        self.send(mavlink.MAVLink_timesync_message(now_ns, msg.ts1))

    def _on_param_request_list(self, msg: Message) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        for index in range(len(self.params)):
            param = self.params.by_index(index)
            if param is not None:
                self.send(self.params.param_value_message(param))

    def _on_param_request_read(self, msg: Message) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        if msg.param_index >= 0:
            param = self.params.by_index(msg.param_index)
        else:
            param = self.params.by_name(_param_name(msg.param_id))
        if param is not None:
            self.send(self.params.param_value_message(param))

    def _on_param_set(self, msg: Message) -> None:
        """Unknown names are ignored without an answer, as both autopilots do."""
        if not self._for_us(msg.target_system, msg.target_component):
            return
        param = self.params.set_from_wire(_param_name(msg.param_id), msg.param_value)
        if param is not None:
            self.on_param_changed(param.name)
            self.send(self.params.param_value_message(param))

    def _on_set_mode_message(self, msg: Message) -> None:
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

    def _on_request_data_stream(self, msg: Message) -> None:
        """Legacy streams: ArduPilot honours them, PX4 ignores the message."""

    # --- builders common to both ----------------------------------------------

    def _build_heartbeat(self) -> mavlink.MAVLink_heartbeat_message:
        base_mode, custom_mode, system_status = self.heartbeat_fields()
        return telemetry.heartbeat(self.autopilot_type, base_mode, custom_mode, system_status)

    def _build_sys_status(self) -> mavlink.MAVLink_sys_status_message:
        return telemetry.sys_status(
            self.estimator_ready,
            self.armed or self.prearm_ok(),
            telemetry.rc_receiver_bits(self.flavour, self.fcfg.rc_present),
            self.flavour,
        )

    def _build_local_position(self) -> mavlink.MAVLink_local_position_ned_message:
        return telemetry.local_position_ned(self.snapshot())

    def _build_global_position(self) -> mavlink.MAVLink_global_position_int_message | None:
        if not self.estimator_ready or self.home_ned is None:
            return None
        return telemetry.global_position_int(self.snapshot(), self.common.home, self.home_ned[2])

    def _build_odometry(self) -> mavlink.MAVLink_odometry_message | None:
        """The estimate last measured, with its reset count. EKF2 publishes
        vehicle_odometry with vehicle_local_position, one update for both: so ODOMETRY's
        own instants take no new measurement (nor a noise draw of their own)."""
        snap = self.last_snapshot()
        if snap is None:
            return None
        estimator = self.plant.estimator
        resets = 0 if estimator is None else estimator.resets - self.estimator_resets_at_boot
        return telemetry.odometry(snap, resets)

    estimator_report_id: int = mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS
    """the message the face reports its estimator's state in (PX4's, unless overridden)"""

    def build_estimator_report(self) -> Message:
        report: Message = telemetry.estimator_status(self.uptime, self.estimator_ready)
        return report

    def _build_home_position(self) -> mavlink.MAVLink_home_position_message | None:
        if self.home_ned is None:
            return None
        return telemetry.home_position(self.common.home, self.home_ned, self.uptime)

    def _build_current_mode(self) -> Message | None:
        return None

    def _build_autopilot_version(self) -> mavlink.MAVLink_autopilot_version_message:
        v = self.fcfg.version
        return telemetry.autopilot_version(
            self.capabilities, (v.major, v.minor, v.patch), 0x4D4F434B
        )

    # from the flight state machine and the flavour hooks of MockAutopilot
    _cmd_arm_disarm: Callable[[Command], int]
    _cmd_reboot: Callable[[Command], int]
    prearm_ok: Callable[[], bool]
    heartbeat_fields: Callable[[], tuple[int, int, int]]
    landed_state: Callable[[], int]
    cmd_set_mode: Callable[[Command], int]
    set_mode: Callable[[ModeT], int]
    set_mode_from_message: Callable[[Command], None]
    cmd_takeoff: Callable[[Command], int]
    cmd_flight_termination: Callable[[Command], int]
    on_attitude_target: Callable[[AttitudeTarget], None]
    on_param_changed: Callable[[str], None]


def _param_name(raw: bytes | str) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\0", 1)[0]
