"""Simulated sensors: the measured state the MAVLink face publishes.

White noise (1σ per axis) plus a constant bias on position, velocity, body
rates and attitude. Attitude error is a small rotation applied in the body
frame (``q_meas = q ⊗ exp(bias + noise)``), so the measured quaternion stays a
unit quaternion and the Euler angles are computed from it; a tilt of the estimate
fixed in NED (``attitude_tilt_ned_rad``) is applied on the other side,
``exp(tilt) ⊗ q ⊗ exp(bias + noise)``: an estimator's tilt error about north and east
keeps its direction while the vehicle yaws, a body-frame bias turns with it.
"""

from __future__ import annotations

import math

import numpy as np

from mavdq.rotations import (
    Quat,
    Vec3,
    quat_from_axis_angle_vector,
    quat_multiply,
    quat_to_euler,
)
from mavdq.sim.physics.allocation import Motors4
from mavdq.sim.physics.params import Sensors
from mavdq.sim.physics.state import PlantState

Kinematics = tuple[Vec3, Vec3, Quat, Vec3, Vec3]
"""(position_ned, velocity_ned, quaternion, body_rates_frd, euler): PlantState's order."""

_NOISE_BLOCK = 512  # measurements' worth of normals per numpy call


class SensorModel:
    """Seeded measurement model; each ``measure`` call draws fresh noise."""

    __slots__ = ("_block", "_cfg", "_coeffs", "_index", "_rng", "_tilt", "silent")

    def __init__(self, cfg: Sensors, rng: np.random.Generator) -> None:
        self._cfg = cfg
        self._rng = rng
        self.silent = cfg == Sensors()
        """No noise and no bias: ``measure`` returns the true state itself."""
        self._block: list[list[float]] = []
        self._index = _NOISE_BLOCK
        c = cfg
        self._coeffs = (
            *c.position_bias_m, c.position_noise_m,
            *c.velocity_bias_m_s, c.velocity_noise_m_s,
            *c.attitude_bias_rad, c.attitude_noise_rad,
            *c.rate_bias_rad_s, c.rate_noise_rad_s,
        )  # fmt: skip
        tn, te = c.attitude_tilt_ned_rad
        self._tilt: Quat | None = (
            quat_from_axis_angle_vector((tn, te, 0.0)) if tn != 0.0 or te != 0.0 else None
        )
        """exp(tilt) of the NED-fixed tilt, None without one"""

    def _normals(self) -> list[float]:
        if self._index >= _NOISE_BLOCK:
            self._block = self._rng.standard_normal((_NOISE_BLOCK, 12)).tolist()
            self._index = 0
        n = self._block[self._index]
        self._index += 1
        return n

    def measure(self, true: PlantState) -> PlantState:
        if self.silent:
            return true
        return self.measure_body(
            true.t,
            (*true.position_ned, *true.velocity_ned, *true.quaternion, *true.body_rates_frd),
            true.acceleration_ned,
            true.specific_force_frd,
            true.motor_commands,
            true.motor_outputs,
            true.landed,
            true.armed,
        )

    def measure_body(
        self,
        t: float,
        body: tuple[float, ...],
        acceleration_ned: Vec3,
        specific_force_frd: Vec3,
        motor_commands: Motors4,
        motor_outputs: Motors4,
        landed: bool,
        armed: bool,
    ) -> PlantState:
        """``measure`` on the plant's flat body state (``rigid_body.BodyState`` order).

        The plant's fast path: no true PlantState (and no true Euler angles) is built.
        """
        return PlantState(
            t,
            *self.measure_kinematics(body),
            acceleration_ned,
            specific_force_frd,
            motor_commands,
            motor_outputs,
            landed,
            armed,
        )

    def measure_kinematics(self, body: tuple[float, ...]) -> Kinematics:
        """(position, velocity, quaternion, body rates, Euler angles) as measured.

        What telemetry publishes, without the accelerations and motors a PlantState
        also carries: the MAVLink face takes one per telemetry tick.
        """
        (
            pb0, pb1, pb2, ps, vb0, vb1, vb2, vs, ab0, ab1, ab2, at, rb0, rb1, rb2, rs
        ) = self._coeffs  # fmt: skip
        n0, n1, n2, n3, n4, n5, n6, n7, n8, n9, n10, n11 = self._normals()
        p0, p1, p2, v0, v1, v2, aw, ax, ay, az, w0, w1, w2 = body
        # q ⊗ exp(bias + noise): quat_multiply(q, quat_from_axis_angle_vector(rv)), unrolled
        rx, ry, rz = ab0 + at * n6, ab1 + at * n7, ab2 + at * n8
        a2 = rx * rx + ry * ry + rz * rz
        if a2 < 1e-12:
            s = 0.5 - a2 / 48.0
            bw, bx, by, bz = 1.0 - a2 / 8.0, rx * s, ry * s, rz * s
        else:
            a = math.sqrt(a2)
            s = math.sin(0.5 * a) / a
            bw, bx, by, bz = math.cos(0.5 * a), rx * s, ry * s, rz * s
        w = aw * bw - ax * bx - ay * by - az * bz
        x = aw * bx + ax * bw + ay * bz - az * by
        y = aw * by - ax * bz + ay * bw + az * bx
        z = aw * bz + ax * by - ay * bx + az * bw
        q = (w, x, y, z) if self._tilt is None else quat_multiply(self._tilt, (w, x, y, z))
        return (
            (p0 + pb0 + ps * n0, p1 + pb1 + ps * n1, p2 + pb2 + ps * n2),
            (v0 + vb0 + vs * n3, v1 + vb1 + vs * n4, v2 + vb2 + vs * n5),
            q,
            (w0 + rb0 + rs * n9, w1 + rb1 + rs * n10, w2 + rb2 + rs * n11),
            quat_to_euler(q),
        )
