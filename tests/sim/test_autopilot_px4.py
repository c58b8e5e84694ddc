"""The PX4 face in lockstep: a pymavlink client script against the real mock and plant.

Virtual time only (LockstepMock); every packet goes through MAVLink encoding and a
pymavlink parser on the client side, as a real offboard client would see it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot import build_autopilot, create_autopilot, load_autopilot_config
from mavdq.sim.lockstep import LockstepMock
from mavdq.sim.physics import Plant, load_mock_config

R = mavlink
OFFBOARD_MAIN = 6


class Client:
    """A GCS-side pymavlink parser/encoder driving a LockstepMock."""

    def __init__(self, mock: LockstepMock) -> None:
        self.mock = mock
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True
        self.log: list[tuple[float, Any]] = []

    def send(self, msg: Any) -> None:
        self.mock.send(msg.pack(self.mav))

    def command(self, command: int, *params: float) -> None:
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        self.send(self.mav.command_long_encode(1, 1, command, 0, *p))

    def run(self, seconds: float, on_msg: Callable[[float, Any], None] | None = None) -> list[Any]:
        """Advance ``seconds`` of virtual time; return every decoded message."""
        end = self.mock.now + seconds
        got: list[Any] = []
        while True:
            item = self.mock.next_packet(end)
            if item is None:
                return got
            for msg in self.mav.parse_buffer(item[1]) or ():
                got.append(msg)
                self.log.append((item[0], msg))
                if on_msg is not None:
                    on_msg(item[0], msg)

    def ack(self, command: int, seconds: float = 0.2) -> list[int]:
        return [
            m.result
            for m in self.run(seconds)
            if m.get_type() == "COMMAND_ACK" and m.command == command
        ]

    def rate_setpoint(
        self, rates: tuple[float, float, float], thrust: float, mask: int = 128
    ) -> None:
        self.send(
            self.mav.set_attitude_target_encode(
                int(self.mock.now * 1000), 1, 1, mask, (1.0, 0.0, 0.0, 0.0), *rates, thrust
            )
        )

    def stream_setpoints(
        self, seconds: float, rates: tuple[float, float, float], thrust: float, hz: float = 50.0
    ) -> list[Any]:
        got: list[Any] = []
        end = self.mock.now + seconds
        while self.mock.now < end - 1e-9:
            self.rate_setpoint(rates, thrust)
            got.extend(self.run(1.0 / hz))
        return got


def of_type(msgs: list[Any], kind: str) -> list[Any]:
    return [m for m in msgs if m.get_type() == kind]


def make_px4(scenario: str = "calm", **px4: Any) -> tuple[Client, Any]:
    """A PX4 mock with some ``px4`` section values overridden (frozen config: copied)."""
    config = load_autopilot_config()
    if px4:
        config = config.model_copy(update={"px4": config.px4.model_copy(update=px4)})
    plant = Plant(load_mock_config("configs/mock-x650.yaml", scenario=scenario), seed=3)
    autopilot = create_autopilot("px4", plant, config)
    return Client(LockstepMock(autopilot)), autopilot


def test_heartbeat_identifies_px4_and_packs_the_mode() -> None:
    client, _ = make_px4()
    beats = of_type(client.run(2.5), "HEARTBEAT")
    assert len(beats) in (2, 3)  # 1 Hz
    hb = beats[-1]
    assert hb.autopilot == R.MAV_AUTOPILOT_PX4
    assert hb.type == R.MAV_TYPE_QUADROTOR
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.base_mode & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & R.MAV_MODE_FLAG_SAFETY_ARMED
    # Hold = AUTO (4) / LOITER (3): main mode in bits 16-23, sub mode in bits 24-31
    assert hb.custom_mode == (3 << 24) | (4 << 16)
    assert hb.system_status == R.MAV_STATE_STANDBY


def test_arming_is_refused_until_the_estimator_is_ready() -> None:
    client, autopilot = make_px4(estimator_ready_s=1.0)
    status = of_type(client.run(0.5), "SYS_STATUS")
    assert status and not status[-1].onboard_control_sensors_health & R.MAV_SYS_STATUS_PREARM_CHECK
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_TEMPORARILY_REJECTED]
    assert not autopilot.armed
    msgs = client.run(1.5)
    assert (
        of_type(msgs, "SYS_STATUS")[-1].onboard_control_sensors_health
        & R.MAV_SYS_STATUS_PREARM_CHECK
    )
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_ACCEPTED]
    hb = of_type(client.run(1.1), "HEARTBEAT")[-1]
    assert hb.base_mode & R.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == R.MAV_STATE_ACTIVE


def test_local_position_streams_from_boot_but_is_valid_only_when_ready() -> None:
    client, _ = make_px4(estimator_ready_s=1.0)
    early = client.run(0.9)
    assert len(of_type(early, "LOCAL_POSITION_NED")) > 20  # 30 Hz from boot
    assert all(not m.flags & R.ESTIMATOR_POS_HORIZ_REL for m in of_type(early, "ESTIMATOR_STATUS"))
    assert of_type(early, "GLOBAL_POSITION_INT") == []
    late = client.run(1.2)
    flags = of_type(late, "ESTIMATOR_STATUS")[-1].flags
    assert flags & R.ESTIMATOR_POS_HORIZ_REL and flags & R.ESTIMATOR_VELOCITY_VERT
    assert of_type(late, "GLOBAL_POSITION_INT")


def test_odometry_streams_the_last_estimate_and_counts_its_resets() -> None:
    """PX4's onboard link streams ODOMETRY at 30 Hz (mavlink_main.cpp), from the same EKF2
    update as LOCAL_POSITION_NED; its reset_counter steps with each position reset."""
    client, autopilot = make_px4("estimator")
    msgs = client.run(40.0)
    odometry = of_type(msgs, "ODOMETRY")
    assert len(odometry) == pytest.approx(30 * 40, abs=2)
    positions = {m.time_boot_ms: m for m in of_type(msgs, "LOCAL_POSITION_NED")}
    for msg in odometry:  # both at 30 Hz, on the same instants: the same estimate
        ms = msg.time_usec // 1000
        position = positions.get(ms) or positions[ms - 1]  # (LPN truncates t to the ms)
        assert (msg.x, msg.y, msg.z) == (position.x, position.y, position.z)
        assert msg.frame_id == R.MAV_FRAME_LOCAL_NED
        assert msg.child_frame_id == R.MAV_FRAME_BODY_FRD
    resets = autopilot.plant.estimator.reset_log
    counters = [m.reset_counter for m in odometry]
    assert len(resets) >= 1 and counters[-1] == len(resets)
    assert all(b - a in (0, 1) for a, b in itertools.pairwise(counters))


def test_a_rebooted_estimator_counts_its_resets_from_zero() -> None:
    client, autopilot = make_px4("estimator")
    client.run(40.0)
    before = autopilot.plant.estimator.resets
    assert before >= 1
    client.command(R.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
    counters = [m.reset_counter for m in of_type(client.run(6.0), "ODOMETRY")]
    assert counters and counters[-1] == autopilot.plant.estimator.resets - before


def test_odometry_takes_no_measurement_of_its_own() -> None:
    """At its own instants ODOMETRY reports the estimate last measured: with the control
    streams at 100 Hz, the mock's noise sequence is the same with ODOMETRY as without."""

    def flown(odometry_hz: float) -> list[tuple[float, float, float]]:
        streams = {**load_autopilot_config().px4.streams_hz, "ODOMETRY": odometry_hz}
        client, _ = make_px4("default", streams_hz=streams)
        for msg_id in (R.MAVLINK_MSG_ID_ATTITUDE, R.MAVLINK_MSG_ID_LOCAL_POSITION_NED):
            client.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 10_000)
        msgs = client.run(5.0)
        assert (len(of_type(msgs, "ODOMETRY")) > 100) == (odometry_hz > 0)
        return [(m.x, m.y, m.vx) for m in of_type(msgs, "LOCAL_POSITION_NED")]

    assert flown(30.0) == flown(0.0)


