"""The paper's rate-level tick as one piece of straight-line float code, compiled at install.

Two classes, both plain typed Python that imports only ``math``, ``copy`` and ``typing``,
so that mypyc compiles them to C when the package is installed (setup.py), as it does the
plant's stepping kernel (:mod:`mavdq.sim.physics.kernel`):

* :class:`ChannelCore`: one channel's per-tick arithmetic and its state: the command
  ``u = u_N + u_R + u_ff`` within its limits (Eqs. 5-6, ``u_R = g (z_n - e_1)`` of
  Eq. 10) and the compensator's advance ``z_{k+1} = A_d z_k + B_d [e_1, u - u_ff]ᵀ`` on
  the applied input. :class:`~mavdq.control.channel.ChannelController` keeps the rest
  (the discretisation, the steady-state reset and resume) and ticks through it: there is
  one copy of the channel arithmetic.
* :class:`RateTick`: :meth:`DecoupledController.update
  <mavdq.control.decoupled.DecoupledController.update>` at rate level, every step inlined
  with the same operations in the same order: the heading frame, Section 2's error states
  and the feed-forward, the channels' angle-rate bounds, the tilt cut, the vertical-speed
  bounds, the body-rate mixing and its clamp, the thrust. The controller's own methods
  stay the reference a reader follows; tests/control/test_rate_kernel.py holds the two
  equal to the bit, compiled and interpreted.

Why: the tick runs between an ATTITUDE's arrival and the setpoint that answers it, after
the process slept most of a period, with its caches cold. There the controller's methods
cost ~120 µs where this class costs ~60 compiled (benchmarks/bench_controller.py's
``after idle``), and that span is what the autopilot waits for
(benchmarks/bench_wire_latency.py). Compiled or interpreted, the operations are the same
IEEE ones in the same order (the build keeps the C compiler from fusing them), so which
one runs (:mod:`mavdq.control.rate_kernel_select`) changes speed, never a result.
"""

from __future__ import annotations

from copy import deepcopy
from math import acos, cos, isfinite, pi, sin, sqrt, tan
from typing import Any, Final

TWO_PI: Final = 2.0 * pi


def _vec3(values: Any) -> tuple[float, float, float]:
    """Three Python floats (``float`` or a subclass such as ``numpy.float64``, whose
    arithmetic is a double's) from an untyped sequence; TypeError for anything else (an
    int, a numpy float32, a Decimal: Python computes with those in their own arithmetic,
    which the methods then do, so the tick refuses them rather than convert them). Through
    this function's declared result mypyc keeps them as C doubles."""
    x, y, z = values
    return _float(x), _float(y), _float(z)


def _float(value: Any) -> float:
    if not isinstance(value, float):
        raise TypeError(f"the rate tick takes Python floats, not {type(value).__name__}")
    return value


