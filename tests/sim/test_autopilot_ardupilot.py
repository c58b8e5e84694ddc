"""The ArduPilot Copter face in lockstep: a pymavlink client against the real mock and plant."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import all as mavlink

from mavdq.errors import ConfigError
from mavdq.preflight.readiness import flags_verdict
from mavdq.sim.autopilot import create_autopilot, load_autopilot_config
from mavdq.sim.lockstep import LockstepMock
from mavdq.sim.physics import Plant, load_mock_config

R = mavlink
GUIDED, LAND, GUIDED_NOGPS, STABILIZE, LOITER = 4, 9, 20, 0, 5


class Client:
    """A GCS-side pymavlink parser/encoder driving a LockstepMock."""

    def __init__(self, mock: LockstepMock) -> None:
        self.mock = mock
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True

    def send(self, msg: Any) -> None:
        self.mock.send(msg.pack(self.mav))

    def command(self, command: int, *params: float) -> None:
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        self.send(self.mav.command_long_encode(1, 1, command, 0, *p))

    def run(self, seconds: float, on_msg: Callable[[Any], None] | None = None) -> list[Any]:
        end = self.mock.now + seconds
        got: list[Any] = []
        while (item := self.mock.next_packet(end)) is not None:
            for msg in self.mav.parse_buffer(item[1]) or ():
                got.append(msg)
                if on_msg is not None:
                    on_msg(msg)
        return got

    def ack(self, command: int, seconds: float = 0.2) -> list[int]:
        return [
            m.result
            for m in self.run(seconds)
            if m.get_type() == "COMMAND_ACK" and m.command == command
        ]

    def set_mode(self, mode: int) -> list[int]:
        self.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
        return self.ack(R.MAV_CMD_DO_SET_MODE)

    def interval(self, msg_id: int, hz: float) -> None:
        self.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
        assert self.ack(R.MAV_CMD_SET_MESSAGE_INTERVAL, 0.01) == [R.MAV_RESULT_ACCEPTED]

    def attitude_target(
        self,
        thrust: float,
        mask: int = 0b0000_0111,  # rates ignored: attitude + thrust
        q: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
        rates: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        self.send(
            self.mav.set_attitude_target_encode(
                int(self.mock.now * 1000), 1, 1, mask, q, *rates, thrust
            )
        )

    def stream(self, seconds: float, hz: float = 25.0, **target: Any) -> list[Any]:
        got: list[Any] = []
        end = self.mock.now + seconds
        while self.mock.now < end - 1e-9:
            self.attitude_target(**target)
            got.extend(self.run(1.0 / hz))
        return got


def of_type(msgs: list[Any], kind: str) -> list[Any]:
    return [m for m in msgs if m.get_type() == kind]


def make_ardupilot(scenario: str = "calm", **section: Any) -> tuple[Client, Any]:
    config = load_autopilot_config()
    if section:
        config = config.model_copy(
            update={"ardupilot": config.ardupilot.model_copy(update=section)}
        )
    plant = Plant(load_mock_config("configs/mock-x650.yaml", scenario=scenario), seed=2)
    autopilot = create_autopilot("ardupilot", plant, config)
    return Client(LockstepMock(autopilot)), autopilot


def ready_in_guided(estimator_ready_s: float = 0.3) -> tuple[Client, Any]:
    client, autopilot = make_ardupilot(estimator_ready_s=estimator_ready_s)
    client.run(estimator_ready_s + 0.1)
    assert client.set_mode(GUIDED) == [R.MAV_RESULT_ACCEPTED]
    client.interval(R.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20)
    client.interval(R.MAVLINK_MSG_ID_ATTITUDE, 20)
    return client, autopilot


def takeoff(client: Client, autopilot: Any, altitude: float = 3.0) -> None:
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_ACCEPTED]
    client.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude)
    assert client.ack(R.MAV_CMD_NAV_TAKEOFF) == [R.MAV_RESULT_ACCEPTED]
    motors_start = autopilot.fcfg.arming_delay_s + autopilot.params.get("MOT_SPOOL_TIME")
    client.run(motors_start + altitude / (autopilot.params.get("WPNAV_SPEED_UP") / 100.0) + 3.0)


def height(autopilot: Any) -> float:
    return -autopilot.plant.true_state().position_ned[2]


def test_streams_nothing_but_heartbeat_until_asked() -> None:
    client, _ = make_ardupilot()
    msgs = client.run(3.0)
    assert {m.get_type() for m in msgs} == {"HEARTBEAT"}
    hb = msgs[-1]
    assert hb.autopilot == R.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.type == R.MAV_TYPE_QUADROTOR
    assert hb.custom_mode == STABILIZE
    client.interval(R.MAVLINK_MSG_ID_ATTITUDE, 50)
    assert 45 <= len(of_type(client.run(1.0), "ATTITUDE")) <= 51


def test_local_position_only_once_the_estimator_is_ready() -> None:
    client, autopilot = make_ardupilot(estimator_ready_s=2.0)
    client.interval(R.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 10)  # accepted before it is ready
    assert of_type(client.run(1.8), "LOCAL_POSITION_NED") == []
    assert 8 <= len(of_type(client.run(1.2), "LOCAL_POSITION_NED")) <= 11
    assert autopilot.estimator_ready


def test_request_data_stream_groups() -> None:
    client, _ = make_ardupilot(estimator_ready_s=0.0)
    client.send(client.mav.request_data_stream_encode(1, 1, R.MAV_DATA_STREAM_EXTRA1, 10, 1))
    client.send(client.mav.request_data_stream_encode(1, 1, R.MAV_DATA_STREAM_POSITION, 5, 1))
    msgs = client.run(1.0)
    assert 9 <= len(of_type(msgs, "ATTITUDE")) <= 11
    assert 4 <= len(of_type(msgs, "LOCAL_POSITION_NED")) <= 6
    client.send(client.mav.request_data_stream_encode(1, 1, R.MAV_DATA_STREAM_EXTRA1, 0, 0))
    client.run(0.05)
    assert of_type(client.run(1.0), "ATTITUDE") == []


def test_the_ekf_reports_in_ekf_status_report_and_there_is_no_estimator_status() -> None:
    """AP_NavEKF3 send_status_report, on request and in EXTRA3; flags that the readiness
    rule mavdq flies by refuses before the position estimate and accepts after it."""
    client, autopilot = make_ardupilot(estimator_ready_s=1.0)
    ekf = R.MAVLINK_MSG_ID_EKF_STATUS_REPORT
    client.command(R.MAV_CMD_REQUEST_MESSAGE, ekf)
    early = of_type(client.run(0.2), "EKF_STATUS_REPORT")
    assert len(early) == 1
    assert "missing" in flags_verdict(early[0])[1]  # no horizontal position yet
    client.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_ESTIMATOR_STATUS)
    assert client.ack(R.MAV_CMD_REQUEST_MESSAGE) == [R.MAV_RESULT_FAILED]
    client.run(1.0)
    client.send(client.mav.request_data_stream_encode(1, 1, R.MAV_DATA_STREAM_EXTRA3, 2, 1))
    late = of_type(client.run(1.0), "EKF_STATUS_REPORT")
    assert 1 <= len(late) <= 3
    assert flags_verdict(late[-1]) == (True, f"EKF_STATUS_REPORT flags 0x{late[-1].flags:04x}")
    assert autopilot.estimator_ready


def test_a_stream_of_a_message_the_flavour_has_not_is_refused_at_build() -> None:
    with pytest.raises(ValueError, match="ESTIMATOR_STATUS: not a message ardupilot sends"):
        make_ardupilot(streams_hz={"HEARTBEAT": 1.0, "ESTIMATOR_STATUS": 1.0})


def test_odometry_is_not_a_message_ardupilot_sends() -> None:
    """Its stream table has no ODOMETRY (GCS_Common.cpp mavlink_id_to_ap_message_id): asking
    for it fails, and nothing comes, where the PX4 face streams it."""
    with pytest.raises(ValueError, match="ODOMETRY: not a message ardupilot sends"):
        make_ardupilot(streams_hz={"HEARTBEAT": 1.0, "ODOMETRY": 30.0})
    client, _ = make_ardupilot(estimator_ready_s=0.1)
    client.run(0.2)
    odometry = R.MAVLINK_MSG_ID_ODOMETRY
    client.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, odometry, 1e6 / 30.0)
    assert client.ack(R.MAV_CMD_SET_MESSAGE_INTERVAL) == [R.MAV_RESULT_FAILED]
    client.command(R.MAV_CMD_REQUEST_MESSAGE, odometry)
    assert client.ack(R.MAV_CMD_REQUEST_MESSAGE) == [R.MAV_RESULT_FAILED]
    assert not of_type(client.run(0.5), "ODOMETRY")


def test_arming_and_guided_are_refused_before_ready_with_failed() -> None:
    client, autopilot = make_ardupilot(estimator_ready_s=1.0)
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_FAILED]
    assert client.set_mode(GUIDED) == [R.MAV_RESULT_FAILED]  # GUIDED needs a position estimate
    assert client.set_mode(GUIDED_NOGPS) == [R.MAV_RESULT_ACCEPTED]  # this one does not
    client.interval(R.MAVLINK_MSG_ID_SYS_STATUS, 10)
    status = of_type(client.run(0.3), "SYS_STATUS")[-1]
    assert not status.onboard_control_sensors_health & R.MAV_SYS_STATUS_PREARM_CHECK
    status = of_type(client.run(0.8), "SYS_STATUS")[-1]
    assert status.onboard_control_sensors_health & R.MAV_SYS_STATUS_PREARM_CHECK
    assert client.set_mode(GUIDED) == [R.MAV_RESULT_ACCEPTED]  # acked once (not twice as PX4)
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_ACCEPTED]
    assert autopilot.armed


def test_unknown_and_unflown_modes_fail_unsupported_commands_are_unsupported() -> None:
    client, _ = make_ardupilot(estimator_ready_s=0.0)
    client.run(0.1)
    assert client.set_mode(12) == [R.MAV_RESULT_FAILED]  # no mode 12 in Copter
    assert client.set_mode(3) == [R.MAV_RESULT_FAILED]  # AUTO: not flown by the mock
    client.command(R.MAV_CMD_DO_SET_MODE, 0, GUIDED)  # without the custom-mode flag
    assert client.ack(R.MAV_CMD_DO_SET_MODE) == [R.MAV_RESULT_DENIED]
    client.command(R.MAV_CMD_DO_DIGICAM_CONTROL)
    assert client.ack(R.MAV_CMD_DO_DIGICAM_CONTROL) == [R.MAV_RESULT_UNSUPPORTED]


def test_takeoff_in_guided_reaches_the_altitude_and_holds() -> None:
    client, autopilot = ready_in_guided()
    client.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0)
    assert client.ack(R.MAV_CMD_NAV_TAKEOFF) == [R.MAV_RESULT_FAILED]  # not armed yet
    takeoff(client, autopilot, 3.0)
    assert height(autopilot) == pytest.approx(3.0, abs=0.25)
    states = {m.landed_state for m in of_type(client.run(0.1), "EXTENDED_SYS_STATE")}
    assert states <= {R.MAV_LANDED_STATE_IN_AIR}
    client.run(2.0)
    assert height(autopilot) == pytest.approx(3.0, abs=0.25)
    assert autopilot.armed


def test_thrust_is_a_climb_rate_demand_by_default() -> None:
    client, autopilot = ready_in_guided()
    takeoff(client, autopilot)
    start = height(autopilot)
    client.stream(2.0, thrust=0.5)  # 0.5 = hold
    assert height(autopilot) == pytest.approx(start, abs=0.3)
    client.stream(1.0, thrust=0.75)  # settle into the climb
    before = height(autopilot)
    client.stream(1.0, thrust=0.75)  # (0.75 - 0.5) * 2 * WPNAV_SPEED_UP = 1.25 m/s
    expected = (0.75 - 0.5) * 2.0 * autopilot.params.get("WPNAV_SPEED_UP") / 100.0
    assert height(autopilot) - before == pytest.approx(expected, rel=0.2)


def test_thrust_as_thrust_with_guid_options_bit_3_and_angle_boost() -> None:
    client, autopilot = ready_in_guided()
    client.send(client.mav.param_set_encode(1, 1, b"GUID_OPTIONS", 8.0, R.MAV_PARAM_TYPE_INT32))
    values = of_type(client.run(0.1), "PARAM_VALUE")
    assert [v.param_value for v in values] == [8.0]  # ArduPilot encodes ints C-style
    takeoff(client, autopilot)
    hover = autopilot.plant.hover_thrust
    client.stream(1.0, thrust=hover - 0.1)  # thrust, not a climb rate: it sinks
    vz = autopilot.plant.true_state().velocity_ned[2]
    assert vz > 0.3
    assert autopilot.angle_boost  # ArduPilot applies its angle boost in thrust mode
    client.send(client.mav.param_set_encode(1, 1, b"GUID_OPTIONS", 0.0, R.MAV_PARAM_TYPE_INT32))
    client.stream(0.2, thrust=0.5)
    assert not autopilot.angle_boost


def test_guided_timeout_levels_and_holds_altitude() -> None:
    client, autopilot = ready_in_guided()
    takeoff(client, autopilot)
    tilted = (0.9962, 0.0872, 0.0, 0.0)  # 10 degrees right roll
    client.stream(0.8, thrust=0.5, q=tilted)
    assert autopilot.plant.true_state().euler[0] == pytest.approx(0.1745, abs=0.05)
    start = height(autopilot)
    timeout = autopilot.params.get("GUID_TIMEOUT")
    client.run(timeout - 0.5)
    assert autopilot.plant.true_state().euler[0] > 0.1  # still holding the last target
    client.run(2.0)
    state = autopilot.plant.true_state()
    assert abs(state.euler[0]) < 0.03 and abs(state.euler[1]) < 0.03  # levelled
    assert height(autopilot) == pytest.approx(start, abs=0.5)


def test_body_rates_need_all_three_axes() -> None:
    client, autopilot = ready_in_guided()
    takeoff(client, autopilot)
    rates_only = 0b1000_0000  # attitude ignored, all three rates given
    client.stream(0.4, thrust=0.5, mask=rates_only, rates=(0.4, 0.0, 0.0))
    assert autopilot.plant.true_state().body_rates_frd[0] > 0.2
    partial = 0b1000_0100  # yaw rate ignored too: ill-defined, ArduPilot resets guided
    client.stream(0.1, thrust=0.5, mask=partial, rates=(0.4, 0.0, 0.0))
    client.run(1.0)
    state = autopilot.plant.true_state()
    assert abs(state.body_rates_frd[0]) < 0.1 and abs(state.euler[0]) < 0.1


def test_land_mode_descends_and_disarms_on_touchdown() -> None:
    client, autopilot = ready_in_guided()
    takeoff(client, autopilot, 2.0)
    assert client.set_mode(LAND) == [R.MAV_RESULT_ACCEPTED]
    states = {m.landed_state for m in of_type(client.run(1.0), "EXTENDED_SYS_STATE")}
    client.run(2.0)
    if not states:  # EXTENDED_SYS_STATE only streams when asked
        client.interval(R.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 5)
        states = {m.landed_state for m in of_type(client.run(0.5), "EXTENDED_SYS_STATE")}
    assert R.MAV_LANDED_STATE_LANDING in states
    client.run(6.0)
    assert autopilot.landed() and not autopilot.armed


def test_disarm_in_flight_is_refused_unless_forced() -> None:
    client, autopilot = ready_in_guided()
    takeoff(client, autopilot, 2.0)
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_FAILED]
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_ACCEPTED]
    assert not autopilot.armed


def test_auto_disarm_after_disarm_delay_on_the_ground() -> None:
    client, autopilot = ready_in_guided()
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_ACCEPTED]
    delay = autopilot.params.get("DISARM_DELAY")
    client.run(delay - 0.5)
    assert autopilot.armed
    client.run(1.0)
    assert not autopilot.armed


def test_thrust_after_arming_flies_only_after_the_arming_delay_and_the_spool_up() -> None:
    """motors.cpp: no motor output for ARMING_DELAY_SEC after arming; then mode_guided.cpp
    holds zero throttle until the spool-up from the first positive thrust is complete."""
    client, autopilot = ready_in_guided()
    client.send(client.mav.param_set_encode(1, 1, b"GUID_OPTIONS", 8.0, R.MAV_PARAM_TYPE_INT32))
    client.run(0.1)
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_ACCEPTED]
    delay = autopilot.fcfg.arming_delay_s
    spool = autopilot.params.get("MOT_SPOOL_TIME")
    assert (delay, spool) == (2.0, 0.5)
    armed_at = autopilot.armed_at
    client.stream(armed_at + delay - 0.1 - autopilot.now, thrust=0.8)  # inside the delay
    assert height(autopilot) < 0.01 and autopilot.armed
    client.stream(armed_at + delay + spool - 0.1 - autopilot.now, thrust=0.8)  # spooling up
    assert height(autopilot) < 0.01
    client.stream(1.0, thrust=0.8)
    assert height(autopilot) > 0.3


def test_heartbeat_system_status_is_standby_on_the_ground_armed_or_not() -> None:
    """GCS_MAVLINK_Copter::vehicle_system_status: STANDBY while land_complete, armed on the
    ground too, ACTIVE once in the air."""
    client, autopilot = ready_in_guided()
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_ACCEPTED]
    beat = of_type(client.run(1.1), "HEARTBEAT")[-1]
    assert beat.base_mode & R.MAV_MODE_FLAG_SAFETY_ARMED
    assert beat.system_status == R.MAV_STATE_STANDBY
    takeoff(client, autopilot, 3.0)
    assert of_type(client.run(1.1), "HEARTBEAT")[-1].system_status == R.MAV_STATE_ACTIVE


def _param_set(client: Client, name: str, value: float) -> None:
    client.send(client.mav.param_set_encode(1, 1, name.encode(), value, R.MAV_PARAM_TYPE_REAL32))


def _answers(client: Client, system: int, component: int = 190) -> dict[str, int]:
    """What the mock answers a client speaking as ``system``: a parameter read, a command
    and a body-rate setpoint in GUIDED, each counted by what came back or what it moved."""
    speaker = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    client.mock.send(speaker.param_request_read_encode(1, 1, b"GUID_TIMEOUT", -1).pack(speaker))
    client.mock.send(
        speaker.command_long_encode(
            1, 1, R.MAV_CMD_REQUEST_MESSAGE, 0, R.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
        ).pack(speaker)
    )
    got = client.run(0.2)
    return {
        "PARAM_VALUE": len(of_type(got, "PARAM_VALUE")),
        "COMMAND_ACK": len(of_type(got, "COMMAND_ACK")),
        "AUTOPILOT_VERSION": len(of_type(got, "AUTOPILOT_VERSION")),
    }


def test_sysid_enforce_drops_every_packet_but_the_ground_stations_and_the_vehicles_own() -> None:
    """GCS_Common.cpp GCS_MAVLINK::accept_packet: with SYSID_ENFORCE 1 only SYSID_MYGCS and
    the vehicle's own system id are handled; the rest is dropped without an answer."""
    client, autopilot = make_ardupilot(estimator_ready_s=0.3)
    client.run(0.5)
    answered = {"PARAM_VALUE": 1, "COMMAND_ACK": 1, "AUTOPILOT_VERSION": 1}
    assert _answers(client, 200) == answered  # SYSID_ENFORCE 0: everyone
    _param_set(client, "SYSID_MYGCS", 254)  # still from 255, still taken
    _param_set(client, "SYSID_ENFORCE", 1)
    assert [m.param_value for m in of_type(client.run(0.1), "PARAM_VALUE")] == [254, 1]
    assert autopilot.accepted_systems == {254, 1}
    silent = dict.fromkeys(answered, 0)
    assert _answers(client, 255) == silent  # the old ground station's id: dropped now
    assert _answers(client, 200) == silent
    assert _answers(client, 254) == answered
    assert _answers(client, 1, R.MAV_COMP_ID_ONBOARD_COMPUTER) == answered  # a companion

    # The mode command and the 100 Hz setpoint (the mock's own fast path) likewise.
    client.mav.srcSystem = 200
    assert client.set_mode(GUIDED) == []
    assert autopilot.mode_name() == "STABILIZE"
    client.mav.srcSystem = 254
    assert client.set_mode(GUIDED) == [R.MAV_RESULT_ACCEPTED]
    client.mav.srcSystem = 200
    client.attitude_target(0.5, mask=0b1000_0000)  # body rates, attitude ignored
    client.run(0.05)
    assert not autopilot.guided_angle
    client.mav.srcSystem = 254
    client.attitude_target(0.5, mask=0b1000_0000)
    client.run(0.05)
    assert autopilot.guided_angle