def test_offboard_without_setpoints_is_taken_disarmed_and_refused_at_arming() -> None:
    """PX4 allows every mode change while disarmed (UserModeIntention::change); what the
    missing setpoint stream stops is the arming, and, armed, the switch itself."""
    client, autopilot = make_px4(estimator_ready_s=0.5)
    client.run(0.6)
    client.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD_MAIN)
    # PX4 answers DO_SET_MODE twice
    assert client.ack(R.MAV_CMD_DO_SET_MODE) == [R.MAV_RESULT_ACCEPTED] * 2
    assert autopilot.mode_name() == "OFFBOARD"
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    msgs = client.run(0.2)
    refusals = [m.result for m in of_type(msgs, "COMMAND_ACK")]
    assert refusals == [R.MAV_RESULT_TEMPORARILY_REJECTED] and not autopilot.armed
    assert any("no offboard signal" in m.text for m in of_type(msgs, "STATUSTEXT"))
    client.stream_setpoints(0.3, (0.0, 0.0, 0.0), 0.0)
    client.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD_MAIN)
    client.rate_setpoint((0.0, 0.0, 0.0), 0.0)
    assert client.ack(R.MAV_CMD_DO_SET_MODE, 0.05) == [R.MAV_RESULT_ACCEPTED] * 2
    msgs = client.stream_setpoints(1.1, (0.0, 0.0, 0.0), 0.0)
    hb = of_type(msgs, "HEARTBEAT")[-1]
    assert (hb.custom_mode >> 16) & 0xFF == OFFBOARD_MAIN
    assert autopilot.mode_name() == "OFFBOARD"
    current = of_type(msgs, "CURRENT_MODE")
    assert current and all(m.custom_mode == hb.custom_mode for m in current)


