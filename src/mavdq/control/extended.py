"""``extended``: the paper's decoupled channels plus a robust compensator on the
translational sub-chain, which rejects disturbances at the acceleration level.

Why (DESIGN §3): a constant horizontal force ``d`` (wind, a trim or attitude-estimate
bias ``δ``, a CG offset) enters the x channel as ``ξ'' = a0 ξ + a1 ξ' + b1 (θ + Δθ)``
with ``Δθ = d/b1``. Seen from the channel input (the rate command) that disturbance is
``(p² − a3 p − a2) Δθ / b2``, which is zero for a constant ``Δθ``: the paper's
compensator ``u_R = −F(p) Δ(p)`` never sees it, and the nominal feedback holds
``e_x1 = k3·d/(k1·b1)``.

What: a second compensator of Eq. 8's form on the sub-chain ``G_t(p) = 1/(p² − a1 p −
a0)`` from horizontal acceleration to position, per **NED** axis::

    Δ_a = G_t⁻¹(p) ξ − a          (a = the applied acceleration, R(ψ)·(b1x θ_ch, b1y φ))
    a_R = −F_o(p) Δ_a,            F_o(p) = f_o² / (p + f_o)²

realised from ``ξ`` and ``a`` alone as :mod:`.compensator` realises Eq. 10 (order 2,
``b = 1``; discretised with a first-order hold, see :class:`TranslationalCompensator`),
driven by the *physical* position and the *applied* attitude,
never by error states, so a reference move is not taken for a disturbance. ``a_R`` is
rotated into the heading frame and becomes a shift of each channel's attitude
reference: ``e_x3 ← e_x3 − θ_R``, ``e_x4 ← e_x4 − θ_R'`` with ``θ_R = a_R,fwd / b1x``
(and ``φ_R = a_R,right / b1y`` for y). In steady state ``a_R = −d``, so the channel holds
``θ = −Δθ`` at ``e_x1 = 0``.

Why NED, not the heading frame: wind is constant in NED. Held in the heading frame, a
compensator's state would be a bias in the wrong direction after a yaw turn, and the
frame's own rotation would look like motion; here a turn rotates only the output.

The paper's controller is untouched: ``paper`` and ``nominal`` are
:class:`~mavdq.control.decoupled.DecoupledController` as they were, and this one is
that controller with the shift added (no channel reads another's state; the shift
reads the position and attitude the frame mapping already shares).
"""

from __future__ import annotations

from math import cos, sin

import numpy as np

from mavdq.config.schema import ControllerConfig, ExtendedSettings
from mavdq.control.base import ControllerStatus
from mavdq.control.channel import compensator_step
from mavdq.control.compensator import compensator_realisation
from mavdq.control.decoupled import DecoupledController
from mavdq.control.discretise import foh
from mavdq.control.frames import euler_rates, lateral_angle, longitudinal_angle
from mavdq.control.types import Reference, Setpoint, VehicleState
from mavdq.errors import UserError
from mavdq.model.channel_model import ChannelModel, ChannelName


def translational_model(config: ControllerConfig) -> ChannelModel:
    """``G_t(p) = 1/(p² − a1 p − a0)`` from acceleration to position: the x and y
    channels' ``a0, a1``, which must agree (NED axes mix them under any yaw)."""
    x, y = config.channels.x.model, config.channels.y.model
    if (x.a0, x.a1) != (y.a0, y.a1):
        raise UserError(
            f"config {config.name}: controller extended needs channels.x.model and "
            f"channels.y.model to share a0 and a1 (got {x.a0}, {x.a1} and {y.a0}, {y.a1}): "
            "its compensator works in NED, where yaw mixes the two"
        )
    # (named after the x channel, whose first two rows it is; y's are the same)
    return ChannelModel("x", (x.a0, x.a1), (1.0,))