def test_from_4_7_the_ground_station_is_a_range_of_system_ids() -> None:
    """ArduPilot 4.7 renames SYSID_MYGCS MAV_GCS_SYSID and SYSID_ENFORCE bit 0 of
    MAV_OPTIONS, and adds MAV_GCS_SYSID_HI: GCS.cpp sysid_is_gcs takes every id from
    MAV_GCS_SYSID to it, for the failsafe's HEARTBEATs and for accept_packet alike."""
    params = dict(load_autopilot_config().ardupilot.params)
    new_names = {"SYSID_MYGCS": "MAV_GCS_SYSID", "SYSID_ENFORCE": "MAV_OPTIONS"}
    params = {new_names.get(name, name): spec for name, spec in params.items()}
    params["MAV_GCS_SYSID"] = params["MAV_GCS_SYSID"].model_copy(update={"value": 250})
    params["MAV_GCS_SYSID_HI"] = params["MAV_GCS_SYSID"].model_copy(update={"value": 253})
    client, autopilot = make_ardupilot(estimator_ready_s=0.3, params=params)
    client.run(0.5)
    for system, counted in ((249, False), (252, True), (254, False), (253, True)):
        autopilot.ground_station_heard_at = None
        speaker = mavlink.MAVLink(None, srcSystem=system, srcComponent=190)
        client.mock.send(speaker.heartbeat_encode(R.MAV_TYPE_GCS, 8, 0, 0, 4).pack(speaker))
        client.run(0.05)
        assert (autopilot.ground_station_heard_at is not None) == counted, system
    answered = {"PARAM_VALUE": 1, "COMMAND_ACK": 1, "AUTOPILOT_VERSION": 1}
    assert _answers(client, 249) == answered  # MAV_OPTIONS 0: everyone
    client.send(client.mav.param_set_encode(1, 1, b"MAV_OPTIONS", 1.0, R.MAV_PARAM_TYPE_REAL32))
    client.run(0.1)
    assert autopilot.accepted_systems == {250, 251, 252, 253, 1}
    silent = dict.fromkeys(answered, 0)
    assert _answers(client, 249) == silent
    assert _answers(client, 254) == silent
    assert _answers(client, 251) == answered