class ChannelCore:
    """One channel's gains, compensator coefficients and state, for order 2 or 4.

    Its methods take floats: compiled, an int argument arrives as the double of its value
    (the same value; interpreted it stays an int, and the results are equal)."""

    def __init__(
        self,
        name: str,
        order: int,
        gains: tuple[float, ...],
        out_gain: float,
        ad: tuple[float, ...],
        be: tuple[float, ...],
        bu: tuple[float, ...],
        compensate: bool,
    ) -> None:
        """``ad`` is ``A_d`` row by row (n² values), ``be``/``bu`` the columns of ``B_d``
        for ``e_1`` and ``u``; ``out_gain`` is ``g = fⁿ/b``."""
        if order not in (2, 4) or len(gains) != order or len(ad) != order * order:
            raise ValueError(f"channel {name}: a compensator core of order 2 or 4, got {order}")
        self.name = name
        self.order = order
        self.gains = gains
        self.ad = ad
        self.be = be
        self.bu = bu
        k = (*gains, 0.0, 0.0)
        self.k1: float = k[0]
        self.k2: float = k[1]
        self.k3: float = k[2]
        self.k4: float = k[3]
        self.out_gain: float = out_gain
        a = (*ad, *((0.0,) * (16 - len(ad))))
        b_e = (*be, 0.0, 0.0)
        b_u = (*bu, 0.0, 0.0)
        if order == 4:
            if a[1] != 0.0 or a[2] != 0.0 or a[3] != 0.0 or a[6] != 0.0 or a[7] != 0.0:
                raise ValueError("expected a lower-triangular A_d from the chain realisation")
            if a[11] != 0.0:
                raise ValueError("expected a lower-triangular A_d from the chain realisation")
            self.a00: float = a[0]
            self.a01: float = 0.0
            self.a10: float = a[4]
            self.a11: float = a[5]
            self.a20: float = a[8]
            self.a21: float = a[9]
            self.a22: float = a[10]
            self.a30: float = a[12]
            self.a31: float = a[13]
            self.a32: float = a[14]
            self.a33: float = a[15]
        else:
            self.a00 = a[0]
            self.a01 = a[1]
            self.a10 = a[2]
            self.a11 = a[3]
            self.a20 = self.a21 = self.a22 = 0.0
            self.a30 = self.a31 = self.a32 = self.a33 = 0.0
        self.be0: float = b_e[0]
        self.be1: float = b_e[1]
        self.be2: float = b_e[2]
        self.be3: float = b_e[3]
        self.bu0: float = b_u[0]
        self.bu1: float = b_u[1]
        self.bu2: float = b_u[2]
        self.bu3: float = b_u[3]
        self.compensate = compensate
        """False flies the nominal controller alone (``u_R = 0``)."""
        self.frozen = False
        """True holds the compensator states (stale telemetry: nothing to integrate)."""
        self.z0 = self.z1 = self.z2 = self.z3 = 0.0
        # what :meth:`command` computed for :meth:`apply`
        self.pending_e1 = self.pending_u = self.pending_u_nominal = 0.0
        self.pending_u_robust = self.pending_u_ff = 0.0
        self.pending_saturated = False
        # the last tick, for the flight log
        self.u = self.u_nominal = self.u_robust = self.u_ff = 0.0
        self.saturated = False

    def __deepcopy__(self, memo: dict[int, Any]) -> ChannelCore:
        """A copy with the same state (a compiled class has no ``__dict__`` to copy)."""
        new = ChannelCore(
            self.name, self.order, self.gains, self.out_gain, self.ad, self.be, self.bu,
            self.compensate,
        )  # fmt: skip
        new.frozen = self.frozen
        new.z0, new.z1, new.z2, new.z3 = self.z0, self.z1, self.z2, self.z3
        new.pending_e1, new.pending_u = self.pending_e1, self.pending_u
        new.pending_u_nominal, new.pending_u_robust = self.pending_u_nominal, self.pending_u_robust
        new.pending_u_ff, new.pending_saturated = self.pending_u_ff, self.pending_saturated
        new.set_last(self.u, self.u_nominal, self.u_robust, self.u_ff, self.saturated)
        return new

    def states(self) -> tuple[float, ...]:
        """``z_1..z_n``."""
        if self.order == 4:
            return (self.z0, self.z1, self.z2, self.z3)
        return (self.z0, self.z1)

    def set_states(self, z: tuple[float, ...]) -> None:
        z0: float = z[0]
        z1: float = z[1]
        self.z0, self.z1 = z0, z1
        if self.order == 4:
            z2: float = z[2]
            z3: float = z[3]
            self.z2, self.z3 = z2, z3

    def set_last(
        self, u: float, u_nominal: float, u_robust: float, u_ff: float, saturated: bool
    ) -> None:
        self.u, self.u_nominal, self.u_robust, self.u_ff = u, u_nominal, u_robust, u_ff
        self.saturated = saturated

    def command(
        self, e1: float, e2: float, e3: float, e4: float, u_ff: float, u_min: float, u_max: float
    ) -> float:
        """``u`` within ``[u_min, u_max]``, nothing advanced (``e3``, ``e4`` unused at
        order 2); ValueError for a non-finite command, which would pass every limit."""
        if self.order == 4:
            u_nominal = -(self.k1 * e1 + self.k2 * e2 + self.k3 * e3 + self.k4 * e4)
            z_n = self.z3
        else:
            u_nominal = -(self.k1 * e1 + self.k2 * e2)
            z_n = self.z1
        u_robust = self.out_gain * (z_n - e1) if self.compensate else 0.0
        command = u_nominal + u_robust + u_ff
        if command - command != 0.0:  # NaN or inf: x - x is NaN for both
            errors = (e1, e2, e3, e4) if self.order == 4 else (e1, e2)
            raise ValueError(
                f"channel {self.name}: refusing a non-finite input "
                f"(e = {errors}, u_ff = {u_ff}, u = {command})"
            )
        saturated = True
        if command > u_max:
            u = u_max
        elif command < u_min:
            u = u_min
        else:
            u, saturated = command, False
        self.pending_e1, self.pending_u = e1, u
        self.pending_u_nominal, self.pending_u_robust = u_nominal, u_robust
        self.pending_u_ff, self.pending_saturated = u_ff, saturated
        return u

    def apply(self, u: float) -> None:
        """The compensator advances on the applied ``u`` (what the output stage left of
        :meth:`command`'s, which then counts as saturated) minus the feed-forward: the
        input Eq. 3 sees."""
        if not self.frozen:
            e1 = self.pending_e1
            w = u - self.pending_u_ff
            z0, z1 = self.z0, self.z1
            if self.order == 4:
                z2, z3 = self.z2, self.z3
                self.z0 = self.a00 * z0 + self.be0 * e1 + self.bu0 * w
                self.z1 = self.a10 * z0 + self.a11 * z1 + self.be1 * e1 + self.bu1 * w
                self.z2 = (
                    self.a20 * z0 + self.a21 * z1 + self.a22 * z2 + self.be2 * e1 + self.bu2 * w
                )
                self.z3 = (
                    self.a30 * z0
                    + self.a31 * z1
                    + self.a32 * z2
                    + self.a33 * z3
                    + self.be3 * e1
                    + self.bu3 * w
                )
            else:
                self.z0 = self.a00 * z0 + self.a01 * z1 + self.be0 * e1 + self.bu0 * w
                self.z1 = self.a10 * z0 + self.a11 * z1 + self.be1 * e1 + self.bu1 * w
        self.u = u
        self.u_nominal = self.pending_u_nominal
        self.u_robust = self.pending_u_robust
        self.u_ff = self.pending_u_ff
        self.saturated = self.pending_saturated or u != self.pending_u