def _fly_offboard(client: Client, climb_s: float = 1.5) -> None:
    """Arm, enter offboard with a setpoint stream, climb for ``climb_s``."""
    client.stream_setpoints(0.3, (0.0, 0.0, 0.0), 0.0)
    client.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD_MAIN)
    client.stream_setpoints(0.1, (0.0, 0.0, 0.0), 0.0)
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    client.stream_setpoints(climb_s, (0.0, 0.0, 0.0), 0.75)


def test_body_rate_setpoints_turn_the_vehicle_the_right_way() -> None:
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(0.3)
    _fly_offboard(client, climb_s=1.0)
    assert not autopilot.landed()
    msgs = client.stream_setpoints(0.4, (0.5, 0.0, 0.0), 0.62)
    attitude = of_type(msgs, "ATTITUDE")
    assert attitude[-1].roll > attitude[0].roll + 0.05  # positive p rolls right (FRD)
    assert attitude[-1].rollspeed > 0.3
    msgs = client.stream_setpoints(0.4, (-0.5, 0.0, 0.3), 0.62)
    attitude = of_type(msgs, "ATTITUDE")
    assert attitude[-1].rollspeed < -0.3
    assert attitude[-1].yawspeed > 0.1  # positive r yaws clockwise seen from above (NED)


@pytest.mark.parametrize(
    ("action", "mode", "custom_mode"),
    [
        # PX4 1.15 failsafe.cpp fromOffboardLossActParam: 0 Position (the default) is
        # POSCTL, flown without RC on centred sticks; 5 is Hold (AUTO.LOITER)
        pytest.param(None, "POSCTL", 3 << 16, id="default-position"),
        pytest.param(5, "HOLD", (3 << 24) | (4 << 16), id="5-hold"),
    ],
)
def test_offboard_loss_falls_back_after_com_of_loss_t_and_holds(
    action: int | None, mode: str, custom_mode: int
) -> None:
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(0.3)
    if action is not None:
        client.send(
            client.mav.param_set_encode(
                1, 1, b"COM_OBL_RC_ACT", _bytewise_int(action), R.MAV_PARAM_TYPE_INT32
            )
        )
    _fly_offboard(client)
    loss_t = autopilot.params.get("COM_OF_LOSS_T")
    stopped = client.mock.now
    client.run(loss_t + 0.5)
    failsafe = [
        t
        for t, m in client.log
        if t >= stopped and m.get_type() == "STATUSTEXT" and "offboard" in m.text.lower()
    ]
    assert failsafe and loss_t - 0.05 <= failsafe[0] - stopped <= loss_t + 0.05
    assert autopilot.mode_name() == mode
    assert autopilot.armed and not autopilot.landed()
    hb = of_type(client.run(1.1), "HEARTBEAT")[-1]
    assert hb.custom_mode == custom_mode
    # and it holds: height stays within a metre over the next seconds
    heights = [-m.z for m in of_type(client.run(3.0), "LOCAL_POSITION_NED")]
    assert max(heights[-30:]) - min(heights[-30:]) < 1.0