def test_a_lost_ground_station_is_fs_gcs_enable_and_only_sysid_mygcs_counts() -> None:
    """events.cpp failsafe_gcs_check: FS_GCS_TIMEOUT after the last HEARTBEAT from
    SYSID_MYGCS's system (whatever its type; a MAV_TYPE_GCS from another system is no
    ground station of this vehicle), FS_GCS_ENABLE 1 returns to launch."""
    client, autopilot = ready_in_guided()
    _param_set(client, "FS_GCS_ENABLE", 1)
    _param_set(client, "FS_GCS_TIMEOUT", 5.0)
    takeoff(client, autopilot, altitude=2.0)
    other = mavlink.MAVLink(None, srcSystem=200, srcComponent=190)
    ours = mavlink.MAVLink(None, srcSystem=255, srcComponent=191)  # a companion's type
    companion = R.MAV_TYPE_ONBOARD_CONTROLLER
    for _ in range(3):
        client.mock.send(ours.heartbeat_encode(companion, 8, 0, 0, 4).pack(ours))
        client.run(1.0)
    last = client.mock.now - 1.0
    got: list[Any] = []
    while client.mock.now < last + 4.9:
        client.mock.send(other.heartbeat_encode(R.MAV_TYPE_GCS, 8, 0, 0, 4).pack(other))
        got += client.run(0.5)
    assert autopilot.mode_name() == "GUIDED"
    got += client.run(0.3)
    assert autopilot.mode_name() == "RTL"
    assert [m.text for m in of_type(got, "STATUSTEXT")] == ["GCS Failsafe"]
    client.mock.send(ours.heartbeat_encode(companion, 8, 0, 0, 4).pack(ours))
    assert "GCS Failsafe Cleared" in [m.text for m in of_type(client.run(0.1), "STATUSTEXT")]