class RateTick:
    """:meth:`DecoupledController.update` at rate level, over the controller's own channel
    cores (the module docstring). Every number is the controller's, passed in once."""

    def __init__(
        self,
        x: ChannelCore,
        y: ChannelCore,
        yaw: ChannelCore,
        z: ChannelCore,
        models: tuple[float, ...],
        limits: tuple[float, ...],
        feedforward: bool,
        tilt_compensation: bool,
    ) -> None:
        """``models``: x's ``a0..a3, b1, b2``, y's the same, yaw's ``a0, a1, b``, z's
        ``a0, a1, b`` (18 values). ``limits``: the tilt limit (rad), ``tilt_rate_gain``,
        the roll/pitch and yaw rate limits (rad/s), hover thrust, thrust min and max, the
        tilt factor's floor, and the vertical-speed bounds' gain, climb and descent terms
        (11 values, as :class:`DecoupledController` derives them)."""
        self.x, self.y, self.yaw, self.z = x, y, yaw, z
        self.models = models
        self.limits = limits
        m = models
        self.xa0: float = m[0]
        self.xa1: float = m[1]
        self.xa2: float = m[2]
        self.xa3: float = m[3]
        self.xb1: float = m[4]
        self.xb2: float = m[5]
        self.ya0: float = m[6]
        self.ya1: float = m[7]
        self.ya2: float = m[8]
        self.ya3: float = m[9]
        self.yb1: float = m[10]
        self.yb2: float = m[11]
        self.psi_a0: float = m[12]
        self.psi_a1: float = m[13]
        self.psi_b: float = m[14]
        self.za0: float = m[15]
        self.za1: float = m[16]
        self.zb: float = m[17]
        lim = limits
        self.tilt: float = lim[0]
        self.tilt_gain: float = lim[1]
        self.rp_rate: float = lim[2]
        self.yaw_rate: float = lim[3]
        self.hover: float = lim[4]
        self.thrust_min: float = lim[5]
        self.thrust_max: float = lim[6]
        self.cos_tilt_floor: float = lim[7]
        self.speed_gain_u: float = lim[8]
        self.climb_bound: float = lim[9]
        self.descent_bound: float = lim[10]
        self.feedforward = feedforward
        self.tilt_compensation = tilt_compensation
        self.ex1 = self.ex2 = self.ex3 = self.ex4 = 0.0
        self.ey1 = self.ey2 = self.ey3 = self.ey4 = 0.0
        self.epsi1 = self.epsi2 = self.ez1 = self.ez2 = 0.0

    def __deepcopy__(self, memo: dict[int, Any]) -> RateTick:
        """A copy over the copies of its cores (those of the copied controller's channels)."""
        new = RateTick(
            deepcopy(self.x, memo), deepcopy(self.y, memo), deepcopy(self.yaw, memo),
            deepcopy(self.z, memo), self.models, self.limits, self.feedforward,
            self.tilt_compensation,
        )  # fmt: skip
        new.ex1, new.ex2, new.ex3, new.ex4 = self.ex1, self.ex2, self.ex3, self.ex4
        new.ey1, new.ey2, new.ey3, new.ey4 = self.ey1, self.ey2, self.ey3, self.ey4
        new.epsi1, new.epsi2, new.ez1, new.ez2 = self.epsi1, self.epsi2, self.ez1, self.ez2
        return new

    def errors(self) -> tuple[tuple[float, ...], ...]:
        """The last tick's error states, x, y, yaw, z."""
        return (
            (self.ex1, self.ex2, self.ex3, self.ex4),
            (self.ey1, self.ey2, self.ey3, self.ey4),
            (self.epsi1, self.epsi2),
            (self.ez1, self.ez2),
        )

    def _angle_rate_bounds(self, angle: float) -> tuple[float, float]:
        limit, gain, rate = self.tilt, self.tilt_gain, self.rp_rate
        upper = gain * (limit - angle)
        lower = gain * (-limit - angle)
        upper = rate if upper > rate else (-rate if upper < -rate else upper)
        lower = -rate if lower < -rate else (rate if lower > rate else lower)
        return lower, upper

    def update(self, state: Any, reference: Any, shift: float) -> tuple[float, ...]:
        """``(p, q, r, thrust, shift)`` for a :class:`~mavdq.control.types.VehicleState`
        and a :class:`~mavdq.control.types.Reference`; ``shift`` is the vertical-speed
        bounds' ``u_R`` (``DecoupledController._height_bounds``), in and out.

        Raises ValueError for a non-finite state, reference or command, possibly after
        a channel's :meth:`ChannelCore.command` but before any compensator advanced, and
        TypeError for a value that is not a Python float (:func:`_vec3`): the controller's
        own update then computes that tick, or refuses it with its own message."""
        px, py, pz = _vec3(state.position_ned)
        vx, vy, vz = _vec3(state.velocity_ned)
        roll, pitch, yaw = _vec3(state.euler)
        p_in, q_in, r_in = _vec3(state.body_rates)
        r0x, r0y, r0z = _vec3(reference.position)
        r1x, r1y, r1z = _vec3(reference.velocity)
        r2x, r2y, r2z = _vec3(reference.acceleration)
        r3x, r3y, r3z = _vec3(reference.jerk)
        r4x, r4y, r4z = _vec3(reference.snap)
        ref_yaw = _float(reference.yaw)
        ref_yaw_rate = _float(reference.yaw_rate)
        ref_yaw_accel = _float(reference.yaw_accel)

        # euler_rates(body_rates, roll, pitch)
        sr, cr = sin(roll), cos(roll)
        q_sr_r_cr = q_in * sr + r_in * cr
        roll_dot = p_in + q_sr_r_cr * tan(pitch)
        pitch_dot = q_in * cr - r_in * sr
        yaw_dot = q_sr_r_cr / cos(pitch)
        c, s = cos(yaw), sin(yaw)
        # the heading frame: forward = c·north + s·east, right = -s·north + c·east
        f0, f1, f2 = c * r0x + s * r0y, c * r1x + s * r1y, c * r2x + s * r2y
        f3, f4 = c * r3x + s * r3y, c * r4x + s * r4y
        g0, g1, g2 = c * r0y - s * r0x, c * r1y - s * r1x, c * r2y - s * r2x
        g3, g4 = c * r3y - s * r3x, c * r4y - s * r4x
        # angle_channel_errors, x: the longitudinal angle is -θ
        a0, a1, a2, a3, b1 = self.xa0, self.xa1, self.xa2, self.xa3, self.xb1
        rho = (a0 * f0 + a1 * f1 - f2) / b1
        rho_dot = (a0 * f1 + a1 * f2 - f3) / b1
        rho_ddot = (a0 * f2 + a1 * f3 - f4) / b1
        ex1 = (c * px + s * py) - f0
        ex2 = (c * vx + s * vy) - f1
        ex3 = -pitch + rho
        ex4 = -pitch_dot + rho_dot
        ff_x = -(rho_ddot - a2 * rho - a3 * rho_dot) / self.xb2
        # y: the lateral angle is φ
        a0, a1, a2, a3, b1 = self.ya0, self.ya1, self.ya2, self.ya3, self.yb1
        rho = (a0 * g0 + a1 * g1 - g2) / b1
        rho_dot = (a0 * g1 + a1 * g2 - g3) / b1
        rho_ddot = (a0 * g2 + a1 * g3 - g4) / b1
        ey1 = (c * py - s * px) - g0
        ey2 = (c * vy - s * vx) - g1
        ey3 = roll + rho
        ey4 = roll_dot + rho_dot
        ff_y = -(rho_ddot - a2 * rho - a3 * rho_dot) / self.yb2
        # second_order_errors, yaw: the reference nearest the current yaw
        yaw_r = yaw - ((yaw - ref_yaw + pi) % TWO_PI - pi)
        epsi1 = yaw - yaw_r
        epsi2 = yaw_dot - ref_yaw_rate
        ff_yaw = -(self.psi_a0 * yaw_r + self.psi_a1 * ref_yaw_rate - ref_yaw_accel) / self.psi_b
        # height: ξ_z = -z_NED
        up0, up1, up2 = -r0z, -r1z, -r2z
        ez1 = -pz - up0
        ez2 = -vz - up1
        ff_z = -(self.za0 * up0 + self.za1 * up1 - up2) / self.zb
        total = 0.0 + ex1 + ex2 + ex3 + ex4 + ey1 + ey2 + ey3 + ey4 + epsi1 + epsi2
        total = total + ez1 + ez2 + ff_x + ff_y + ff_yaw + ff_z + r3z + r4z
        if not isfinite(total):
            raise ValueError("non-finite error state")
        self.ex1, self.ex2, self.ex3, self.ex4 = ex1, ex2, ex3, ex4
        self.ey1, self.ey2, self.ey3, self.ey4 = ey1, ey2, ey3, ey4
        self.epsi1, self.epsi2, self.ez1, self.ez2 = epsi1, epsi2, ez1, ez2
        if not self.feedforward:
            ff_x = ff_y = ff_yaw = ff_z = 0.0

        cp = cos(pitch)
        tilt = cr * cp if self.tilt_compensation else 1.0
        floor = self.cos_tilt_floor
        tilt = floor if floor > tilt else tilt
        climb = -vz
        ch_x, ch_y, ch_yaw, ch_z = self.x, self.y, self.yaw, self.z
        lo_x, hi_x = self._angle_rate_bounds(-pitch)
        u_x = ch_x.command(ex1, ex2, ex3, ex4, ff_x, lo_x, hi_x)
        lo_y, hi_y = self._angle_rate_bounds(roll)
        u_y = ch_y.command(ey1, ey2, ey3, ey4, ff_y, lo_y, hi_y)
        rate = self.rp_rate
        # the tilt cut (tilt_gradient and cut_along): none with one angle zero
        if roll != 0.0 and pitch != 0.0:
            cos_t = cr * cp
            sin_t = sqrt(1.0 - cos_t * cos_t) if -1.0 < cos_t < 1.0 else 0.0
            if not sin_t < 1e-9:
                g_x = cr * sin(-pitch) / sin_t
                g_y = sin(roll) * cp / sin_t
                bound = self.tilt_gain * (self.tilt - acos(cos_t))
                bound = -rate if bound < -rate else bound
                t_dot = g_x * u_x + g_y * u_y
                if t_dot > bound:
                    excess = (t_dot - bound) / (g_x * g_x + g_y * g_y)
                    u_x, u_y = u_x - excess * g_x, u_y - excess * g_y
                    u_x = hi_x if u_x > hi_x else (lo_x if u_x < lo_x else u_x)
                    u_y = hi_y if u_y > hi_y else (lo_y if u_y < lo_y else u_y)
                    if g_x * u_x + g_y * u_y > bound and g_x != 0.0:
                        u_x = (bound - g_y * u_y) / g_x
                        u_x = hi_x if u_x > hi_x else (lo_x if u_x < lo_x else u_x)
                    if g_x * u_x + g_y * u_y > bound and g_y != 0.0:
                        u_y = (bound - g_x * u_x) / g_y
                        u_y = hi_y if u_y > hi_y else (lo_y if u_y < lo_y else u_y)
        yr = self.yaw_rate
        u_yaw = ch_yaw.command(epsi1, epsi2, 0.0, 0.0, ff_yaw, -yr, yr)
        # _height_bounds: the vertical-speed bounds ride on the last unsaturated u_R
        hover, t_min, t_max = self.hover, self.thrust_min, self.thrust_max
        lower, upper = t_min * tilt - hover, t_max * tilt - hover
        if not ch_z.saturated:
            shift = ch_z.u_robust
        hi = self.climb_bound - self.speed_gain_u * climb + shift
        lo = self.descent_bound - self.speed_gain_u * climb + shift
        hi = upper if hi > upper else (lower if hi < lower else hi)
        lo = lower if lo < lower else (upper if lo > upper else lo)
        u_z = ch_z.command(ez1, ez2, 0.0, 0.0, ff_z, lo, hi)
        ch_z.apply(u_z)
        # body_rates_from_euler((u_y, -u_x, u_yaw), roll, pitch)
        pitch_cmd = -u_x
        sp = sin(pitch)
        p = u_y - u_yaw * sp
        q = pitch_cmd * cr + u_yaw * sr * cp
        r = -pitch_cmd * sr + u_yaw * cr * cp
        if not (-rate <= p <= rate and -rate <= q <= rate and -yr <= r <= yr):
            # clamped, and each channel told the input the clamp left it (euler_rates)
            p = rate if p > rate else (-rate if p < -rate else p)
            q = rate if q > rate else (-rate if q < -rate else q)
            r = yr if r > yr else (-yr if r < -yr else r)
            q_sr_r_cr = q * sr + r * cr
            u_y = p + q_sr_r_cr * tan(pitch)
            u_x = -(q * cr - r * sr)
            u_yaw = q_sr_r_cr / cos(pitch)
        ch_x.apply(u_x)
        ch_y.apply(u_y)
        ch_yaw.apply(u_yaw)
        thrust = (hover + u_z) / tilt
        thrust = t_max if thrust > t_max else (t_min if thrust < t_min else thrust)
        return (p, q, r, thrust, shift)
