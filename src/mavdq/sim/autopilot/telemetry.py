"""Telemetry messages built from the plant's measured state: pure functions, SI in, MAVLink out.

Units on the wire follow common.xml: ``time_boot_ms`` ms, angles rad, NED metres and m/s
in LOCAL_POSITION_NED; degE7, mm and cm/s in GLOBAL_POSITION_INT and HOME_POSITION.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from pymavlink.dialects.v20 import all as mavlink

from mavdq.rotations import quat_rotate_inverse
from mavdq.sim.autopilot.codec import FramePlan
from mavdq.sim.autopilot.config import HomeConfig

EARTH_RADIUS_M = 6_378_137.0  # WGS-84 equatorial radius; flat-earth offsets near home

# Sensors a small quadrotor reports in SYS_STATUS (PX4 src/modules/mavlink/streams/SYS_STATUS.hpp
# fills these from health_report; ArduPilot GCS_Common.cpp send_sys_status).
SENSORS_ALWAYS_HEALTHY = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
)
# Healthy only once the simulated estimator has converged.
SENSORS_WHEN_ESTIMATOR_READY = mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_AHRS
PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK
SENSORS_PRESENT = SENSORS_ALWAYS_HEALTHY | SENSORS_WHEN_ESTIMATOR_READY

# ESTIMATOR_STATUS flags PX4's EKF2 sets with a GNSS fix
# (PX4 src/modules/mavlink/streams/ESTIMATOR_STATUS.hpp).
ESTIMATOR_ATTITUDE_ONLY = mavlink.ESTIMATOR_ATTITUDE
ESTIMATOR_ALL_GOOD = (
    mavlink.ESTIMATOR_ATTITUDE
    | mavlink.ESTIMATOR_VELOCITY_HORIZ
    | mavlink.ESTIMATOR_VELOCITY_VERT
    | mavlink.ESTIMATOR_POS_HORIZ_REL
    | mavlink.ESTIMATOR_POS_HORIZ_ABS
    | mavlink.ESTIMATOR_POS_VERT_ABS
    | mavlink.ESTIMATOR_PRED_POS_HORIZ_REL
    | mavlink.ESTIMATOR_PRED_POS_HORIZ_ABS
)

# EKF_STATUS_REPORT flags ArduPilot's EKF3 sets (libraries/AP_NavEKF3/AP_NavEKF3_Outputs.cpp
# NavEKF3_core::send_status_report, from its filter status): with a position, everything
# an ESTIMATOR_ALL_GOOD says; before one, attitude and height in constant-position mode.
EKF_ALL_GOOD = (
    mavlink.EKF_ATTITUDE
    | mavlink.EKF_VELOCITY_HORIZ
    | mavlink.EKF_VELOCITY_VERT
    | mavlink.EKF_POS_HORIZ_REL
    | mavlink.EKF_POS_HORIZ_ABS
    | mavlink.EKF_POS_VERT_ABS
    | mavlink.EKF_PRED_POS_HORIZ_REL
    | mavlink.EKF_PRED_POS_HORIZ_ABS
)
EKF_CONSTANT_POSITION = (
    mavlink.EKF_ATTITUDE
    | mavlink.EKF_VELOCITY_VERT
    | mavlink.EKF_POS_VERT_ABS
    | mavlink.EKF_CONST_POS_MODE
)
EKF_TEST_RATIO = 0.1
"""the report's "variances" are innovation test ratios (< 0.5 healthy): a quiet SITL's"""


class Snapshot(NamedTuple):
    """The part of a measured PlantState that telemetry needs, as plain floats.

    A NamedTuple (immutable like a frozen dataclass, cheaper to build): the face takes
    one per telemetry tick.
    """

    t: float
    position_ned: tuple[float, float, float]
    velocity_ned: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    body_rates_frd: tuple[float, float, float]
    euler: tuple[float, float, float]
    landed: bool


ATTITUDE = FramePlan.for_message(mavlink.MAVLink_attitude_message)
LOCAL_POSITION_NED = FramePlan.for_message(mavlink.MAVLink_local_position_ned_message)


def _ms(t: float) -> int:
    return int(t * 1000.0) & 0xFFFFFFFF


def attitude_fields(s: Snapshot) -> tuple[int, float, float, float, float, float, float]:
    """ATTITUDE's fields (constructor order = wire order: see :data:`ATTITUDE`)."""
    roll, pitch, yaw = s.euler
    p, q, r = s.body_rates_frd
    return (int(s.t * 1000.0) & 0xFFFFFFFF, roll, pitch, yaw, p, q, r)  # _ms, inlined