def test_offboard_loss_with_land_action_lands_and_disarms() -> None:
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(0.3)
    client.send(
        client.mav.param_set_encode(
            1, 1, b"COM_OBL_RC_ACT", _bytewise_int(4), R.MAV_PARAM_TYPE_INT32
        )
    )
    _fly_offboard(client, climb_s=1.0)
    client.run(2.0)
    assert autopilot.mode_name() == "LAND"
    states = {m.landed_state for m in of_type(client.run(1.0), "EXTENDED_SYS_STATE")}
    assert R.MAV_LANDED_STATE_LANDING in states
    client.run(8.0)
    assert autopilot.landed() and not autopilot.armed  # COM_DISARM_LAND after touchdown


def test_auto_disarm_when_no_takeoff_follows_arming() -> None:
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(0.3)
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_ACCEPTED]
    preflight = autopilot.params.get("COM_DISARM_PRFLT")
    client.run(preflight - 0.5)
    assert autopilot.armed
    msgs = client.run(1.0)
    assert not autopilot.armed
    assert any("preflight" in m.text for m in of_type(msgs, "STATUSTEXT"))


def test_unsupported_command_is_acknowledged_unsupported() -> None:
    client, _ = make_px4()
    client.command(R.MAV_CMD_DO_SET_SERVO, 1, 1500)
    assert client.ack(R.MAV_CMD_DO_SET_SERVO) == [R.MAV_RESULT_UNSUPPORTED]
    client.send(
        client.mav.command_int_encode(1, 1, 0, R.MAV_CMD_DO_REPOSITION, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    )
    assert client.ack(R.MAV_CMD_DO_REPOSITION) == [R.MAV_RESULT_UNSUPPORTED]


def test_manual_modes_are_refused_without_rc() -> None:
    client, _ = make_px4(estimator_ready_s=0.1)
    client.run(0.2)
    client.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3)  # POSCTL
    assert client.ack(R.MAV_CMD_DO_SET_MODE) == [R.MAV_RESULT_TEMPORARILY_REJECTED] * 2


@pytest.mark.parametrize(
    ("rc_present", "bits"),
    [(False, (0, 1, 0)), (True, (1, 1, 1))],  # (present, enabled, healthy)
)
def test_sys_status_reports_the_rc_receiver_as_px4_does(
    rc_present: bool, bits: tuple[int, int, int]
) -> None:
    # PX4 streams/SYS_STATUS.hpp: present only with valid manual control; without it the
    # "No manual control input" check makes it unhealthy and so "enabled" (required, missing).
    client, _ = make_px4(rc_present=rc_present)
    client.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_SYS_STATUS)
    status = of_type(client.run(0.2), "SYS_STATUS")[-1]
    rc = R.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    fields = (
        status.onboard_control_sensors_present,
        status.onboard_control_sensors_enabled,
        status.onboard_control_sensors_health,
    )
    assert tuple(int(bool(f & rc)) for f in fields) == bits


def _bytewise_int(value: int) -> float:
    import struct

    return struct.unpack("<f", struct.pack("<i", value))[0]


def test_param_set_get_round_trip_float_and_bytewise_int() -> None:
    client, autopilot = make_px4()
    client.send(client.mav.param_request_read_encode(1, 1, b"COM_OF_LOSS_T", -1))
    values = of_type(client.run(0.1), "PARAM_VALUE")
    assert [(v.param_id, v.param_value) for v in values] == [("COM_OF_LOSS_T", 1.0)]
    assert values[0].param_type == R.MAV_PARAM_TYPE_REAL32
    client.send(client.mav.param_set_encode(1, 1, b"COM_OF_LOSS_T", 0.5, R.MAV_PARAM_TYPE_REAL32))
    echoed = of_type(client.run(0.1), "PARAM_VALUE")
    assert [round(v.param_value, 6) for v in echoed] == [0.5]
    assert autopilot.params.get("COM_OF_LOSS_T") == pytest.approx(0.5)
    # PX4 encodes integers bytewise (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
    client.send(
        client.mav.param_set_encode(
            1, 1, b"COM_OBL_RC_ACT", _bytewise_int(5), R.MAV_PARAM_TYPE_INT32
        )
    )
    echoed = of_type(client.run(0.1), "PARAM_VALUE")
    assert echoed and echoed[0].param_value == _bytewise_int(5)
    assert autopilot.params.get("COM_OBL_RC_ACT") == 5
    client.send(client.mav.param_request_list_encode(1, 1))
    listed = of_type(client.run(0.2), "PARAM_VALUE")
    assert len(listed) == listed[0].param_count == len(autopilot.params)
    assert sorted(v.param_index for v in listed) == list(range(len(listed)))
    # an unknown name gets no answer, as on PX4
    client.send(client.mav.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, R.MAV_PARAM_TYPE_REAL32))
    assert of_type(client.run(0.1), "PARAM_VALUE") == []