def test_a_ground_stations_sticks_keep_its_link_alive_as_its_heartbeats_do() -> None:
    """GCS_Common.cpp: RC_CHANNELS_OVERRIDE and MANUAL_CONTROL from SYSID_MYGCS's system
    aimed at this vehicle end in sysid_mygcs_seen, as its HEARTBEAT does: no
    failsafe while they come. From another system, or aimed at another vehicle, they do
    not count, and FS_GCS_TIMEOUT after the last that did the failsafe comes."""
    client, autopilot = ready_in_guided()
    _param_set(client, "FS_GCS_ENABLE", 1)
    _param_set(client, "FS_GCS_TIMEOUT", 5.0)
    takeoff(client, autopilot, altitude=2.0)
    ours = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    other = mavlink.MAVLink(None, srcSystem=200, srcComponent=190)
    client.mock.send(ours.heartbeat_encode(R.MAV_TYPE_GCS, 8, 0, 0, 4).pack(ours))
    released = (65535,) * 8

    def override(by: Any, target: int = 1) -> bytes:
        return bytes(by.rc_channels_override_encode(target, 1, *released).pack(by))

    def sticks(by: Any, target: int) -> bytes:
        return bytes(by.manual_control_encode(target, 0, 0, 500, 0, 0).pack(by))

    for counted in (override(ours), sticks(ours, 1)):
        for _ in range(14):  # 7 s: longer than FS_GCS_TIMEOUT
            client.mock.send(counted)
            client.run(0.5)
        assert autopilot.mode_name() == "GUIDED"
    last = client.mock.now - 0.5  # the last that counted
    got: list[Any] = []
    while client.mock.now < last + 4.9:
        for ignored in (override(other), override(ours, 2), sticks(other, 1), sticks(ours, 2)):
            client.mock.send(ignored)
        got += client.run(0.5)
    assert autopilot.mode_name() == "GUIDED"
    got += client.run(0.3)
    assert autopilot.mode_name() == "RTL"
    assert [m.text for m in of_type(got, "STATUSTEXT")] == ["GCS Failsafe"]