def attitude(s: Snapshot) -> mavlink.MAVLink_attitude_message:
    return mavlink.MAVLink_attitude_message(*attitude_fields(s))


def attitude_quaternion(s: Snapshot) -> mavlink.MAVLink_attitude_quaternion_message:
    w, x, y, z = s.quaternion
    p, q, r = s.body_rates_frd
    return mavlink.MAVLink_attitude_quaternion_message(
        _ms(s.t), w, x, y, z, p, q, r, (0.0, 0.0, 0.0, 0.0)
    )


def local_position_ned_fields(
    s: Snapshot,
) -> tuple[int, float, float, float, float, float, float]:
    """LOCAL_POSITION_NED's fields (constructor order = wire order)."""
    x, y, z = s.position_ned
    vx, vy, vz = s.velocity_ned
    return (int(s.t * 1000.0) & 0xFFFFFFFF, x, y, z, vx, vy, vz)  # _ms, inlined


def local_position_ned(s: Snapshot) -> mavlink.MAVLink_local_position_ned_message:
    return mavlink.MAVLink_local_position_ned_message(*local_position_ned_fields(s))


_UNKNOWN_COVARIANCE = (math.nan,) + (0.0,) * 20
"""MAVLink: a covariance whose first element is NaN is unknown"""


def odometry(s: Snapshot, reset_counter: int) -> mavlink.MAVLink_odometry_message:
    """ODOMETRY as PX4 streams it from EKF2's vehicle_odometry (src/modules/mavlink/streams/
    ODOMETRY.hpp): NED position, body-to-NED attitude, velocity in body FRD, body rates,
    and ``reset_counter``, which counts the estimate's resets."""
    q = s.quaternion
    vx, vy, vz = quat_rotate_inverse(q, s.velocity_ned)
    p, r_q, r = s.body_rates_frd
    x, y, z = s.position_ned
    return mavlink.MAVLink_odometry_message(
        round(s.t * 1e6),  # (t is on the physics grid: whole microseconds)
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_BODY_FRD,
        x,
        y,
        z,
        q,
        vx,
        vy,
        vz,
        p,
        r_q,
        r,
        _UNKNOWN_COVARIANCE,
        _UNKNOWN_COVARIANCE,
        reset_counter & 0xFF,
        mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT,
        0,
    )


def ned_to_geodetic(
    home: HomeConfig, north: float, east: float, down: float
) -> tuple[float, float, float]:
    """Flat-earth offset from home: (latitude deg, longitude deg, altitude m AMSL)."""
    lat = home.latitude_deg + math.degrees(north / EARTH_RADIUS_M)
    lon = home.longitude_deg + math.degrees(
        east / (EARTH_RADIUS_M * math.cos(math.radians(home.latitude_deg)))
    )
    return lat, lon, home.altitude_m - down


def global_position_int(
    s: Snapshot, home: HomeConfig, home_down: float
) -> mavlink.MAVLink_global_position_int_message:
    lat, lon, alt = ned_to_geodetic(home, *s.position_ned)
    vx, vy, vz = s.velocity_ned
    heading_cdeg = round(math.degrees(s.euler[2]) % 360.0 * 100.0) % 36000
    return mavlink.MAVLink_global_position_int_message(
        _ms(s.t),
        round(lat * 1e7),
        round(lon * 1e7),
        round(alt * 1000.0),
        round((home_down - s.position_ned[2]) * 1000.0),
        round(vx * 100.0),
        round(vy * 100.0),
        round(vz * 100.0),
        heading_cdeg,
    )


def home_position(
    home: HomeConfig, home_ned: tuple[float, float, float], t: float
) -> mavlink.MAVLink_home_position_message:
    lat, lon, alt = ned_to_geodetic(home, *home_ned)
    x, y, z = home_ned
    return mavlink.MAVLink_home_position_message(
        round(lat * 1e7),
        round(lon * 1e7),
        round(alt * 1000.0),
        x,
        y,
        z,
        (1.0, 0.0, 0.0, 0.0),
        0.0,
        0.0,
        0.0,
        int(t * 1e6),
    )


