"""Quaternion helpers on plain floats (Hamilton, ``(w, x, y, z)``, body FRD -> NED).

Pure math shared by the mock's plant and the controllers (the cascade's attitude loop), so
that neither imports the other.

Plain tuples and the ``math`` module, not numpy: one numpy op on a 3-vector costs
about a microsecond, and the plant's whole physics step has a 10 µs budget.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def quat_multiply(a: Quat, b: Quat) -> Quat:
    """Hamilton product ``a ⊗ b`` (apply ``b`` first, then ``a``)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_conjugate(q: Quat) -> Quat:
    """The inverse rotation of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


def quat_normalize(q: Quat) -> Quat:
    """``q / |q|``; raises on a zero quaternion rather than inventing an attitude."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if n == 0.0:
        raise ValueError("zero quaternion has no attitude")
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """``v`` (body FRD) expressed in NED: ``R(q) v``."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 (q_vec × v); v' = v + w t + q_vec × t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def quat_rotate_inverse(q: Quat, v: Vec3) -> Vec3:
    """``v`` (NED) expressed in body FRD: ``R(q)ᵀ v``."""
    return quat_rotate(quat_conjugate(q), v)


def quat_from_axis_angle_vector(rv: Vec3) -> Quat:
    """Exponential map: the rotation by ``|rv|`` rad about ``rv`` (exact, small-angle safe)."""
    ax, ay, az = rv
    a2 = ax * ax + ay * ay + az * az
    if a2 < 1e-12:
        # Taylor terms of cos(a/2) and sin(a/2)/a to well below float resolution.
        s = 0.5 - a2 / 48.0
        return (1.0 - a2 / 8.0, ax * s, ay * s, az * s)
    a = math.sqrt(a2)
    s = math.sin(0.5 * a) / a
    return (math.cos(0.5 * a), ax * s, ay * s, az * s)


def quat_to_rotation_vector(q: Quat) -> Vec3:
    """Logarithmic map of a unit quaternion (shortest way round)."""
    w, x, y, z = q
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    angle = 2.0 * math.atan2(s, w)
    k = angle / s
    return (x * k, y * k, z * k)


def quat_from_euler(roll: float, pitch: float, yaw: float) -> Quat:
    """ZYX (yaw, pitch, roll) Euler angles in radians, as MAVLink ``ATTITUDE`` uses."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_to_euler(q: Quat) -> Vec3:
    """ZYX Euler angles ``(roll, pitch, yaw)`` in radians; pitch clamped at ±90°."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sp = 2.0 * (w * y - z * x)
    pitch = math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def cos_tilt(q: Quat) -> float:
    """``cos φ cos θ``: the NED z component of the body z axis (R₃₃)."""
    return 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])