def test_set_message_interval_and_request_message() -> None:
    client, _ = make_px4()
    client.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 5000)
    assert client.ack(R.MAV_CMD_SET_MESSAGE_INTERVAL, 0.01) == [R.MAV_RESULT_ACCEPTED]
    assert 190 <= len(of_type(client.run(1.0), "LOCAL_POSITION_NED")) <= 201  # 200 Hz
    client.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_ATTITUDE, -1)
    client.run(0.05)
    assert of_type(client.run(0.5), "ATTITUDE") == []
    client.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_ATTITUDE, 0)  # default again
    client.run(0.05)
    assert 45 <= len(of_type(client.run(0.5), "ATTITUDE")) <= 51  # PX4 onboard default 100 Hz
    client.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    msgs = client.run(0.1)
    version = of_type(msgs, "AUTOPILOT_VERSION")
    assert len(version) == 1
    assert version[0].capabilities & R.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert version[0].capabilities & R.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert version[0].flight_sw_version >> 24 == 1  # PX4 v1.x
    assert [m.result for m in of_type(msgs, "COMMAND_ACK")] == [R.MAV_RESULT_ACCEPTED]


def test_timesync_is_answered_with_the_boot_clock() -> None:
    client, _ = make_px4()
    client.run(1.0)
    client.send(client.mav.timesync_encode(0, 123456789))
    replies = of_type(client.run(0.05), "TIMESYNC")
    assert len(replies) == 1
    assert replies[0].ts1 == 123456789
    assert replies[0].tc1 == pytest.approx(1.0e9, abs=2e7)


def test_telemetry_latency_delays_every_packet() -> None:
    autopilot = build_autopilot("px4", scenario="default")
    latency = autopilot.link.latency_s
    assert latency > 0.0
    client = Client(LockstepMock(autopilot))
    client.run(0.5)
    for t, msg in client.log:
        if msg.get_type() == "ATTITUDE":
            assert t - msg.time_boot_ms / 1000.0 == pytest.approx(latency, abs=1.5e-3)


def test_same_seed_same_telemetry() -> None:
    def trace(seed: int) -> list[tuple[float, float]]:
        autopilot = build_autopilot("px4", scenario="default", seed=seed)
        client = Client(LockstepMock(autopilot))
        client.run(0.3)
        return [(m.roll, m.pitch) for m in of_type([m for _, m in client.log], "ATTITUDE")]

    assert trace(5) == trace(5)
    assert trace(5) != trace(6)  # sensor noise follows the seed


def test_land_command_descends_and_disarms_on_touchdown() -> None:
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(0.3)
    client.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
    assert client.ack(R.MAV_CMD_NAV_TAKEOFF) == [R.MAV_RESULT_ACCEPTED]
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    client.run(6.0)
    height = -autopilot.snapshot().position_ned[2]
    assert height == pytest.approx(autopilot.params.get("MIS_TAKEOFF_ALT"), abs=0.3)
    assert autopilot.mode_name() == "HOLD"  # AUTO.TAKEOFF hands over to Hold
    client.command(R.MAV_CMD_NAV_LAND)
    assert client.ack(R.MAV_CMD_NAV_LAND) == [R.MAV_RESULT_ACCEPTED]
    client.run(8.0)
    assert autopilot.landed() and not autopilot.armed


def _attitude_gaps(client: Client) -> list[float]:
    times = [t for t, m in client.log if m.get_type() == "ATTITUDE"]
    return [b - a for a, b in itertools.pairwise(times)]


