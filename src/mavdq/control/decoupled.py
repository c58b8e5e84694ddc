"""The paper's decoupled controller: four channels, each reading only its own signals.

One tick, in the order a reader should follow it:

1. state and reference into the heading frame (:mod:`mavdq.control.frames`);
2. each channel's error state (Section 2, :mod:`mavdq.model.error_state`);
3. each channel's ``u = u_N + u_R (+ u_ff)`` within its limits (:mod:`.channel`);
4. channel inputs back to the vehicle's setpoint: FRD body rates + normalised
   thrust at rate level (DESIGN §2), body torques + lift at torque level.

No channel reads another channel's state: the only shared quantities are the
attitude used by the frame mapping and the output conversion.
"""

from __future__ import annotations

from math import acos, cos, isfinite, pi, radians, sin, sqrt

from mavdq.config.schema import ControllerConfig, RateControllerConfig
from mavdq.control.base import ControllerStatus
from mavdq.control.channel import ChannelController
from mavdq.control.frames import (
    body_rates_from_euler,
    euler_rates,
    height_from_ned,
    lateral_angle,
    longitudinal_angle,
    pitch_command,
    roll_command,
    tilt_factor,
)
from mavdq.control.rate_kernel_select import RateTick
from mavdq.control.types import RateSetpoint, Reference, Setpoint, TorqueSetpoint, VehicleState
from mavdq.model.channel_model import CHANNELS, GRAVITY, ChannelName, channel_models
from mavdq.model.error_state import angle_channel_errors, second_order_errors

_TWO_PI = 2.0 * pi
_INLINED = (
    "update",
    "_errors_and_feedforward",
    "_unchecked_errors_and_feedforward",
    "_update_rate",
    "_height_bounds",
    "_angle_rate_bounds",
    "_tilt_limited",
)
"""the methods :class:`~mavdq.control.rate_kernel.RateTick` inlines"""


def wrap_angle(angle: float) -> float:
    """Angle in ``[-π, π)``: a yaw error never goes the long way round."""
    return (angle + pi) % _TWO_PI - pi


def tilt_gradient(roll: float, pitch: float) -> tuple[float, float, float] | None:
    """The tilt ``T`` (``cos T = cos φ cos θ``) and its gradient ``(∂T/∂θ_ch, ∂T/∂φ)``;
    None when level or upside down, where it has no direction, and when one angle is zero,
    where the tilt is the other angle and the channels' own bounds are the rule, exactly
    (``acos(cos θ)`` is not ``|θ|`` to the last bit: a cut along the gradient would move a
    channel held at its bound by an ulp)."""
    if roll == 0.0 or pitch == 0.0:
        return None
    cos_r, cos_p = cos(roll), cos(pitch)
    cos_t = cos_r * cos_p
    sin_t = sqrt(1.0 - cos_t * cos_t) if -1.0 < cos_t < 1.0 else 0.0
    if sin_t < 1e-9:
        return None
    g_x = cos_r * sin(longitudinal_angle(pitch)) / sin_t
    g_y = sin(roll) * cos_p / sin_t
    return acos(cos_t), g_x, g_y


def cut_along(
    u_x: float, u_y: float, g_x: float, g_y: float, bound: float, box: tuple[float, ...]
) -> tuple[float, float]:
    """``(u_x, u_y)`` with ``g·u ≤ bound``: the excess taken off along ``g``, the least
    change (a turn of the tilt's direction at the limit stays free), then held inside
    ``box`` (lo_x, hi_x, lo_y, hi_y), which wins; a channel held at its own bound leaves
    the rest of the cut to the other one. Unchanged when ``g·u`` is within the bound."""
    t_dot = g_x * u_x + g_y * u_y
    if t_dot <= bound:
        return u_x, u_y
    excess = (t_dot - bound) / (g_x * g_x + g_y * g_y)
    lo_x, hi_x, lo_y, hi_y = box
    u_x, u_y = u_x - excess * g_x, u_y - excess * g_y
    u_x = hi_x if u_x > hi_x else (lo_x if u_x < lo_x else u_x)
    u_y = hi_y if u_y > hi_y else (lo_y if u_y < lo_y else u_y)
    if g_x * u_x + g_y * u_y > bound and g_x != 0.0:
        u_x = (bound - g_y * u_y) / g_x
        u_x = hi_x if u_x > hi_x else (lo_x if u_x < lo_x else u_x)
    if g_x * u_x + g_y * u_y > bound and g_y != 0.0:
        u_y = (bound - g_x * u_x) / g_y
        u_y = hi_y if u_y > hi_y else (lo_y if u_y < lo_y else u_y)
    return u_x, u_y