class TranslationalCompensator:
    """The outer compensator, one per NED horizontal axis, discretised at ``dt`` with a
    first-order hold.

    Its inputs are the position itself, which moves at the vehicle's speed: held
    constant over a sample (zero-order hold, as the channels' compensators are), the
    direct feed-through ``−f_o² ξ`` of the current sample would meet states half a
    sample behind and read a speed ``v`` as a disturbance ``f_o²·v·dt/2``. With the
    first-order hold the realisation is exact for inputs linear between samples:
    ``z_{k+1} = Φ z_k + (Γ1 − Γ2) w_k + Γ2 w_{k+1}``, run as ``x = z − Γ2 w``.
    """

    def __init__(self, model: ChannelModel, f_o: float, dt: float) -> None:
        real = compensator_realisation(model, f_o)
        phi, gamma1, gamma2 = foh(real.A, real.B, dt)
        self._A = tuple(tuple(float(v) for v in row) for row in real.A)
        self._B = tuple(tuple(float(v) for v in row) for row in real.B)
        self._phi = phi
        self._gamma2 = gamma2
        self._advance = compensator_step(phi, phi @ gamma2 + gamma1 - gamma2)
        self._gain = float(real.C[0, -1])  # a_R = g (z_2 − ξ), g = f_o²
        self._x: list[tuple[float, ...]] = [(0.0, 0.0), (0.0, 0.0)]
        """``x = z − Γ2 w`` per NED axis"""
        self._a0 = model.a[0]
        self.frozen = False

    def _z(self, axis: int, position: float, accel: float) -> tuple[float, float]:
        """The realisation's own states ``z = x + Γ2 w`` at this sample."""
        (g00, g01), (g10, g11) = self._gamma2
        x0, x1 = self._x[axis]
        return (x0 + g00 * position + g01 * accel, x1 + g10 * position + g11 * accel)

    def reset(self, position: tuple[float, float], accel: tuple[float, float]) -> None:
        """Steady state for constant ``ξ`` and ``a``: ``a_R = a − G_t⁻¹(0) ξ``, zero for a
        vehicle at rest (``a = 0``) without position stiffness (``a0 = 0``)."""
        A = np.array(self._A)
        B = np.array(self._B)
        for axis in (0, 1):
            w = np.array([position[axis], accel[axis]])
            z = np.linalg.solve(-A, B @ w)  # z' = A z + B w = 0
            x = z - self._gamma2 @ w
            self._x[axis] = (float(x[0]), float(x[1]))

    def resume(self, position: tuple[float, float], a_r: tuple[float, float]) -> None:
        """Steady state at ``position`` that keeps ``a_R``: the applied acceleration
        ``a = a_R + G_t⁻¹(0) ξ = a_R − a0 ξ`` (:meth:`reset`)."""
        a0 = self._a0
        self.reset(position, (a_r[0] - a0 * position[0], a_r[1] - a0 * position[1]))

    def output(
        self, position: tuple[float, float], velocity: tuple[float, float],
        accel: tuple[float, float],
    ) -> tuple[tuple[float, float], tuple[float, float]]:  # fmt: skip
        """``(a_R, a_R')`` per NED axis from the held states and this tick's signals."""
        g, (a0, a1), (b0, b1) = self._gain, self._A[1], self._B[1]
        out, rate = [0.0, 0.0], [0.0, 0.0]
        for axis in (0, 1):
            z0, z1 = self._z(axis, position[axis], accel[axis])
            out[axis] = g * (z1 - position[axis])
            # z_2' = A[1]·z + B[1]·[ξ, a]: the realisation's second state, continuous time
            z1_dot = a0 * z0 + a1 * z1 + b0 * position[axis] + b1 * accel[axis]
            rate[axis] = g * (z1_dot - velocity[axis])
        return (out[0], out[1]), (rate[0], rate[1])

    def advance(self, position: tuple[float, float], accel: tuple[float, float]) -> None:
        if self.frozen:
            return
        for axis in (0, 1):
            self._x[axis] = self._advance(self._x[axis], position[axis], accel[axis])

    @property
    def states(self) -> tuple[float, float, float, float]:
        (xn0, xn1), (xe0, xe1) = self._x
        return (xn0, xn1, xe0, xe1)