def test_telemetry_gaps_silence_attitude_in_flight_within_gap_max() -> None:
    cfg = load_mock_config("configs/mock-x650.yaml", scenario="calm")
    telemetry = cfg.scenario.telemetry.model_copy(
        update={"gap_probability": 1.0, "gap_max_s": 0.15}
    )
    cfg = cfg.model_copy(
        update={"scenario": cfg.scenario.model_copy(update={"telemetry": telemetry})}
    )
    config = load_autopilot_config()
    config = config.model_copy(
        update={"px4": config.px4.model_copy(update={"estimator_ready_s": 0.1})}
    )
    autopilot = create_autopilot("px4", Plant(cfg, seed=4), config)
    client = Client(LockstepMock(autopilot))
    client.run(0.2)
    assert max(_attitude_gaps(client)) < 0.012  # on the ground: no gaps ("per second of flight")
    client.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    client.log.clear()
    client.run(10.0)
    gaps = _attitude_gaps(client)
    long_gaps = [g for g in gaps if g > 0.03]
    assert 2 <= len(long_gaps) <= 25  # ~1 per second of flight
    assert max(gaps) <= 0.15 + 0.011
    heartbeats = [t for t, m in client.log if m.get_type() == "HEARTBEAT"]
    assert len(heartbeats) == 10  # gaps silence attitude/position, not the heartbeat
    odometry = [t for t, m in client.log if m.get_type() == "ODOMETRY"]
    assert max(b - a for a, b in itertools.pairwise(odometry)) > 0.1  # the estimate's too


def test_attitude_quaternion_target_is_flown_as_attitude() -> None:
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(0.3)
    _fly_offboard(client, climb_s=1.0)
    roll = math.radians(10.0)
    q = (math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0)
    rates_ignored = 0b0000_0111
    for _ in range(50):
        client.send(
            client.mav.set_attitude_target_encode(
                int(client.mock.now * 1000), 1, 1, rates_ignored, q, 0.0, 0.0, 0.0, 0.6
            )
        )
        client.run(0.02)
    assert autopilot.snapshot().euler[0] == pytest.approx(roll, abs=0.03)
    assert autopilot.mode_name() == "OFFBOARD"


def test_an_ignored_thrust_is_zero_thrust_as_on_px4() -> None:
    """mavlink_receiver.cpp fills the body-rate setpoint's thrust only when it is not
    ignored, in a zero-initialised setpoint: THROTTLE_IGNORE in OFFBOARD drops the vehicle."""
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(0.3)
    _fly_offboard(client, climb_s=1.0)
    climbing = autopilot.plant.true_state().velocity_ned[2]
    ignore = (
        mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
        | mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
    )
    for _ in range(25):
        client.send(
            client.mav.set_attitude_target_encode(
                int(client.mock.now * 1000), 1, 1, ignore, (1.0, 0.0, 0.0, 0.0), 0, 0, 0, 0.9
            )
        )
        client.run(0.02)
    assert autopilot.mode_name() == "OFFBOARD"
    # 0.5 s in free fall gains 4.9 m/s downwards (less the setpoint delay and motor lag);
    # the 0.75 climb thrust kept would have kept accelerating it upwards.
    assert autopilot.plant.true_state().velocity_ned[2] > climbing + 3.5


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_malformed_input_never_stops_the_autopilot(flavour: str) -> None:
    autopilot = build_autopilot(flavour, scenario="calm")
    client = Client(LockstepMock(autopilot))
    mav = client.mav
    nan, inf = math.nan, math.inf
    junk = [
        b"\xfd\x09garbage that is not mavlink at all\x00\xff" * 3,
        mav.set_attitude_target_encode(0, 1, 1, 0, (0.0, 0.0, 0.0, 0.0), 0, 0, 0, 0.5).pack(mav),
        mav.set_attitude_target_encode(0, 1, 1, 128, (1, 0, 0, 0), nan, inf, 0, 0.5).pack(mav),
        mav.set_attitude_target_encode(0, 1, 1, 0, (3.0, 0, 0, 0), 0, 0, 0, 7.0).pack(mav),
        mav.command_long_encode(
            1, 1, R.MAV_CMD_COMPONENT_ARM_DISARM, 0, nan, nan, 0, 0, 0, 0, 0
        ).pack(mav),
        mav.command_long_encode(1, 1, R.MAV_CMD_DO_SET_MODE, 0, 1e30, -1e30, nan, 0, 0, 0, 0).pack(
            mav
        ),
        mav.command_long_encode(
            1, 1, R.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 99999, nan, 0, 0, 0, 0, 0
        ).pack(mav),
        mav.command_long_encode(1, 1, R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, nan).pack(mav),
        mav.param_set_encode(1, 1, b"COM_OF_LOSS_T", nan, R.MAV_PARAM_TYPE_REAL32).pack(mav),
        mav.param_set_encode(1, 1, b"GUID_OPTIONS", 1e30, R.MAV_PARAM_TYPE_INT32).pack(mav),
        mav.param_request_read_encode(1, 1, b"", 9999).pack(mav),
        mav.request_data_stream_encode(1, 1, 200, 65535, 1).pack(mav),
        mav.set_mode_encode(1, 255, 0xFFFFFFFF).pack(mav),
    ]
    for data in junk:
        client.mock.send(data)
        client.run(0.05)
    acks = [m for _, m in client.log if m.get_type() == "COMMAND_ACK"]
    assert len(acks) >= 4  # every command still answered
    assert of_type(client.run(1.1), "HEARTBEAT")  # and it keeps talking


