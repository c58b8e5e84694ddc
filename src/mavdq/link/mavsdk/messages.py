"""MAVSDK telemetry as the pymavlink-shaped samples :class:`StateAssembler` reads, and mavdq
rate setpoints as MAVSDK ``AttitudeRate``.

MAVSDK's telemetry plugin splits ATTITUDE into ``EulerAngle`` (degrees, ``time_boot_ms``
carried as ``timestamp_us``) and ``AngularVelocityBody`` (FRD rad/s, no timestamp), and
LOCAL_POSITION_NED into ``PositionVelocityNed`` (no timestamp). MAVSDK
src/mavsdk/plugins/telemetry/telemetry_impl.cpp: ``process_attitude`` stores the body
rates *before* it queues the Euler callback, so the rates read inside that callback
belong to the same ATTITUDE (or a newer one). ATTITUDE_QUATERNION updates the body rates
too but queues no Euler callback, so the Euler stream is ATTITUDE alone.

Turning these back into ATTITUDE / LOCAL_POSITION_NED look-alikes lets the service's
own :class:`StateAssembler` and :class:`ControlLoop` run unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavsdk.plugins.offboard import AttitudeRate
from mavsdk.plugins.telemetry import AngularVelocityBody, EulerAngle, PositionVelocityNed

from mavdq.control.types import RateSetpoint


@dataclass(frozen=True, slots=True)
class AttitudeSample:
    """ATTITUDE as MAVSDK delivered it: radians, FRD rad/s, and when the callback ran."""

    system_id: int
    time_boot_ms: int
    roll: float
    pitch: float
    yaw: float
    rollspeed: float
    pitchspeed: float
    yawspeed: float
    arrival: float
    """event-loop clock (s) when MAVSDK's callback ran"""
    callback_ns: int
    """``time.perf_counter_ns()`` when MAVSDK's callback ran: the start of the latency"""

    def get_srcSystem(self) -> int:
        return self.system_id


@dataclass(frozen=True, slots=True)
class PositionSample:
    """LOCAL_POSITION_NED as MAVSDK delivered it (m, m/s, NED)."""

    system_id: int
    time_boot_ms: int
    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    arrival: float

    def get_srcSystem(self) -> int:
        return self.system_id


def attitude_sample(
    euler: EulerAngle,
    rates: AngularVelocityBody,
    *,
    system_id: int,
    arrival: float,
    callback_ns: int,
) -> AttitudeSample:
    return AttitudeSample(
        system_id=system_id,
        time_boot_ms=int(euler.timestamp_us) // 1000,
        roll=math.radians(euler.roll_deg),
        pitch=math.radians(euler.pitch_deg),
        yaw=math.radians(euler.yaw_deg),
        rollspeed=float(rates.roll_rad_s),
        pitchspeed=float(rates.pitch_rad_s),
        yawspeed=float(rates.yaw_rad_s),
        arrival=arrival,
        callback_ns=callback_ns,
    )


def position_sample(
    pv: PositionVelocityNed, *, system_id: int, time_boot_ms: int, arrival: float
) -> PositionSample:
    """``time_boot_ms``: MAVSDK drops LOCAL_POSITION_NED's own stamp, so the caller
    passes the newest ATTITUDE stamp (never decreasing, so never rejected as reordered)."""
    p, v = pv.position, pv.velocity
    return PositionSample(
        system_id=system_id,
        time_boot_ms=time_boot_ms,
        x=float(p.north_m),
        y=float(p.east_m),
        z=float(p.down_m),
        vx=float(v.north_m_s),
        vy=float(v.east_m_s),
        vz=float(v.down_m_s),
        arrival=arrival,
    )


def attitude_rate(setpoint: RateSetpoint) -> AttitudeRate:
    """FRD body rates (rad/s) and normalised thrust as MAVSDK's ``AttitudeRate`` (deg/s).

    MAVSDK sends ``SET_ATTITUDE_TARGET`` with type_mask ATTITUDE_IGNORE (128) and the rates
    converted back to rad/s as body rates (MAVSDK src/mavsdk/plugins/offboard/
    offboard_impl.cpp ``send_attitude_rate``), i.e. what the pymavlink backend sends.
    Thrust is clamped to [0, 1]; non-finite values are a caller bug and raise ValueError.
    """
    p, q, r = (float(v) for v in setpoint.body_rates)
    thrust = float(setpoint.thrust)
    if not all(math.isfinite(v) for v in (p, q, r, thrust)):
        raise ValueError(f"rate setpoint must be finite, got rates {(p, q, r)} thrust {thrust}")
    return AttitudeRate(
        math.degrees(p), math.degrees(q), math.degrees(r), min(max(thrust, 0.0), 1.0)
    )