def _gcs_failsafe_armed_in(mode: int, fs_gcs_enable: int) -> tuple[Client, Any, list[Any]]:
    """GUIDED take-off under a ground station (255) that then goes; switched to ``mode``
    before it does: what FS_GCS_ENABLE ``fs_gcs_enable`` does 5 s later."""
    client, autopilot = ready_in_guided()
    takeoff(client, autopilot, altitude=2.0)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    client.mock.send(gcs.heartbeat_encode(R.MAV_TYPE_GCS, 8, 0, 0, 4).pack(gcs))
    _param_set(client, "FS_GCS_ENABLE", fs_gcs_enable)
    if mode != GUIDED:
        assert client.set_mode(mode) == [R.MAV_RESULT_ACCEPTED]
    got = client.run(5.5)
    return client, autopilot, [m.text for m in of_type(got, "STATUSTEXT")]


def test_fs_options_default_keeps_a_pilot_flying_and_fs_gcs_enable_7_brakes() -> None:
    """FS_OPTIONS 16 (Copter's default): no action in a mode a pilot flies (LOITER); in an
    autopilot mode (GUIDED) FS_GCS_ENABLE 7 is Brake, where the estimate allows it."""
    _, loiter, said = _gcs_failsafe_armed_in(LOITER, 1)
    assert loiter.mode_name() == "LOITER"
    assert [t for t in said if t.startswith("GCS")] == ["GCS Failsafe - Continuing Pilot Control"]
    _, guided, said = _gcs_failsafe_armed_in(GUIDED, 7)
    assert guided.mode_name() == "BRAKE"
    assert [t for t in said if t.startswith("GCS")] == ["GCS Failsafe"]