def _set_int(client: Client, name: str, value: int) -> None:
    client.send(
        client.mav.param_set_encode(
            1, 1, name.encode(), _bytewise_int(value), R.MAV_PARAM_TYPE_INT32
        )
    )


def _beat(client: Client, mav_type: int) -> None:
    client.send(
        client.mav.heartbeat_encode(mav_type, R.MAV_AUTOPILOT_INVALID, 0, 0, R.MAV_STATE_ACTIVE)
    )


def _offboard_with_a_ground_station(client: Client, **params: int) -> float:
    """NAV_DLL_ACT and friends set, a ground station beating at 1 Hz through an offboard
    take-off, then silent: the time of its last HEARTBEAT."""
    for name, value in params.items():
        _set_int(client, name, value)
    _beat(client, R.MAV_TYPE_GCS)
    _fly_offboard(client, climb_s=1.0)
    for _ in range(3):
        _beat(client, R.MAV_TYPE_GCS)
        client.stream_setpoints(1.0, (0.0, 0.0, 0.0), 0.62)
    return client.mock.now - 1.0


BOOT_GATE_S = 2.6
"""past the 2.5 s after boot in which PX4 counts no ground station heartbeat
(CheckHeartbeats; tests/sim/test_gcs_heartbeat.py)"""
LOST_AFTER_S = 7.5
"""past the ground station's loss with COM_DL_LOSS_T 5 (7.25-7.3 s after its last HEARTBEAT,
test_a_lost_ground_station_is_nav_dll_act_after_com_dl_loss_t)"""


def _texts(client: Client, part: str) -> list[float]:
    return [t for t, m in client.log if m.get_type() == "STATUSTEXT" and part in m.text]


@pytest.mark.parametrize(
    ("exceptions", "mode"),
    [pytest.param(0, "LAND", id="gcs-lost"), pytest.param(4, "OFFBOARD", id="offboard-excepted")],
)
def test_a_lost_ground_station_is_nav_dll_act_after_com_dl_loss_t(
    exceptions: int, mode: str
) -> None:
    """Commander's data link check: the failsafe (NAV_DLL_ACT 3, Land) comes COM_DL_LOSS_T
    after Commander last saw the ground station, unless COM_DLL_EXCEPT bit 2 excepts
    offboard. It last sees it in the 1 Hz telemetry_status published 2.25 s after the last
    HEARTBEAT (the flag's check 1.25 s after it still holds it, the next clears it)."""
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(BOOT_GATE_S)
    last_beat = _offboard_with_a_ground_station(
        client, NAV_DLL_ACT=3, COM_DL_LOSS_T=5, COM_DLL_EXCEPT=exceptions
    )
    assert autopilot.armed
    client.stream_setpoints(6.0, (0.0, 0.0, 0.0), 0.62)
    assert autopilot.mode_name() == "OFFBOARD"  # 7 s after the last one: not yet
    client.stream_setpoints(1.0, (0.0, 0.0, 0.0), 0.62)
    assert autopilot.mode_name() == mode
    lost = _texts(client, "Connection to ground station lost")
    assert len(lost) == 1 and 7.25 <= lost[0] - last_beat <= 7.3, (lost, last_beat)
    _beat(client, R.MAV_TYPE_GCS)
    client.stream_setpoints(0.1, (0.0, 0.0, 0.0), 0.62)
    assert len(_texts(client, "GCS connection regained")) == 1


