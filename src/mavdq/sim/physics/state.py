"""The plant's state as the autopilot face reads it: immutable, SI, NED/FRD.

A ``NamedTuple`` rather than a frozen dataclass: it is built at every telemetry
tick, and constructing it is three times cheaper.
"""

from __future__ import annotations

from typing import NamedTuple

from mavdq.rotations import Quat, Vec3


class PlantState(NamedTuple):
    """One snapshot of the vehicle (true, or as measured by the simulated sensors)."""

    t: float  # simulated seconds since the plant started
    position_ned: Vec3  # m
    velocity_ned: Vec3  # m/s
    quaternion: Quat  # (w, x, y, z), body FRD -> NED
    body_rates_frd: Vec3  # rad/s
    euler: Vec3  # (roll, pitch, yaw) rad, ZYX
    acceleration_ned: Vec3  # m/s², kinematic (gravity included: 0 in hover, +g in free fall)
    specific_force_frd: Vec3  # m/s², what an accelerometer reads (−g on z at rest)
    motor_commands: tuple[float, float, float, float]  # allocator outputs 0..1, PX4 order
    motor_outputs: tuple[float, float, float, float]  # lagged motor thrust fraction 0..1
    landed: bool
    armed: bool