class DecoupledController:
    """Decoupled robust controller (Eqs. 5-10) at the config's input level and loop rate.

    ``tilt_compensation`` belongs to the autopilot profile (DESIGN §7): PX4
    wants the controller to divide thrust by ``cos φ cos θ``; ArduPilot with
    ``GUID_OPTIONS`` bit 3 boosts it itself.
    """

    log_columns: tuple[str, ...] = ()
    holds_on_ground = True

    def __init__(
        self,
        config: ControllerConfig,
        *,
        tilt_compensation: bool = True,
        compensate: bool = True,
        name: str = "paper",
    ) -> None:
        self.name = name
        self.config = config
        self.input_level = config.input
        self.dt = 1.0 / config.loop_rate_hz
        self.tilt_compensation = tilt_compensation
        """fixed at construction (the rate tick holds it)"""
        self.models = channel_models(config)
        self.channels: dict[ChannelName, ChannelController] = {
            ch: ChannelController(
                self.models[ch],
                getattr(config.channels, ch).K,
                getattr(config.channels, ch).f,
                self.dt,
                compensate=compensate,
            )
            for ch in CHANNELS
        }
        self._channel_order = tuple(self.channels[ch] for ch in CHANNELS)
        self._feedforward = config.reference_feedforward
        self._errors: dict[ChannelName, tuple[float, ...]] | None = {ch: () for ch in CHANNELS}
        """the last tick's error states; None: the rate tick's (:meth:`status`)"""
        limits = config.limits
        self._cos_tilt_floor = cos(radians(limits.tilt_deg)) ** 2
        # Vertical-speed limits as bounds on u_z − u_R (ξ_z'' = b_z (u_z + Δ), u_R ≈ −Δ):
        # gain·(climb_max − climb)/b_z above, gain·(−descent_max − climb)/b_z below.
        b_z = self.models["z"].b[0]
        self._speed_gain_u = limits.vertical_speed_gain / b_z
        self._climb_bound = self._speed_gain_u * limits.climb_speed_max_m_s
        self._descent_bound = -self._speed_gain_u * limits.descent_speed_max_m_s
        self._height_shift = 0.0
        if isinstance(config, RateControllerConfig):
            rate_limits = config.limits
            self._tilt = radians(rate_limits.tilt_deg)
            self._tilt_gain = rate_limits.tilt_rate_gain
            self._rp_rate = radians(rate_limits.roll_pitch_rate_dps)
            self._yaw_rate = radians(rate_limits.yaw_rate_dps)
            self._hover = config.channels.z.model.hover_thrust
            self._thrust_min = rate_limits.thrust_min
            self._thrust_max = rate_limits.thrust_max
            self._tick = self._rate_tick()
        else:
            torque_limits = config.limits
            self._tilt = radians(torque_limits.tilt_deg)
            self._tilt_gain = torque_limits.tilt_rate_gain
            self._tilt_accel = torque_limits.tilt_accel_gain
            self._accel = torque_limits.angular_accel_max
            out = config.torque_output
            self._mass = out.mass_kg
            self._inertia = tuple(out.inertia_kg_m2)
            self._tick = None

    def _rate_tick(self) -> RateTick | None:
        """The rate-level tick as one compiled piece (:mod:`mavdq.control.rate_kernel`),
        over these channels' own cores; None for a subclass that overrides a method the
        tick inlines (its update is then the methods)."""
        cls = type(self)
        if any(getattr(cls, name) is not getattr(DecoupledController, name) for name in _INLINED):
            return None
        ch = self.channels
        return RateTick(
            ch["x"].core,
            ch["y"].core,
            ch["yaw"].core,
            ch["z"].core,
            tuple(v for name in CHANNELS for v in (*self.models[name].a, *self.models[name].b)),
            (
                self._tilt,
                self._tilt_gain,
                self._rp_rate,
                self._yaw_rate,
                self._hover,
                self._thrust_min,
                self._thrust_max,
                self._cos_tilt_floor,
                self._speed_gain_u,
                self._climb_bound,
                self._descent_bound,
            ),
            bool(self._feedforward),
            bool(self.tilt_compensation),
        )

    # ------------------------------------------------------------------ state

    def reset(self, state: VehicleState, reference: Reference) -> None:
        """Start every compensator at steady state for the current ``e_1`` and ``u = 0``."""
        errors = self._error_states(state, reference)
        for ch in CHANNELS:
            self.channels[ch].reset(e1=errors[ch][0], u=0.0)
        self._errors = errors

    def resume(self, state: VehicleState, reference: Reference) -> None:
        """As :meth:`reset`, each compensator at the steady state that keeps the ``u_R`` it
        had reached: started at ``u = 0`` in the air it would drop the disturbance it had
        learned (a 20 % heavy vehicle's thrust, a CG offset's torque) and the vehicle with
        it, until it learned it again."""
        errors = self._error_states(state, reference)
        for ch in CHANNELS:
            self.channels[ch].resume(e1=errors[ch][0])
        self._errors = errors

    def set_frozen(self, frozen: bool) -> None:
        """Hold every compensator state (stale telemetry: integrating it would wind up)."""
        for channel in self.channels.values():
            channel.frozen = frozen

    def status(self) -> ControllerStatus:
        errors = self._errors
        if errors is None:  # the last tick was the rate tick's: its errors are there
            assert self._tick is not None
            errors = dict(zip(CHANNELS, self._tick.errors(), strict=True))
        return ControllerStatus(
            errors=dict(errors),
            channels={ch: self.channels[ch].status for ch in CHANNELS},
        )

    def idle_setpoint(self) -> Setpoint:
        if self.input_level == "rate":
            return RateSetpoint((0.0, 0.0, 0.0), 0.0)
        return TorqueSetpoint((0.0, 0.0, 0.0), 0.0)

    def level_setpoint(self, roll: float, pitch: float) -> Setpoint:
        """Rate level: ``-tilt_rate_gain`` times the tilt, within the rate limit; torque
        level: no torque. The thrust is what hovers at that tilt by the height channel's
        own account: the model's hover thrust (the weight at torque level) plus what its
        compensator had learned, its last unsaturated ``u_R`` (:attr:`height_limit_shift`),
        divided by the tilt as a tick divides it, within the thrust range. The model's
        hover thrust alone took a 20 % heavy vehicle from 2.0 m down to 1.28 m through
        0.9 s of stale telemetry and the recovery after it. A non-finite angle counts as
        level: NaN passes every clamp (a roll rate at the limit)."""
        if not (isfinite(roll) and isfinite(pitch)):
            roll = pitch = 0.0
        tilt = tilt_factor(roll, pitch) if self.tilt_compensation else 1.0
        tilt = max(tilt, self._cos_tilt_floor)
        shift = self._height_shift
        if self.input_level == "rate":
            limit, gain = self._rp_rate, self._tilt_gain
            p = max(-limit, min(limit, -gain * roll))
            q = max(-limit, min(limit, -gain * pitch))
            thrust = (self._hover + shift) / tilt
            t_min, t_max = self._thrust_min, self._thrust_max
            return RateSetpoint(
                (p, q, 0.0), t_max if thrust > t_max else (t_min if thrust < t_min else thrust)
            )
        limits = self.config.limits
        lift = self._mass * (GRAVITY + self.models["z"].b[0] * shift) / tilt
        lo, hi = limits.thrust_min_n, limits.thrust_max_n  # type: ignore[union-attr]
        return TorqueSetpoint((0.0, 0.0, 0.0), hi if lift > hi else (lo if lift < lo else lift))

    # ------------------------------------------------------------------ tick

    def _error_states(
        self, state: VehicleState, reference: Reference
    ) -> dict[ChannelName, tuple[float, ...]]:
        return self._errors_and_feedforward(state, reference)[0]

    def _errors_and_feedforward(
        self, state: VehicleState, reference: Reference
    ) -> tuple[dict[ChannelName, tuple[float, ...]], tuple[float, float, float, float]]:
        """Section 2's error states and DESIGN §3's feed-forward; ValueError when an input
        is not finite."""
        try:
            return self._unchecked_errors_and_feedforward(state, reference)
        except ValueError:  # the finiteness check, or sin/cos of an infinite angle
            raise ValueError(
                f"{self.name} controller: refusing a non-finite state or reference "
                f"(state {state}, reference {reference})"
            ) from None

    def _unchecked_errors_and_feedforward(
        self, state: VehicleState, reference: Reference
    ) -> tuple[dict[ChannelName, tuple[float, ...]], tuple[float, float, float, float]]:
        """The errors and feed-forward, from one rotation of the reference derivatives into
        the heading frame."""
        roll, pitch, yaw = state.euler
        roll_dot, pitch_dot, yaw_dot = euler_rates(state.body_rates, roll, pitch)
        c, s = cos(yaw), sin(yaw)
        px, py, pz = state.position_ned
        vx, vy, vz = state.velocity_ned
        r0, r1, r2, r3, r4 = (
            reference.position,
            reference.velocity,
            reference.acceleration,
            reference.jerk,
            reference.snap,
        )
        # Heading frame: forward = c·north + s·east, right = -s·north + c·east.
        fwd = (
            c * r0[0] + s * r0[1],
            c * r1[0] + s * r1[1],
            c * r2[0] + s * r2[1],
            c * r3[0] + s * r3[1],
            c * r4[0] + s * r4[1],
        )
        right = (
            c * r0[1] - s * r0[0],
            c * r1[1] - s * r1[0],
            c * r2[1] - s * r2[0],
            c * r3[1] - s * r3[0],
            c * r4[1] - s * r4[0],
        )
        up = (height_from_ned(r0[2]), height_from_ned(r1[2]), height_from_ned(r2[2]))
        models = self.models
        e_x, ff_x = angle_channel_errors(
            models["x"],
            c * px + s * py,
            c * vx + s * vy,
            longitudinal_angle(pitch),
            longitudinal_angle(pitch_dot),
            fwd,
        )
        e_y, ff_y = angle_channel_errors(
            models["y"],
            c * py - s * px,
            c * vy - s * vx,
            lateral_angle(roll),
            lateral_angle(roll_dot),
            right,
        )
        # The yaw reference is taken as the one nearest the current yaw, so e_ψ1 is the
        # wrapped error and the vehicle never turns the long way round.
        e_yaw, ff_yaw = second_order_errors(
            models["yaw"],
            yaw,
            yaw_dot,
            (yaw - wrap_angle(yaw - reference.yaw), reference.yaw_rate, reference.yaw_accel),
        )
        e_z, ff_z = second_order_errors(models["z"], height_from_ned(pz), height_from_ned(vz), up)
        # Every input but the height's unused jerk and snap reaches some error or
        # feed-forward term (NaN and inf propagate, 0·inf is NaN), so one sum tells, before
        # any compensator moves, that all were finite. Added left to right, as the rate tick
        # adds them (sum() compensates from Python 3.12 on: another verdict near overflow).
        total = 0.0
        for term in (*e_x, *e_y, *e_yaw, *e_z, ff_x, ff_y, ff_yaw, ff_z, r3[2], r4[2]):
            total += term
        if not isfinite(total):
            raise ValueError("non-finite error state")
        errors: dict[ChannelName, tuple[float, ...]] = {"x": e_x, "y": e_y, "yaw": e_yaw, "z": e_z}
        if not self._feedforward:
            return errors, (0.0, 0.0, 0.0, 0.0)
        return errors, (ff_x, ff_y, ff_yaw, ff_z)

    def update(self, state: VehicleState, reference: Reference) -> Setpoint:
        """One control tick: the setpoint to send, at this config's input level.

        Raises ValueError, before any compensator moves, when the state or the reference
        is not finite: a NaN would pass every limit (NaN compares false) and stay in the
        compensators for good. (Each channel refuses a non-finite command as well.)

        At rate level this runs as :class:`~mavdq.control.rate_kernel.RateTick`, the same
        operations compiled; a tick it refuses is refused again here, by the methods it
        inlines, with their message (nothing has advanced).
        """
        tick = self._tick
        if tick is not None:
            try:
                p, q, r, thrust, self._height_shift = tick.update(
                    state, reference, self._height_shift
                )
            except (ValueError, TypeError, OverflowError):
                pass
            else:
                self._errors = None
                return RateSetpoint((p, q, r), thrust)
        roll, pitch, _ = state.euler
        errors, ff = self._errors_and_feedforward(state, reference)
        self._errors = errors
        tilt = tilt_factor(roll, pitch) if self.tilt_compensation else 1.0
        tilt = max(tilt, self._cos_tilt_floor)
        climb = height_from_ned(state.velocity_ned[2])
        if self.input_level == "rate":
            return self._update_rate(errors, ff, roll, pitch, tilt, climb)
        return self._update_torque(errors, ff, state, tilt, climb)

    @property
    def height_limit_shift(self) -> float:
        """What the vertical-speed bounds on ``u_z`` ride on (:meth:`_height_bounds`)."""
        return self._height_shift

    def _height_bounds(self, climb: float, lower: float, upper: float) -> tuple[float, float]:
        """The height channel's input bounds: the thrust range ``[lower, upper]`` narrowed so
        the vertical acceleration is at most ``gain·(climb limit − climb)`` and at least
        ``gain·(−descent limit − climb)``, as PX4's vertical velocity loop limits it.
        Beyond a limit the bound pulls back toward it; the thrust range always wins.

        The acceleration is ``b_z (u_z + Δ)``, so the speed bounds ride on the height
        compensator's estimate of ``−Δ``: its ``u_R`` at the last tick the channel was not
        saturated. Bounds on ``u_z`` alone move the limits by ``b_z Δ / gain`` whenever the
        hover thrust is not the config's (a 20 % heavy vehicle descended at 1.6 m/s for
        1.0), where PX4's velocity loop carries its integrator outside them. A saturated
        tick's ``u_R`` is not taken: it holds what the channel could not apply (a raw
        step's transient, which an e_1-driven compensator reads as a disturbance) and would
        carry the limits off with it; PX4's integrator likewise stops while saturated."""
        robust = self.channels["z"].unsaturated_robust
        if robust is not None:
            self._height_shift = robust
        shift = self._height_shift
        hi = self._climb_bound - self._speed_gain_u * climb + shift
        lo = self._descent_bound - self._speed_gain_u * climb + shift
        hi = upper if hi > upper else (lower if hi < lower else hi)
        lo = lower if lo < lower else (upper if lo > upper else lo)
        return lo, hi

    def _angle_rate_bounds(self, angle: float) -> tuple[float, float]:
        """Rate-command bounds that keep the channel angle inside the tilt limit."""
        limit, gain, rate = self._tilt, self._tilt_gain, self._rp_rate
        upper = gain * (limit - angle)
        lower = gain * (-limit - angle)
        upper = rate if upper > rate else (-rate if upper < -rate else upper)
        lower = -rate if lower < -rate else (rate if lower > rate else lower)
        return lower, upper

    def _tilt_limited(
        self, u_x: float, u_y: float, roll: float, pitch: float, box: tuple[float, ...]
    ) -> tuple[float, float]:
        """The channels' angle rates ``(θ_ch', φ')`` with the vehicle's tilt held inside
        the limit, as the per-channel bounds hold one angle alone.

        The limit is on the tilt ``T`` (``cos T = cos φ cos θ``: PX4's MPC_TILTMAX_AIR,
        ArduPilot's ANGLE_MAX), which per-channel bounds alone let a diagonal pass: 41° at
        a 30° limit. Its rate ``T' = ∇T·(θ_ch', φ')`` is held to
        ``tilt_rate_gain·(limit − T)`` (at least ``−roll_pitch_rate``), the per-channel rule
        along the tilt's own direction (:func:`cut_along`), within each channel's own
        bounds ``box`` (lo_x, hi_x, lo_y, hi_y). With one angle zero this is the
        per-channel bound itself. It binds wherever the tilt's rate passes the bound: near
        the limit, and for a diagonal at both channels' full rate at any tilt (x650:
        √2·120°/s against 5/s·30°), where the tilt rate is held to the bound's 150°/s."""
        gradient = tilt_gradient(roll, pitch)
        if gradient is None:  # no direction to limit along, or the channel bounds are it
            return u_x, u_y
        tilt, g_x, g_y = gradient
        bound = self._tilt_gain * (self._tilt - tilt)
        rate = self._rp_rate
        bound = -rate if bound < -rate else bound
        return cut_along(u_x, u_y, g_x, g_y, bound, box)

    def _tilt_accel_limited(
        self,
        u_x: float,
        u_y: float,
        angles: tuple[float, float],
        rates: tuple[float, float],
        b2: tuple[float, float],
        box: tuple[float, ...],
    ) -> tuple[float, float]:
        """Torque level's :meth:`_tilt_limited`: the channels' inputs ``(u_x, u_y)`` with
        the tilt's acceleration ``∇T·(θ_ch'', φ'')`` (``θ_ch'' = b2x u_x``, ``φ'' = b2y
        u_y``) held to ``tilt_accel_gain·(tilt_rate_gain·(limit − T) − T')``, at least
        ``−angular_accel_max``: :meth:`_angle_accel_bounds`' rule along the tilt's
        direction, which with one angle zero it is. ``angles`` are ``(θ_ch, φ)``,
        ``rates`` their rates, ``box`` the per-channel acceleration bounds (lo_x, hi_x,
        lo_y, hi_y), which win. As at rate level, it binds for a diagonal at both
        channels' full acceleration at any tilt: near level and at rest the tilt keeps
        ``tilt_accel_gain·tilt_rate_gain·limit`` along its direction (paper-table1:
        61 rad/s², 43 per axis on a diagonal, against 60 on one axis). The curvature term
        of ``T''`` (``|ṡ_⊥|²/T`` for a tilt turning its direction) is left out, as the
        per-channel rule leaves out coupling."""
        theta_ch, phi = angles
        gradient = tilt_gradient(phi, -theta_ch)
        if gradient is None:
            return u_x, u_y  # as in :meth:`_tilt_limited`
        tilt, g_x, g_y = gradient
        b2x, b2y = b2
        a_x, a_y = b2x * u_x, b2y * u_y
        bound = self._tilt_accel * (
            self._tilt_gain * (self._tilt - tilt) - (g_x * rates[0] + g_y * rates[1])
        )
        accel = self._accel
        bound = -accel if bound < -accel else bound
        if g_x * a_x + g_y * a_y <= bound:
            return u_x, u_y  # as commanded, not rounded through the accelerations
        cut_x, cut_y = cut_along(a_x, a_y, g_x, g_y, bound, box)
        # A channel the cut left alone keeps its own u, to the bit.
        return (u_x if cut_x == a_x else cut_x / b2x), (u_y if cut_y == a_y else cut_y / b2y)

    def _angle_accel_bounds(self, angle: float, rate: float) -> tuple[float, float]:
        """Angular-acceleration bounds (channel units, rad/s²) that keep the channel angle
        inside the tilt limit at torque level: the rate toward the limit is held to
        ``tilt_rate_gain·(±limit − angle)``, by ``tilt_accel_gain`` times its excess,
        within ``±angular_accel_max``. Beyond the limit and still turning out, both
        bounds pull back. Per channel: :meth:`_tilt_accel_limited` then holds the tilt
        itself."""
        limit, k_angle, k_rate, accel = self._tilt, self._tilt_gain, self._tilt_accel, self._accel
        upper = k_rate * (k_angle * (limit - angle) - rate)
        lower = k_rate * (k_angle * (-limit - angle) - rate)
        upper = accel if upper > accel else (-accel if upper < -accel else upper)
        lower = -accel if lower < -accel else (accel if lower > accel else lower)
        return lower, upper

    def _update_rate(
        self,
        errors: dict[ChannelName, tuple[float, ...]],
        ff: tuple[float, float, float, float],
        roll: float,
        pitch: float,
        tilt: float,
        climb: float,
    ) -> RateSetpoint:
        ch_x, ch_y, ch_yaw, ch_z = self._channel_order
        lo_x, hi_x = self._angle_rate_bounds(longitudinal_angle(pitch))
        u_x = ch_x.command(errors["x"], ff[0], lo_x, hi_x)
        lo_y, hi_y = self._angle_rate_bounds(lateral_angle(roll))
        u_y = ch_y.command(errors["y"], ff[1], lo_y, hi_y)
        u_x, u_y = self._tilt_limited(u_x, u_y, roll, pitch, (lo_x, hi_x, lo_y, hi_y))
        yr = self._yaw_rate
        u_yaw = ch_yaw.command(errors["yaw"], ff[2], -yr, yr)
        hover, t_min, t_max = self._hover, self._thrust_min, self._thrust_max
        lo, hi = self._height_bounds(climb, t_min * tilt - hover, t_max * tilt - hover)
        u_z = ch_z.update(errors["z"], ff[3], lo, hi)
        p, q, r = body_rates_from_euler((roll_command(u_y), pitch_command(u_x), u_yaw), roll, pitch)
        rp = self._rp_rate
        if not (-rp <= p <= rp and -rp <= q <= rp and -yr <= r <= yr):
            # Mixed into body rates, the channels' inputs can pass a body-rate limit (a
            # fast pitch at a bank, a yaw-rate-limited turn while tilted). What is sent is
            # clamped; each channel's compensator is told the input that clamp left it,
            # or it would read the cut as a disturbance and wind up against it.
            p = rp if p > rp else (-rp if p < -rp else p)
            q = rp if q > rp else (-rp if q < -rp else q)
            r = yr if r > yr else (-yr if r < -yr else r)
            roll_dot, pitch_dot, u_yaw = euler_rates((p, q, r), roll, pitch)
            u_x, u_y = longitudinal_angle(pitch_dot), lateral_angle(roll_dot)
        ch_x.apply(u_x)
        ch_y.apply(u_y)
        ch_yaw.apply(u_yaw)
        thrust = (hover + u_z) / tilt
        return RateSetpoint(
            (p, q, r), t_max if thrust > t_max else (t_min if thrust < t_min else thrust)
        )

    def _update_torque(
        self,
        errors: dict[ChannelName, tuple[float, ...]],
        ff: tuple[float, float, float, float],
        state: VehicleState,
        tilt: float,
        climb: float,
    ) -> TorqueSetpoint:
        ch, models = self.channels, self.models
        limits = self.config.limits
        accel = self._accel
        b2x, b2y = models["x"].b[1], models["y"].b[1]
        b_yaw, b_z = models["yaw"].b[0], models["z"].b[0]
        roll, pitch, _ = state.euler
        roll_dot, pitch_dot, _ = euler_rates(state.body_rates, roll, pitch)
        angles = (longitudinal_angle(pitch), lateral_angle(roll))
        rates = (longitudinal_angle(pitch_dot), lateral_angle(roll_dot))
        lo_x, hi_x = self._angle_accel_bounds(angles[0], rates[0])
        u_x = ch["x"].command(errors["x"], ff[0], lo_x / b2x, hi_x / b2x)
        lo_y, hi_y = self._angle_accel_bounds(angles[1], rates[1])
        u_y = ch["y"].command(errors["y"], ff[1], lo_y / b2y, hi_y / b2y)
        u_x, u_y = self._tilt_accel_limited(
            u_x, u_y, angles, rates, (b2x, b2y), (lo_x, hi_x, lo_y, hi_y)
        )
        ch["x"].apply(u_x)
        ch["y"].apply(u_y)
        u_yaw = ch["yaw"].update(errors["yaw"], ff[2], -accel / b_yaw, accel / b_yaw)
        mass = self._mass
        # Lift T gives vertical acceleration T·tilt/m - g = b_z u_z.
        u_min = (limits.thrust_min_n * tilt / mass - GRAVITY) / b_z  # type: ignore[union-attr]
        u_max = (limits.thrust_max_n * tilt / mass - GRAVITY) / b_z  # type: ignore[union-attr]
        lo, hi = self._height_bounds(climb, u_min, u_max)
        u_z = ch["z"].update(errors["z"], ff[3], lo, hi)
        # Eq. 1-2: φ'' = b2y u_y, θ_ch'' = b2x u_x (θ'' = -b2x u_x), ψ'' = b_ψ u_ψ.
        euler_accel = (roll_command(b2y * u_y), pitch_command(b2x * u_x), b_yaw * u_yaw)
        body_accel = body_rates_from_euler(euler_accel, roll, pitch)
        ixx, iyy, izz = self._inertia
        return TorqueSetpoint(
            torque_frd=(ixx * body_accel[0], iyy * body_accel[1], izz * body_accel[2]),
            thrust_n=mass * (GRAVITY + b_z * u_z) / tilt,
        )
