"""Quaternion attitude control -> body-rate setpoint, after PX4's ``AttitudeControl::update``.

PX4 ``src/modules/mc_att_control/AttitudeControl/AttitudeControl.cpp`` (the
classic law, without the newer reference model): tilt first (the reduced
attitude that only turns the thrust axis), then yaw weighted by
``MC_YAW_WEIGHT``, error ``2·imag(canonical(q⁻¹ q_d))``, P gain per axis (the
yaw gain divided by the yaw weight, as PX4 does), feed-forward body rates
added, rates clamped. Unrolled float arithmetic: it runs every rate-loop tick.
"""

from __future__ import annotations

import math

from mavdq.rotations import Quat, Vec3, quat_multiply
from mavdq.sim.physics.params import AttitudeControl

_mul = quat_multiply  # the reference form the unrolled update below inlines


def _conj_mul(a: Quat, b: Quat) -> Quat:
    """``a⁻¹ ⊗ b`` for a unit quaternion ``a``."""
    return _mul((a[0], -a[1], -a[2], -a[3]), b)


def _z_axis(q: Quat) -> Vec3:
    """Body z axis in NED (third column of R(q)), PX4 ``Quatf::dcm_z``."""
    w, x, y, z = q
    return (2.0 * (w * y + x * z), 2.0 * (y * z - w * x), w * w - x * x - y * y + z * z)


def quat_between(src: Vec3, dst: Vec3) -> Quat:
    """Shortest rotation taking unit ``src`` to unit ``dst`` (PX4 ``Quaternion(src, dst)``)."""
    sx, sy, sz = src
    dx, dy, dz = dst
    cx = sy * dz - sz * dy
    cy = sz * dx - sx * dz
    cz = sx * dy - sy * dx
    dot = sx * dx + sy * dy + sz * dz
    if cx * cx + cy * cy + cz * cz < 1e-10 and dot < 0.0:  # opposite: any perpendicular axis
        ax, ay, az = abs(sx), abs(sy), abs(sz)
        if ax < ay:
            px, py, pz = (1.0, 0.0, 0.0) if ax < az else (0.0, 0.0, 1.0)
        else:
            px, py, pz = (0.0, 1.0, 0.0) if ay < az else (0.0, 0.0, 1.0)
        cx = sy * pz - sz * py
        cy = sz * px - sx * pz
        cz = sx * py - sy * px
        w = 0.0
    else:
        w = dot + math.sqrt((sx * sx + sy * sy + sz * sz) * (dx * dx + dy * dy + dz * dz))
    n = math.sqrt(w * w + cx * cx + cy * cy + cz * cz)
    return (w / n, cx / n, cy / n, cz / n)


class AttitudeController:
    """PX4's attitude P law with its gains and limits resolved once."""

    __slots__ = ("_kp", "_kq", "_kr", "_lim", "_yaw_weight")

    def __init__(self, cfg: AttitudeControl) -> None:
        p = cfg.p
        yw = cfg.yaw_weight
        self._kp = p[0]
        self._kq = p[1]
        self._kr = p[2] / yw if yw > 1e-4 else p[2]
        self._yaw_weight = yw
        self._lim = cfg.rate_limit_rad_s

    def rate_setpoint(self, q: Quat, q_sp: Quat, body_rates_ff: Vec3) -> Vec3:
        """Body FRD rates (rad/s) turning unit ``q`` towards unit ``q_sp``.

        ``_z_axis``, ``quat_between``, ``_mul`` and ``_conj_mul`` inlined with their
        operations unchanged (multiplications by the yaw part's zeros included), as
        the plant runs this at every rate-loop tick in attitude mode.
        """
        sqrt = math.sqrt
        w, x, y, z = q
        sw, sx, sy, sz = q_sp
        # _z_axis(q) and _z_axis(q_sp)
        ax = 2.0 * (w * y + x * z)
        ay = 2.0 * (y * z - w * x)
        az = w * w - x * x - y * y + z * z
        bx = 2.0 * (sw * sy + sx * sz)
        by = 2.0 * (sy * sz - sw * sx)
        bz = sw * sw - sx * sx - sy * sy + sz * sz
        # qd_red = quat_between(z(q), z(q_sp))
        cx = ay * bz - az * by
        cy = az * bx - ax * bz
        cz = ax * by - ay * bx
        dot = ax * bx + ay * by + az * bz
        if cx * cx + cy * cy + cz * cz < 1e-10 and dot < 0.0:  # opposite thrust axes
            rw, rx, ry, rz = quat_between((ax, ay, az), (bx, by, bz))
        else:
            rw = dot + sqrt((ax * ax + ay * ay + az * az) * (bx * bx + by * by + bz * bz))
            n = sqrt(rw * rw + cx * cx + cy * cy + cz * cz)
            rw, rx, ry, rz = rw / n, cx / n, cy / n, cz / n
        if abs(rx) > 1.0 - 1e-5 or abs(ry) > 1.0 - 1e-5:
            dw, dx, dy, dz = sw, sx, sy, sz  # thrust axes opposite: full attitude control decides
        else:  # _mul(qd_red, q)
            dw = rw * w - rx * x - ry * y - rz * z
            dx = rw * x + rx * w + ry * z - rz * y
            dy = rw * y - rx * z + ry * w + rz * x
            dz = rw * z + rx * y - ry * x + rz * w
        # _conj_mul(qd_red, q_sp): its w and z
        nx, ny, nz = -dx, -dy, -dz
        mw = dw * sw - nx * sx - ny * sy - nz * sz
        mz = dw * sz + nx * sy - ny * sx + nz * sw
        if mw < 0.0:
            mw, mz = -mw, -mz
        mw = 1.0 if mw > 1.0 else mw
        mz = 1.0 if mz > 1.0 else (-1.0 if mz < -1.0 else mz)
        yw = self._yaw_weight
        pw = math.cos(yw * math.acos(mw))  # yaw_part = (pw, 0, 0, pz)
        pz = math.sin(yw * math.asin(mz))
        # _mul(qd_red, yaw_part)
        tw = dw * pw - dx * 0.0 - dy * 0.0 - dz * pz
        tx = dw * 0.0 + dx * pw + dy * pz - dz * 0.0
        ty = dw * 0.0 - dx * pz + dy * pw + dz * 0.0
        tz = dw * pz + dx * 0.0 - dy * 0.0 + dz * pw
        # _conj_mul(q, ...)
        qx, qy, qz = -x, -y, -z
        ew = w * tw - qx * tx - qy * ty - qz * tz
        ex = w * tx + qx * tw + qy * tz - qz * ty
        ey = w * ty - qx * tz + qy * tw + qz * tx
        ez = w * tz + qx * ty - qy * tx + qz * tw
        s = 2.0 if ew >= 0.0 else -2.0  # canonical: the short way round
        lx, ly, lz = self._lim
        p = s * ex * self._kp + body_rates_ff[0]
        r = s * ey * self._kq + body_rates_ff[1]
        y = s * ez * self._kr + body_rates_ff[2]
        return (
            lx if p > lx else (-lx if p < -lx else p),
            ly if r > ly else (-ly if r < -ly else r),
            lz if y > lz else (-lz if y < -lz else y),
        )