def rc_receiver_bits(flavour: str, rc_present: bool) -> tuple[int, int, int]:
    """SYS_STATUS (present, enabled, health) bits of the RC receiver, as each autopilot sets
    them. PX4 (streams/SYS_STATUS.hpp fillOutComponent, from commander's
    rcAndDataLinkCheck.cpp): present while manual control is valid; without it the
    check reports "No manual control input", so the bit is unhealthy and, being
    "required, but missing", enabled. ArduPilot (ArduCopter/GCS_Mavlink.cpp): present and
    enabled once a receiver was seen, nothing otherwise."""
    bit = mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    if rc_present:
        return bit, bit, bit
    return (0, bit, 0) if flavour == "px4" else (0, 0, 0)


def prearm_bits(flavour: str, can_arm: bool) -> tuple[int, int, int]:
    """SYS_STATUS (present, enabled, health) bits of MAV_SYS_STATUS_PREARM_CHECK, as each
    autopilot sets them. PX4 (streams/SYS_STATUS.hpp): health alone, while it could arm
    in its current mode (``health_report.can_arm_mode_flags``), never present or enabled.
    ArduPilot (GCS_Common.cpp update_sensor_status_flags): always present; enabled while
    any arming check is (the mock's are), healthy while armed or its checks pass."""
    health = PREARM if can_arm else 0
    return (0, 0, health) if flavour == "px4" else (PREARM, PREARM, health)


def sys_status(
    estimator_ready: bool,
    can_arm: bool,
    rc: tuple[int, int, int] = (0, 0, 0),
    flavour: str = "px4",
) -> mavlink.MAVLink_sys_status_message:
    """Pre-arm health (MAV_SYS_STATUS_PREARM_CHECK) is set only when arming would pass,
    with the flavour's other bits (:func:`prearm_bits`); ``rc`` is
    :func:`rc_receiver_bits`."""
    health = SENSORS_ALWAYS_HEALTHY
    if estimator_ready:
        health |= SENSORS_WHEN_ESTIMATOR_READY
    prearm_present, prearm_enabled, prearm_health = prearm_bits(flavour, can_arm)
    rc_present, rc_enabled, rc_health = rc
    return mavlink.MAVLink_sys_status_message(
        SENSORS_PRESENT | prearm_present | rc_present,
        SENSORS_PRESENT | prearm_enabled | rc_enabled,
        health | prearm_health | rc_health,
        150,  # load, permille
        16_200,  # mV: a 4S pack
        -1,  # current unknown
        100,  # % remaining
        0,
        0,
        0,
        0,
        0,
        0,
    )


def estimator_status(t: float, ready: bool) -> mavlink.MAVLink_estimator_status_message:
    flags = ESTIMATOR_ALL_GOOD if ready else ESTIMATOR_ATTITUDE_ONLY
    accuracy = 0.5 if ready else 0.0
    return mavlink.MAVLink_estimator_status_message(
        int(t * 1e6), flags, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0, accuracy, accuracy
    )


def ekf_status_report(ready: bool) -> mavlink.MAVLink_ekf_status_report_message:
    """ArduPilot's EKF_STATUS_REPORT: the flags, then the velocity, horizontal position,
    vertical position and compass test ratios (no terrain or airspeed estimate)."""
    r = EKF_TEST_RATIO
    flags = EKF_ALL_GOOD if ready else EKF_CONSTANT_POSITION
    return mavlink.MAVLink_ekf_status_report_message(flags, r, r, r, r, 0.0, 0.0)


def extended_sys_state(landed_state: int) -> mavlink.MAVLink_extended_sys_state_message:
    return mavlink.MAVLink_extended_sys_state_message(
        mavlink.MAV_VTOL_STATE_UNDEFINED, landed_state
    )


def heartbeat(
    autopilot: int, base_mode: int, custom_mode: int, system_status: int
) -> mavlink.MAVLink_heartbeat_message:
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, autopilot, base_mode, custom_mode, system_status, 3
    )


def autopilot_version(
    capabilities: int, version: Sequence[int], uid: int
) -> mavlink.MAVLink_autopilot_version_message:
    """Version word: major<<24 | minor<<16 | patch<<8 | FIRMWARE_VERSION_TYPE_OFFICIAL."""
    major, minor, patch = version
    word = (major << 24) | (minor << 16) | (patch << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
    return mavlink.MAVLink_autopilot_version_message(
        capabilities, word, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid, [0] * 18
    )


def system_time(t: float) -> mavlink.MAVLink_system_time_message:
    """Unix time 0: the mock has no GNSS time, as a vehicle without fix reports."""
    return mavlink.MAVLink_system_time_message(0, _ms(t))


def statustext(severity: int, text: str) -> mavlink.MAVLink_statustext_message:
    return mavlink.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50])