def test_with_nav_dll_act_set_px4_arms_only_with_a_ground_station() -> None:
    """rcAndDataLinkCheck.cpp: NAV_DLL_ACT > 0 requires a ground station at arming, and only
    a MAV_TYPE_GCS HEARTBEAT is one (a companion's MAV_TYPE_ONBOARD_CONTROLLER is not)."""
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(BOOT_GATE_S)
    _set_int(client, "NAV_DLL_ACT", 1)
    _beat(client, R.MAV_TYPE_ONBOARD_CONTROLLER)
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) != [R.MAV_RESULT_ACCEPTED]
    assert _texts(client, "Preflight Fail: No connection to the ground")  # (50 characters)
    _beat(client, R.MAV_TYPE_GCS)
    client.run(0.05)
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_ACCEPTED]
    assert autopilot.armed


def test_a_ground_station_lost_while_disarmed_is_said_when_it_goes() -> None:
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(BOOT_GATE_S)
    _set_int(client, "COM_DL_LOSS_T", 5)
    _beat(client, R.MAV_TYPE_GCS)
    beat = client.mock.now
    client.run(8.0)
    lost = _texts(client, "Connection to ground station lost")
    assert len(lost) == 1 and 7.25 <= lost[0] - beat <= 7.3 and not autopilot.armed


@pytest.mark.parametrize("action", [4, 7])
def test_nav_dll_act_values_without_an_action_do_nothing(action: int) -> None:
    """failsafe.cpp fromNavDllOrRclActParam: 4 and 7 (Hold_mode_no_failsafe) are no action."""
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(BOOT_GATE_S)
    _offboard_with_a_ground_station(client, NAV_DLL_ACT=action, COM_DL_LOSS_T=5)
    client.stream_setpoints(LOST_AFTER_S, (0.0, 0.0, 0.0), 0.62)
    assert _texts(client, "Connection to ground station lost")
    assert autopilot.mode_name() == "OFFBOARD" and autopilot.armed
    assert not _texts(client, "Failsafe: no connection")


def test_a_landing_is_never_taken_over_by_the_ground_station_loss() -> None:
    """failsafe.cpp dll_loss_ignored_land: NAV_DLL_ACT 2 (Return) would climb back."""
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(BOOT_GATE_S)
    _offboard_with_a_ground_station(client, NAV_DLL_ACT=2, COM_DL_LOSS_T=5)
    client.command(R.MAV_CMD_NAV_LAND)
    assert client.ack(R.MAV_CMD_NAV_LAND) == [R.MAV_RESULT_ACCEPTED]
    client.run(LOST_AFTER_S)
    assert _texts(client, "Connection to ground station lost")
    assert autopilot.mode_name() == "LAND"


def test_the_exception_is_judged_by_the_mode_the_user_chose() -> None:
    """COM_DLL_EXCEPT 4 (offboard): the offboard-loss fallback (POSCTL) stays excepted as
    offboard; a switch to Hold while the loss lasts is not, and gets NAV_DLL_ACT 3."""
    client, autopilot = make_px4(estimator_ready_s=0.2)
    client.run(BOOT_GATE_S)
    _offboard_with_a_ground_station(client, NAV_DLL_ACT=3, COM_DL_LOSS_T=5, COM_DLL_EXCEPT=4)
    client.run(LOST_AFTER_S)  # setpoints and ground station stop together
    assert autopilot.mode_name() == "POSCTL"
    client.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3)  # Hold
    client.run(0.1)
    assert autopilot.mode_name() == "LAND"


def test_a_return_the_user_chose_is_held_by_nav_dll_act_1_and_not_entered_again_by_2() -> None:
    """framework.cpp: a Return or Land action is not taken while the user's own mode is
    already one; a Hold action is."""
    for action, mode in ((1, "HOLD"), (2, "RTL")):
        client, autopilot = make_px4(estimator_ready_s=0.2)
        client.run(BOOT_GATE_S)
        _offboard_with_a_ground_station(client, NAV_DLL_ACT=action, COM_DL_LOSS_T=5)
        client.command(R.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        assert client.ack(R.MAV_CMD_NAV_RETURN_TO_LAUNCH) == [R.MAV_RESULT_ACCEPTED]
        client.run(LOST_AFTER_S)
        assert _texts(client, "Connection to ground station lost")
        assert autopilot.mode_name() == mode, action
