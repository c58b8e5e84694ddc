"""A PX4-style cascade: the baseline a pilot flies today, beside the paper's controller.

One tick, in the order PX4 runs it (``mc_pos_control`` then ``mc_att_control``):

1. position P → velocity setpoint, plus the reference velocity, within the speed limits
   (``PositionControl::_positionControl``, :func:`constrain_xy`);
2. velocity PID → acceleration setpoint, plus the reference acceleration
   (``PositionControl::_velocityControl``; D on the measured acceleration, the filtered
   derivative of the velocity, :class:`VelocityDerivative`);
3. acceleration → normalised thrust vector, tilt-limited, with hover thrust making
   gravity (``_accelerationControl``, :func:`acceleration_to_thrust`, :func:`limit_tilt`);
   then the thrust limits, vertical first, and the integrators' anti-windup
   (:func:`saturate_thrust`);
4. thrust vector and yaw → attitude setpoint (``ControlMath::thrustToAttitude``,
   :func:`thrust_to_attitude`);
5. quaternion attitude P with tilt priority and the yaw weight → body rates, plus the
   reference yaw rate (``AttitudeControl::update``, :func:`attitude_rates`).

The result is the RateSetpoint the paper's controller sends at ``input: rate``: the
autopilot's rate loop stays the actuator, exactly as PX4's own ``mc_rate_control`` sits
below its attitude controller. Everything is NED and FRD as PX4 writes it (positions in
m, ``z`` down); the channel frames of :mod:`mavdq.control.frames` appear only in the
status the flight log reads, so its columns keep their meaning across controllers.

Sources, PX4-Autopilot: ``src/modules/mc_pos_control/PositionControl/PositionControl.cpp``
and ``ControlMath.cpp``, ``src/modules/mc_att_control/AttitudeControl/AttitudeControl.cpp``,
``src/lib/controllib/BlockDerivative.cpp`` and ``BlockLowPass.cpp``. What differs from
PX4, and why, is in docs/cascade.md.

Plain floats and tuples, no numpy: a tick is a few hundred multiply-adds.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import acos, asin, atan2, cos, isfinite, pi, radians, sin, sqrt
from typing import Literal

from mavdq.config.schema import ControllerConfig, RateControllerConfig
from mavdq.control.base import ERROR_STATE_SIZES, ControllerStatus
from mavdq.control.frames import euler_rates, height_from_ned, lateral_angle, longitudinal_angle
from mavdq.control.types import RateSetpoint, Reference, Setpoint, Vec3, VehicleState
from mavdq.errors import UserError
from mavdq.model.channel_model import CHANNELS, GRAVITY, ChannelName
from mavdq.rotations import (
    Quat,
    quat_conjugate,
    quat_from_euler,
    quat_multiply,
    quat_to_euler,
)

"""unit quaternion (w, x, y, z), Hamilton, rotating body FRD into NED (PX4's ``q``)"""

_TINY = 1e-12
"""squared norms below this have no direction (PX4 uses FLT_EPSILON on its floats)"""


# --- the position loops (mc_pos_control) ----------------------------------------------


def constrain_xy(
    first: tuple[float, float], second: tuple[float, float], limit: float
) -> tuple[float, float]:
    """``first + second`` no longer than ``limit``, ``first`` kept whole where it can be
    (PX4 ``ControlMath::constrainXY``): the position loop's correction has priority over
    the reference's velocity feed-forward, so a fast reference never starves the
    correction back to it."""
    sx, sy = first[0] + second[0], first[1] + second[1]
    if sx * sx + sy * sy <= limit * limit:
        return sx, sy
    n0 = sqrt(first[0] * first[0] + first[1] * first[1])
    if n0 >= limit:
        return first[0] / n0 * limit, first[1] / n0 * limit
    dx, dy = second[0] - first[0], second[1] - first[1]
    n1 = sqrt(second[0] * second[0] + second[1] * second[1])
    if dx * dx + dy * dy < 1e-6:  # the two are equal: n0 < limit < 2 n0, so n0 > 0
        return first[0] / n0 * limit, first[1] / n0 * limit
    if n0 < 0.001:
        return second[0] / n1 * limit, second[1] / n1 * limit
    # first + s·u1 on the circle of radius limit, s > 0: s² + 2 m s + |first|² - limit² = 0
    ux, uy = second[0] / n1, second[1] / n1
    m = ux * first[0] + uy * first[1]
    s = -m + sqrt(m * m - (n0 * n0 - limit * limit))
    return first[0] + ux * s, first[1] + uy * s


def limit_tilt(body_z: Vec3, max_tilt: float) -> Vec3:
    """Unit ``body_z`` turned towards NED down until it is at most ``max_tilt`` rad from it,
    its horizontal direction kept (PX4 ``ControlMath::limitTilt`` against ``(0, 0, 1)``)."""
    dot = body_z[2]
    angle = acos(1.0 if dot > 1.0 else (-1.0 if dot < -1.0 else dot))
    if angle > max_tilt:
        angle = max_tilt
    rx, ry = body_z[0], body_z[1]
    n2 = rx * rx + ry * ry
    if n2 < _TINY:  # exactly level (or inverted): any direction, as PX4 picks x
        rx, ry, n2 = 1.0, 0.0, 1.0
    k = sin(angle) / sqrt(n2)
    return (k * rx, k * ry, cos(angle))


def acceleration_to_thrust(
    acc_sp: Vec3, hover_thrust: float, max_tilt: float, thrust_min: float
) -> Vec3:
    """NED acceleration setpoint (m/s²) → normalised NED thrust vector (PX4
    ``PositionControl::_accelerationControl``).

    The tilt comes from the horizontal demand against standard gravity alone (vertical
    acceleration does not change it), limited to ``max_tilt``; the collective thrust makes
    the vertical demand with ``hover_thrust`` producing 1 g, divided by the planned tilt's
    cosine (PX4's tilt compensation), and never below ``thrust_min``. A north demand
    tilts the thrust north: body z (down) leans south, the nose goes down.
    """
    ax, ay, az = acc_sp
    n = sqrt(ax * ax + ay * ay + GRAVITY * GRAVITY)
    bx, by, bz = limit_tilt((-ax / n, -ay / n, GRAVITY / n), max_tilt)
    collective = (az * (hover_thrust / GRAVITY) - hover_thrust) / bz
    if collective > -thrust_min:
        collective = -thrust_min
    return (bx * collective, by * collective, bz * collective)


def saturate_thrust(
    thrust: Vec3,
    acc_sp: Vec3,
    vel_error: Vec3,
    *,
    hover_thrust: float,
    thrust_min: float,
    thrust_max: float,
    xy_margin: float,
    xy_vel_p: float,
) -> tuple[Vec3, Vec3]:
    """The thrust vector within ``thrust_max``, and the velocity error the integrators may
    take this tick (PX4 ``_velocityControl`` after ``_accelerationControl``).

    Vertical has priority but leaves ``xy_margin`` for horizontal control; horizontal
    gets what is left. Anti-windup: the vertical integrator takes no error that pushes
    further into a saturated thrust (at ``thrust_min`` wanting down, at ``thrust_max``
    wanting up); the horizontal one is tracking anti-windup (Rundqwist 1990), its error
    reduced by ``2/xy_vel_p`` times the acceleration the limits cut off, so in saturation
    it unwinds towards the output it can have instead of growing.
    """
    tx, ty, tz = thrust
    ex, ey, ez = vel_error
    if (tz >= -thrust_min and ez >= 0.0) or (tz <= -thrust_max and ez <= 0.0):
        ez = 0.0
    txy = sqrt(tx * tx + ty * ty)
    allocated = txy if txy < xy_margin else xy_margin
    tz_floor = -sqrt(thrust_max * thrust_max - allocated * allocated)
    if tz < tz_floor:
        tz = tz_floor
    xy_room = thrust_max * thrust_max - tz * tz
    txy_max = sqrt(xy_room) if xy_room > 0.0 else 0.0
    if txy > txy_max:
        tx, ty = tx / txy * txy_max, ty / txy * txy_max
    scale = GRAVITY / hover_thrust
    arw = 2.0 / xy_vel_p
    # PX4 runs the tracking anti-windup only when the limits cut the demand: the produced
    # acceleration is also smaller than asked whenever the vertical axis takes thrust
    # (produced = demand·(1 − a_z/g)), which is no saturation.
    px, py = tx * scale, ty * scale
    if acc_sp[0] * acc_sp[0] + acc_sp[1] * acc_sp[1] > px * px + py * py:
        ex -= arw * (acc_sp[0] - px)
        ey -= arw * (acc_sp[1] - py)
    return (tx, ty, tz), (ex, ey, ez)


@dataclass(slots=True)
class VelocityDerivative:
    """The measured acceleration the D terms use: the velocity differenced at ``dt`` and
    low-passed at ``cutoff_hz`` (PX4 ``BlockDerivative`` over ``BlockLowPass``,
    ``MPC_VELD_LP``). The first sample after a restart gives 0, as PX4's does: a
    derivative across a gap in the ticks would be a spike, not an acceleration."""

    dt: float
    cutoff_hz: float
    previous: Vec3 | None = None
    value: Vec3 = (0.0, 0.0, 0.0)

    def restart(self) -> None:
        self.previous = None

    def update(self, velocity: Vec3) -> Vec3:
        previous, self.previous = self.previous, velocity
        if previous is None:
            self.value = (0.0, 0.0, 0.0)
            return self.value
        b = 2.0 * pi * self.cutoff_hz * self.dt
        a = b / (1.0 + b) if self.cutoff_hz > 0.0 else 1.0
        inv = 1.0 / self.dt
        v = self.value
        self.value = (
            v[0] + a * ((velocity[0] - previous[0]) * inv - v[0]),
            v[1] + a * ((velocity[1] - previous[1]) * inv - v[1]),
            v[2] + a * ((velocity[2] - previous[2]) * inv - v[2]),
        )
        return self.value


# --- attitude (ControlMath::thrustToAttitude, mc_att_control) ---------------------------


def _body_z(q: Quat) -> Vec3:
    """Body z axis in NED: the third column of R(q) (PX4 ``Quatf::dcm_z``)."""
    w, x, y, z = q
    return (2.0 * (w * y + x * z), 2.0 * (y * z - w * x), w * w - x * x - y * y + z * z)


def _quat_between(src: Vec3, dst: Vec3) -> Quat:
    """Shortest rotation taking unit ``src`` to unit ``dst`` (PX4 ``Quaternion(src, dst)``);
    for opposite vectors a half turn about an axis perpendicular to ``src``."""
    sx, sy, sz = src
    dx, dy, dz = dst
    cx, cy, cz = sy * dz - sz * dy, sz * dx - sx * dz, sx * dy - sy * dx
    dot = sx * dx + sy * dy + sz * dz
    if cx * cx + cy * cy + cz * cz < 1e-10 and dot < 0.0:
        ax, ay, az = abs(sx), abs(sy), abs(sz)
        if ax < ay:
            cx, cy, cz = (0.0, sz, -sy) if ax < az else (sy, -sx, 0.0)
        else:
            cx, cy, cz = (-sz, 0.0, sx) if ay < az else (sy, -sx, 0.0)
        w = 0.0
    else:
        w = dot + sqrt((sx * sx + sy * sy + sz * sz) * (dx * dx + dy * dy + dz * dz))
    n = sqrt(w * w + cx * cx + cy * cy + cz * cz)
    return (w / n, cx / n, cy / n, cz / n)


def _quat_from_dcm(m: tuple[Vec3, Vec3, Vec3]) -> Quat:
    """Rotation matrix (rows) → unit quaternion, the numerically safe branch (Shepperd)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 2.0 * sqrt(trace + 1.0)
        return (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    if m00 > m11 and m00 > m22:
        s = 2.0 * sqrt(1.0 + m00 - m11 - m22)
        return ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    if m11 > m22:
        s = 2.0 * sqrt(1.0 + m11 - m00 - m22)
        return ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    s = 2.0 * sqrt(1.0 + m22 - m00 - m11)
    return ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)


def thrust_to_attitude(thrust: Vec3, yaw: float) -> Quat:
    """The attitude whose thrust (along body -z) points along the NED ``thrust`` vector,
    heading ``yaw`` (PX4 ``ControlMath::thrustToAttitude`` → ``bodyzToAttitude``): body x
    is the heading's direction made perpendicular to the thrust, so a tilt never turns
    the nose. No thrust at all is level."""
    zx, zy, zz = -thrust[0], -thrust[1], -thrust[2]
    n2 = zx * zx + zy * zy + zz * zz
    if n2 < _TINY:
        zx, zy, zz, n2 = 0.0, 0.0, 1.0, 1.0
    n = sqrt(n2)
    zx, zy, zz = zx / n, zy / n, zz / n
    yc = (-sin(yaw), cos(yaw))  # the heading turned by +90°, horizontal
    # body x = y_C × body z
    xx, xy, xz = yc[1] * zz, -yc[0] * zz, yc[0] * zy - yc[1] * zx
    if zz < 0.0:  # upside down: keep the nose to the front
        xx, xy, xz = -xx, -xy, -xz
    if abs(zz) < 1e-6:  # thrust horizontal: heading undefined, body x down
        xx, xy, xz = 0.0, 0.0, 1.0
    nx = sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / nx, xy / nx, xz / nx
    # body y = body z × body x
    yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    return _quat_from_dcm(((xx, yx, zx), (xy, yy, zy), (xz, yz, zz)))


def attitude_rates(q: Quat, q_sp: Quat, gains: Vec3, yaw_weight: float) -> Vec3:
    """FRD body rates (rad/s) turning ``q`` towards ``q_sp`` (PX4 ``AttitudeControl::update``
    before its feed-forward and rate limits).

    Tilt first: the reduced setpoint turns the thrust axis the shortest way, and only
    ``yaw_weight`` of the remaining rotation about it is asked for, so a large yaw error
    never costs thrust direction. The error is ``2·imag(q⁻¹ q_d)`` the short way round
    (for small angles, the roll, pitch and yaw errors), times ``gains`` per axis; the yaw
    gain is divided by ``yaw_weight`` as PX4 does, so the small-error yaw gain is the
    configured one.
    """
    e_z, e_z_sp = _body_z(q), _body_z(q_sp)
    reduced = _quat_between(e_z, e_z_sp)
    if abs(reduced[1]) > 1.0 - 1e-5 or abs(reduced[2]) > 1.0 - 1e-5:
        reduced = q_sp  # thrust axes opposite: full attitude control decides
    else:
        reduced = quat_multiply(reduced, q)
    mix = quat_multiply(quat_conjugate(reduced), q_sp)
    mw, mz = (mix[0], mix[3]) if mix[0] >= 0.0 else (-mix[0], -mix[3])
    mw = 1.0 if mw > 1.0 else mw
    mz = 1.0 if mz > 1.0 else (-1.0 if mz < -1.0 else mz)
    target = quat_multiply(
        reduced, (cos(yaw_weight * acos(mw)), 0.0, 0.0, sin(yaw_weight * asin(mz)))
    )
    ew, ex, ey, ez = quat_multiply(quat_conjugate(q), target)
    k = 2.0 if ew >= 0.0 else -2.0
    yaw_gain = gains[2] / yaw_weight if yaw_weight > 1e-4 else gains[2]
    return (k * ex * gains[0], k * ey * gains[1], k * ez * yaw_gain)


# --- the controller ---------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class CascadeTerms:
    """One channel's applied input for the flight log (``ChannelTerms``): the cascade's
    whole output is feedback, so ``u_N = u`` and there is no ``u_R``."""

    u: float
    u_N: float
    u_R: float = 0.0


LOG_COLUMNS = (
    # velocity setpoint, m/s NED (PX4's vehicle_local_position_setpoint)
    *("vsp_n", "vsp_e", "vsp_d"),
    *("asp_n", "asp_e", "asp_d"),  # acceleration setpoint before the thrust limits, m/s²
    *("vint_n", "vint_e", "vint_d"),  # velocity integrators, m/s²
    *("accel_n", "accel_e", "accel_d"),  # filtered velocity derivative the D terms use, m/s²
    *("roll_sp", "pitch_sp", "yaw_sp"),  # attitude setpoint, rad (vehicle_attitude_setpoint)
    "thr_sp",  # collective thrust before the autopilot profile's tilt handling, 0..1
)
"""names of ``status().extra``, the cascade's own flight-log columns"""
_ZERO_STATUS = ControllerStatus(
    errors={ch: (0.0,) * ERROR_STATE_SIZES[ch] for ch in CHANNELS},
    channels={ch: CascadeTerms(0.0, 0.0) for ch in CHANNELS},
    extra=(0.0,) * len(LOG_COLUMNS),
)
"""what status() gives between a reset and the first tick"""


class CascadeController:
    """PX4's position and attitude controllers, flown offboard above the autopilot's rate
    loop, with PX4's default gains from the config's ``cascade:`` section.

    ``tilt_compensation`` belongs to the autopilot profile (DESIGN §7): with it (PX4) the
    collective thrust is sent as PX4's position controller computes it, already divided
    by the planned tilt's cosine; without it (ArduPilot, which boosts by the measured tilt
    itself) it is multiplied back by the measured ``cos φ cos θ``, so the vehicle still
    makes the planned thrust.
    """

    log_columns: tuple[str, ...] = LOG_COLUMNS
    holds_on_ground = False
    """PX4 integrates through its take-off ramp: held until lift-off, the velocity
    integrator could never make up a thrust deficit (mass_error's 0.69 against 0.55)"""

    def __init__(
        self, config: ControllerConfig, *, tilt_compensation: bool = True, name: str = "cascade"
    ) -> None:
        if not isinstance(config, RateControllerConfig):
            raise UserError(
                f"controller {name!r}: config {config.name!r} is input: {config.input}, and "
                "the cascade flies only input: rate (body rates + thrust through the "
                "autopilot's rate loop, as PX4's own attitude controller does); use a "
                "rate-level config such as configs/x650.yaml"
            )
        gains = config.cascade
        if gains is None:
            raise UserError(
                f"controller {name!r}: config {config.name!r} has no cascade: section (the "
                "cascade's gains, PX4's defaults in configs/x650.yaml)"
            )
        self.name = name
        self.input_level: Literal["rate", "torque"] = "rate"
        self.config = config
        self.dt = 1.0 / config.loop_rate_hz
        self.tilt_compensation = tilt_compensation
        self._feedforward = config.reference_feedforward
        limits = config.limits
        self._pos_p = (gains.xy_p, gains.xy_p, gains.z_p)
        self._vel_p = (gains.xy_vel_p_acc, gains.xy_vel_p_acc, gains.z_vel_p_acc)
        self._vel_i = (gains.xy_vel_i_acc, gains.xy_vel_i_acc, gains.z_vel_i_acc)
        self._vel_d = (gains.xy_vel_d_acc, gains.xy_vel_d_acc, gains.z_vel_d_acc)
        self._xy_vel_max = gains.xy_vel_max_m_s
        self._climb_max = limits.climb_speed_max_m_s
        self._descent_max = limits.descent_speed_max_m_s
        self._xy_margin = gains.thr_xy_marg
        self._att_p = (gains.roll_p, gains.pitch_p, gains.yaw_p)
        self._yaw_weight = gains.yaw_weight
        self._tilt = radians(limits.tilt_deg)
        self._cos_tilt_floor = cos(self._tilt) ** 2
        self._rp_rate = radians(limits.roll_pitch_rate_dps)
        self._yaw_rate = radians(limits.yaw_rate_dps)
        self._hover = config.channels.z.model.hover_thrust
        self._thrust_min = limits.thrust_min
        self._thrust_max = limits.thrust_max
        self._derivative = VelocityDerivative(self.dt, gains.veld_lp_hz)
        self._vel_int: Vec3 = (0.0, 0.0, 0.0)
        self._frozen = False
        self._status = _ZERO_STATUS

    # ------------------------------------------------------------------ state

    @property
    def velocity_integral(self) -> Vec3:
        """The velocity integrators, NED m/s² (PX4 ``_vel_int``)."""
        return self._vel_int

    def reset(self, state: VehicleState, reference: Reference) -> None:
        """Integrators at zero (PX4's start: the hover thrust carries the weight) and the
        velocity derivative restarted at the current velocity."""
        self._vel_int = (0.0, 0.0, 0.0)
        self._derivative.restart()
        self._status = _ZERO_STATUS

    def resume(self, state: VehicleState, reference: Reference) -> None:
        """As :meth:`reset`, keeping the velocity integrators: PX4 clears them only on the
        ground (MulticopterPositionControl.cpp: ``not_taken_off || flying_but_ground_contact``
        → ``resetIntegral``), and in the air they hold the wind and the weight."""
        self._derivative.restart()
        self._status = _ZERO_STATUS

    def set_frozen(self, frozen: bool) -> None:
        """Hold the velocity integrators (stale telemetry, on the ground). The velocity
        derivative is a measurement, not a state that winds up: it restarts instead, since
        each call marks a break in the ticks it sees (staleness begins or ends, lift-off)."""
        self._frozen = frozen
        self._derivative.restart()

    def status(self) -> ControllerStatus:
        """Errors in the paper's channel frames (x forward, y right, yaw, z up, as the
        flight log's columns mean them): position then velocity error; for x and y the
        channel angle minus its setpoint, then its rate minus the commanded rate; for yaw
        the wrapped angle and rate errors; for z height and climb errors. Channel inputs:
        the commanded channel angle rates (``θ_ch'``, ``φ'``, ``ψ'``) and the vertical
        thrust above hover, the units the paper's channels use. ``extra``: :data:`LOG_COLUMNS`."""
        return self._status

    def idle_setpoint(self) -> Setpoint:
        return RateSetpoint((0.0, 0.0, 0.0), 0.0)

    def level_setpoint(self, roll: float, pitch: float) -> Setpoint:
        """The attitude P towards level, tilt only (no yaw rate), within the rate limits:
        what PX4's attitude controller does with a level setpoint and no yaw demand. The
        thrust is a tick's for a level thrust vector and an acceleration setpoint of the
        vertical integrator alone (what it had learned of the hover thrust), so a heavy
        vehicle is not dropped to the config's hover thrust. A non-finite angle counts as
        level: NaN passes every clamp."""
        if not (isfinite(roll) and isfinite(pitch)):
            roll = pitch = 0.0
        q = quat_from_euler(roll, pitch, 0.0)
        p, q_rate, _ = attitude_rates(q, (1.0, 0.0, 0.0, 0.0), self._att_p, 0.0)
        lim = self._rp_rate
        # acceleration_to_thrust of (0, 0, vint_d) with the thrust vector level (bz = 1)
        hover, t_min, t_max = self._hover, self._thrust_min, self._thrust_max
        sent = max(hover - self._vel_int[2] * (hover / GRAVITY), t_min)
        if not self.tilt_compensation:
            tilt = cos(roll) * cos(pitch)
            sent *= tilt if tilt > self._cos_tilt_floor else self._cos_tilt_floor
        return RateSetpoint(
            (
                lim if p > lim else (-lim if p < -lim else p),
                lim if q_rate > lim else (-lim if q_rate < -lim else q_rate),
                0.0,
            ),
            t_max if sent > t_max else (t_min if sent < t_min else sent),
        )

    # ------------------------------------------------------------------ tick

    def update(self, state: VehicleState, reference: Reference) -> Setpoint:
        """One tick of the cascade (module docstring). Raises ValueError, before the
        integrators or the derivative move, when the state or the reference is not finite:
        a NaN would pass every limit (NaN compares false) and stay in the integrators."""
        values = (
            *state.position_ned,
            *state.velocity_ned,
            *state.euler,
            *state.body_rates,
            *reference.position,
            *reference.velocity,
            *reference.acceleration,
            reference.yaw,
            reference.yaw_rate,
        )
        if not isfinite(sum(values)):
            raise ValueError(
                f"{self.name} controller: refusing a non-finite state or reference "
                f"(state {state}, reference {reference})"
            )
        px, py, pz = state.position_ned
        vx, vy, vz = state.velocity_ned
        roll, pitch, yaw = state.euler
        rx, ry, rz = reference.position
        if self._feedforward:
            vff, aff, yaw_rate_ff = reference.velocity, reference.acceleration, reference.yaw_rate
        else:
            vff, aff, yaw_rate_ff = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0

        # 1. position P + velocity feed-forward, within the speed limits
        kp = self._pos_p
        corr = (kp[0] * (rx - px), kp[1] * (ry - py))
        vsp_n, vsp_e = constrain_xy(corr, (vff[0], vff[1]), self._xy_vel_max)
        vsp_d = vff[2] + kp[2] * (rz - pz)
        vsp_d = -self._climb_max if vsp_d < -self._climb_max else vsp_d
        vsp_d = self._descent_max if vsp_d > self._descent_max else vsp_d

        # 2. velocity PID + acceleration feed-forward (D on the measured acceleration)
        accel = self._derivative.update((vx, vy, vz))
        err = (vsp_n - vx, vsp_e - vy, vsp_d - vz)
        kv, kd, vint = self._vel_p, self._vel_d, self._vel_int
        acc_sp = (
            aff[0] + kv[0] * err[0] + vint[0] - kd[0] * accel[0],
            aff[1] + kv[1] * err[1] + vint[1] - kd[1] * accel[1],
            aff[2] + kv[2] * err[2] + vint[2] - kd[2] * accel[2],
        )

        # 3. thrust vector, its limits, and the integrators behind them
        hover = self._hover
        thrust = acceleration_to_thrust(acc_sp, hover, self._tilt, self._thrust_min)
        thrust, int_err = saturate_thrust(
            thrust,
            acc_sp,
            err,
            hover_thrust=hover,
            thrust_min=self._thrust_min,
            thrust_max=self._thrust_max,
            xy_margin=self._xy_margin,
            xy_vel_p=self._vel_p[0],
        )
        if not self._frozen:
            ki, dt = self._vel_i, self.dt
            iz = vint[2] + int_err[2] * ki[2] * dt
            iz = GRAVITY if iz > GRAVITY else (-GRAVITY if iz < -GRAVITY else iz)  # PX4's bound
            self._vel_int = (
                vint[0] + int_err[0] * ki[0] * dt,
                vint[1] + int_err[1] * ki[1] * dt,
                iz,
            )

        # 4-5. attitude setpoint, attitude P, yaw-rate feed-forward, rate limits
        q = quat_from_euler(roll, pitch, yaw)
        q_sp = thrust_to_attitude(thrust, reference.yaw)
        p, q_rate, r = attitude_rates(q, q_sp, self._att_p, self._yaw_weight)
        # NED down expressed in the body frame: the yaw rate about the world's vertical
        sr, cr, sp, cp = sin(roll), cos(roll), sin(pitch), cos(pitch)
        p += -sp * yaw_rate_ff
        q_rate += cp * sr * yaw_rate_ff
        r += cp * cr * yaw_rate_ff
        rp, yr = self._rp_rate, self._yaw_rate
        p = rp if p > rp else (-rp if p < -rp else p)
        q_rate = rp if q_rate > rp else (-rp if q_rate < -rp else q_rate)
        r = yr if r > yr else (-yr if r < -yr else r)

        collective = sqrt(thrust[0] * thrust[0] + thrust[1] * thrust[1] + thrust[2] * thrust[2])
        sent = collective
        if not self.tilt_compensation:
            tilt = cp * cr
            sent *= tilt if tilt > self._cos_tilt_floor else self._cos_tilt_floor
        t_min, t_max = self._thrust_min, self._thrust_max
        sent = t_max if sent > t_max else (t_min if sent < t_min else sent)

        self._status = self._make_status(
            state,
            reference,
            q_sp,
            (p, q_rate, r),
            thrust,
            collective,
            (vsp_n, vsp_e, vsp_d),
            acc_sp,
            accel,
        )
        return RateSetpoint((p, q_rate, r), sent)

    def _make_status(
        self,
        state: VehicleState,
        reference: Reference,
        q_sp: Quat,
        rates: Vec3,
        thrust: Vec3,
        collective: float,
        vel_sp: Vec3,
        acc_sp: Vec3,
        accel: Vec3,
    ) -> ControllerStatus:
        """The tick for the flight log, in the paper's channel frames (see :meth:`status`)."""
        roll, pitch, yaw = state.euler
        roll_sp, pitch_sp, yaw_sp = quat_to_euler(q_sp)
        roll_dot, pitch_dot, yaw_dot = euler_rates(state.body_rates, roll, pitch)
        cmd_roll_dot, cmd_pitch_dot, cmd_yaw_dot = euler_rates(rates, roll, pitch)
        c, s = cos(yaw), sin(yaw)
        dn = state.position_ned[0] - reference.position[0]
        de = state.position_ned[1] - reference.position[1]
        dvn = state.velocity_ned[0] - reference.velocity[0]
        dve = state.velocity_ned[1] - reference.velocity[1]
        yaw_err = yaw - reference.yaw
        errors: dict[ChannelName, tuple[float, ...]] = {
            "x": (
                c * dn + s * de,
                c * dvn + s * dve,
                longitudinal_angle(pitch) - longitudinal_angle(pitch_sp),
                longitudinal_angle(pitch_dot) - longitudinal_angle(cmd_pitch_dot),
            ),
            "y": (
                c * de - s * dn,
                c * dve - s * dvn,
                lateral_angle(roll) - lateral_angle(roll_sp),
                lateral_angle(roll_dot) - lateral_angle(cmd_roll_dot),
            ),
            "yaw": (atan2(sin(yaw_err), cos(yaw_err)), yaw_dot - reference.yaw_rate),
            "z": (
                height_from_ned(state.position_ned[2]) - height_from_ned(reference.position[2]),
                height_from_ned(state.velocity_ned[2]) - height_from_ned(reference.velocity[2]),
            ),
        }
        u_x = longitudinal_angle(cmd_pitch_dot)
        u_y = lateral_angle(cmd_roll_dot)
        u_z = height_from_ned(thrust[2]) - self._hover
        vint = self._vel_int
        return ControllerStatus(
            errors=errors,
            channels={
                "x": CascadeTerms(u_x, u_x),
                "y": CascadeTerms(u_y, u_y),
                "yaw": CascadeTerms(cmd_yaw_dot, cmd_yaw_dot),
                "z": CascadeTerms(u_z, u_z),
            },
            extra=(*vel_sp, *acc_sp, *vint, *accel, roll_sp, pitch_sp, yaw_sp, collective),
        )