def test_a_gcs_failsafe_on_the_ground_refuses_arming_until_it_is_cleared() -> None:
    """AP_Arming_Copter::gcs_failsafe_check: 'GCS failsafe on' while it lasts, disarmed."""
    client, autopilot = make_ardupilot(estimator_ready_s=0.3)
    _param_set(client, "FS_GCS_ENABLE", 1)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    client.mock.send(gcs.heartbeat_encode(R.MAV_TYPE_GCS, 8, 0, 0, 4).pack(gcs))
    said = [m.text for m in of_type(client.run(5.5), "STATUSTEXT")]
    assert "GCS Failsafe" in said and autopilot.failsafe_gcs
    assert client.set_mode(GUIDED) == [R.MAV_RESULT_ACCEPTED]
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_FAILED]
    client.mock.send(gcs.heartbeat_encode(R.MAV_TYPE_GCS, 8, 0, 0, 4).pack(gcs))
    client.run(0.1)
    client.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.ack(R.MAV_CMD_COMPONENT_ARM_DISARM) == [R.MAV_RESULT_ACCEPTED]


def test_a_table_that_mixes_4_5s_and_4_7s_ground_station_names_is_refused() -> None:
    """4.7's MAV_GCS_SYSID_HI beside 4.5's SYSID_MYGCS would be read as neither does."""
    params = dict(load_autopilot_config().ardupilot.params)
    params["MAV_GCS_SYSID_HI"] = params["SYSID_MYGCS"]
    with pytest.raises(ConfigError, match="all of one; this table has MAV_GCS_SYSID_HI, SYSID"):
        make_ardupilot(params=params)