class ExtendedController(DecoupledController):
    """:class:`DecoupledController` with the translational compensator's attitude shift."""

    log_columns: tuple[str, ...] = ("aR_n", "aR_e", "theta_R", "phi_R")
    """``a_R`` (m/s², NED) and the attitude-reference shifts it gives (rad, channel angles)"""

    def __init__(
        self, config: ControllerConfig, *, tilt_compensation: bool = True, name: str = "extended"
    ) -> None:
        settings: ExtendedSettings | None = config.extended
        if settings is None:
            raise UserError(
                f"config {config.name}: controller extended needs an `extended:` section "
                "(f_o, the translational compensator's bandwidth; see configs/x650.yaml)"
            )
        super().__init__(config, tilt_compensation=tilt_compensation, name=name)
        self.settings = settings
        self.outer = TranslationalCompensator(translational_model(config), settings.f_o, self.dt)
        self._b1x = self.models["x"].b[0]
        self._b1y = self.models["y"].b[0]
        self._shift = (0.0, 0.0, 0.0, 0.0)
        """(θ_R, θ_R', φ_R, φ_R') of this tick"""
        self._a_r = (0.0, 0.0)

    # ------------------------------------------------------------------ signals

    def _applied_accel(self, state: VehicleState) -> tuple[float, float]:
        """``a = R(ψ)·(b1x θ_ch, b1y φ)``: the horizontal acceleration the measured attitude
        gives in the channels' own model, NED."""
        roll, pitch, yaw = state.euler
        fwd = self._b1x * longitudinal_angle(pitch)
        right = self._b1y * lateral_angle(roll)
        c, s = cos(yaw), sin(yaw)
        return (c * fwd - s * right, s * fwd + c * right)

    @staticmethod
    def _horizontal(state: VehicleState) -> tuple[tuple[float, float], tuple[float, float]]:
        (n, e, _), (vn, ve, _) = state.position_ned, state.velocity_ned
        return (n, e), (vn, ve)

    # ------------------------------------------------------------------ state

    def reset(self, state: VehicleState, reference: Reference) -> None:
        """Start at ``a_R = 0``: the steady state for the current position and *no* applied
        acceleration. Taken from the measured attitude, a vehicle started on a slope would
        lift off holding the ground's tilt as a disturbance estimate (0.3 m of drift on a
        5° slope). In the air again, :meth:`resume` keeps the wind it had learned."""
        position, _ = self._horizontal(state)
        self._shift = (0.0, 0.0, 0.0, 0.0)
        self._a_r = (0.0, 0.0)
        super().reset(state, reference)  # first: a non-finite state is refused, not kept
        self.outer.reset(position, (0.0, 0.0))

    def resume(self, state: VehicleState, reference: Reference) -> None:
        """As :meth:`reset`, keeping ``a_R``: in the air the wind it had learned still blows
        (at ``a_R = 0`` the vehicle would be blown off by it until learned again)."""
        position, _ = self._horizontal(state)
        super().resume(state, reference)  # first: a non-finite state is refused, not kept
        self.outer.resume(position, self._a_r)
        self._shift = (0.0, 0.0, 0.0, 0.0)

    def set_frozen(self, frozen: bool) -> None:
        super().set_frozen(frozen)
        self.outer.frozen = frozen

    def status(self) -> ControllerStatus:
        base = super().status()
        theta_r, _, phi_r, _ = self._shift
        return ControllerStatus(
            errors=base.errors,
            channels=base.channels,
            extra=(self._a_r[0], self._a_r[1], theta_r, phi_r),
        )

    # ------------------------------------------------------------------ tick

    def _unchecked_errors_and_feedforward(
        self, state: VehicleState, reference: Reference
    ) -> tuple[dict[ChannelName, tuple[float, ...]], tuple[float, float, float, float]]:
        errors, ff = super()._unchecked_errors_and_feedforward(state, reference)
        theta_r, theta_r_dot, phi_r, phi_r_dot = self._shift
        e1, e2, e3, e4 = errors["x"]
        errors["x"] = (e1, e2, e3 - theta_r, e4 - theta_r_dot)
        e1, e2, e3, e4 = errors["y"]
        errors["y"] = (e1, e2, e3 - phi_r, e4 - phi_r_dot)
        return errors, ff

    def update(self, state: VehicleState, reference: Reference) -> Setpoint:
        position, velocity = self._horizontal(state)
        accel = self._applied_accel(state)
        (a_n, a_e), (a_n_dot, a_e_dot) = self.outer.output(position, velocity, accel)
        roll, pitch, yaw = state.euler
        yaw_rate = euler_rates(state.body_rates, roll, pitch)[2]
        c, s = cos(yaw), sin(yaw)
        fwd, right = c * a_n + s * a_e, c * a_e - s * a_n
        # d/dt of the rotation into the heading frame: the frame turns at ψ'
        fwd_dot = c * a_n_dot + s * a_e_dot + yaw_rate * right
        right_dot = c * a_e_dot - s * a_n_dot - yaw_rate * fwd
        before = self._a_r, self._shift
        self._a_r = (a_n, a_e)
        self._shift = (
            fwd / self._b1x,
            fwd_dot / self._b1x,
            right / self._b1y,
            right_dot / self._b1y,
        )
        try:
            setpoint = super().update(state, reference)
        except ValueError:  # refused: the status stays the last tick's
            self._a_r, self._shift = before
            raise
        self.outer.advance(position, accel)
        return setpoint
