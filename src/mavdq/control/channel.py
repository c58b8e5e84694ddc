"""One SISO channel: ``u = u_N + u_R`` (Eq. 5), ``u_N = -K e`` (Eq. 6), ``u_R`` by the
discrete robust compensator (Eqs. 8-10, :mod:`mavdq.control.compensator`).

Like PX4's ``RateControl`` this class has no I/O and no clock: the loop period
is fixed at construction (the compensator is discretised exactly for it) and
limits arrive with each update. Plain floats and tuples, not numpy, because a
tick is a few dozen multiply-adds and numpy's per-call overhead would dominate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from mavdq.control.compensator import compensator_realisation
from mavdq.control.discretise import zoh
from mavdq.model.channel_model import ChannelModel


@dataclass(frozen=True, slots=True)
class ChannelStatus:
    """What one tick did, for the flight log (PX4's ``getRateControlStatus``)."""

    u: float
    """applied input, after saturation (channel units: rad/s, or thrust above hover)"""
    u_N: float
    """nominal part ``-K e``"""
    u_R: float
    """robust compensating part ``-F Δ``"""
    u_ff: float
    """reference feed-forward"""
    saturated: bool
    z: tuple[float, ...]
    """compensator states ``z_1..z_n`` after the update"""


class ChannelController:
    """The paper's controller for one channel, discretised at ``dt``."""

    def __init__(
        self,
        model: ChannelModel,
        K: Sequence[float],
        f: float,
        dt: float,
        *,
        compensate: bool = True,
    ) -> None:
        if len(K) != model.order:
            raise ValueError(f"channel {model.name}: K needs {model.order} gains, got {len(K)}")
        self.model = model
        self.K = tuple(float(k) for k in K)
        self.f = float(f)
        self.dt = float(dt)
        self.compensate = compensate
        """False flies the nominal controller alone (``u_R = 0``)."""
        self.frozen = False
        """True holds the compensator states (stale telemetry: nothing to integrate)."""

        real = compensator_realisation(model, f)
        ad, bd = zoh(real.A, real.B, dt)
        self._order = model.order
        self._advance = compensator_step(ad, bd)
        self._out_gain = float(real.C[0, -1])  # u_R = g (z_n - e_1), g = fⁿ/b
        self._ad_matrix, self._bd_matrix = ad, bd
        # u_R = α e_1 + β u at the steady state for constant e_1 and u (reset): β = 1,
        # α = a0/b-like, zero for the shipped models (no position stiffness).
        steady = np.linalg.solve(np.eye(model.order) - ad, bd)[-1]
        self._steady_u_r = (
            self._out_gain * (float(steady[0]) - 1.0),
            self._out_gain * float(steady[1]),
        )
        self._z: tuple[float, ...] = (0.0,) * model.order
        self._last = (0.0, 0.0, 0.0, 0.0, False)
        self._pending = (0.0, 0.0, 0.0, 0.0, 0.0, False)
        """what :meth:`command` computed for :meth:`apply`: e_1, u, u_N, u_R, u_ff, saturated"""

    # ------------------------------------------------------------------ state

    def reset(self, e1: float = 0.0, u: float = 0.0) -> None:
        """Start the compensator at its steady state for constant ``e_1`` and applied ``u``.

        A compensator started at zero sees its own start as a step disturbance;
        at the steady state of the current signals it starts with no transient.
        """
        n = self.model.order
        w = np.array([e1, u])
        z = np.linalg.solve(np.eye(n) - self._ad_matrix, self._bd_matrix @ w)
        self._z = tuple(float(v) for v in z)
        self._last = (u, 0.0, 0.0, 0.0, False)

    def resume(self, e1: float) -> None:
        """:meth:`reset` for constant ``e_1`` at the steady state that keeps the last
        ``u_R``: what the compensator had learned of the disturbance. (That steady state
        holds ``u_R = α e_1 + β u``: the ``u`` that keeps it is solved for.)"""
        learned = self._last[2]
        alpha, beta = self._steady_u_r
        u = (learned - alpha * e1) / beta if self.compensate and beta != 0.0 else 0.0
        self.reset(e1, u)
        self._last = (u, 0.0, learned if self.compensate else 0.0, 0.0, False)

    @property
    def unsaturated_robust(self) -> float | None:
        """The last tick's ``u_R`` when all of its command was applied, else None."""
        _, _, u_robust, _, saturated = self._last
        return None if saturated else u_robust

    @property
    def status(self) -> ChannelStatus:
        u, u_nominal, u_robust, u_ff, saturated = self._last
        return ChannelStatus(u, u_nominal, u_robust, u_ff, saturated, self._z)

    # ------------------------------------------------------------------ tick

    def update(self, e: Sequence[float], u_ff: float, u_min: float, u_max: float) -> float:
        """One tick: returns the applied ``u`` in ``[u_min, u_max]`` and advances the compensator.

        ``e`` is ``(e_1..e_n)`` of Section 2; ``u_ff`` the reference feed-forward. A
        non-finite ``e`` or ``u_ff`` raises ValueError and leaves the compensator as it was.
        """
        u = self.command(e, u_ff, u_min, u_max)
        self.apply(u)
        return u

    def command(self, e: Sequence[float], u_ff: float, u_min: float, u_max: float) -> float:
        """The first half of :meth:`update`: ``u`` within ``[u_min, u_max]``, nothing advanced.

        For a caller whose own output stage may cut the command further (a body-rate
        limit after the channels are mixed): it passes what was sent to :meth:`apply`.
        """
        e1 = e[0]
        if self._order == 4:
            k1, k2, k3, k4 = self.K
            u_nominal = -(k1 * e1 + k2 * e[1] + k3 * e[2] + k4 * e[3])
        else:
            k1, k2 = self.K
            u_nominal = -(k1 * e1 + k2 * e[1])
        u_robust = self._out_gain * (self._z[-1] - e1) if self.compensate else 0.0
        command = u_nominal + u_robust + u_ff
        if command - command != 0.0:
            # NaN or inf (x - x is NaN for both): NaN compares false with either limit and
            # would be sent, then stay in the compensator for good. Every e_i and u_ff
            # reaches the command (0·inf is NaN too), so nothing non-finite gets past here.
            raise ValueError(
                f"channel {self.model.name}: refusing a non-finite input "
                f"(e = {tuple(e)}, u_ff = {u_ff}, u = {command})"
            )
        if command > u_max:
            u, saturated = u_max, True
        elif command < u_min:
            u, saturated = u_min, True
        else:
            u, saturated = command, False
        self._pending = (e1, u, u_nominal, u_robust, u_ff, saturated)
        return u

    def apply(self, u: float) -> None:
        """The second half: the compensator advances on ``u``, the input that was applied
        after :meth:`command` (its own ``u``, or what the output stage left of it, which
        then counts as saturated)."""
        e1, commanded, u_nominal, u_robust, u_ff, saturated = self._pending
        if not self.frozen:
            # The compensator sees the input Eq. 3 sees: applied minus feed-forward.
            self._z = self._advance(self._z, e1, u - u_ff)
        self._last = (u, u_nominal, u_robust, u_ff, saturated or u != commanded)


Step = Callable[[tuple[float, ...], float, float], tuple[float, ...]]


def compensator_step(ad: np.ndarray, bd: np.ndarray) -> Step:
    """``z_{k+1} = A_d z_k + B_d [e_1, u]ᵀ`` as straight-line float code for n = 2 and 4.

    A general loop costs several times more per tick than these unrolled forms.
    """
    n = ad.shape[0]
    a = [[float(v) for v in row] for row in ad]
    be = [float(v) for v in bd[:, 0]]
    bu = [float(v) for v in bd[:, 1]]
    if n == 2:
        (a00, a01), (a10, a11) = a
        be0, be1 = be
        bu0, bu1 = bu

        def step2(z: tuple[float, ...], e1: float, u: float) -> tuple[float, ...]:
            z0, z1 = z
            return (
                a00 * z0 + a01 * z1 + be0 * e1 + bu0 * u,
                a10 * z0 + a11 * z1 + be1 * e1 + bu1 * u,
            )

        return step2
    if n == 4:
        # The chain realisation's A is lower bidiagonal, so A_d = e^{A dt} is lower
        # triangular: the upper entries are exact zeros and are skipped.
        if any(a[i][j] != 0.0 for i in range(4) for j in range(i + 1, 4)):
            raise ValueError("expected a lower-triangular A_d from the chain realisation")
        (a00, _, _, _), (a10, a11, _, _), (a20, a21, a22, _), (a30, a31, a32, a33) = a
        be0, be1, be2, be3 = be
        bu0, bu1, bu2, bu3 = bu

        def step4(z: tuple[float, ...], e1: float, u: float) -> tuple[float, ...]:
            z0, z1, z2, z3 = z
            return (
                a00 * z0 + be0 * e1 + bu0 * u,
                a10 * z0 + a11 * z1 + be1 * e1 + bu1 * u,
                a20 * z0 + a21 * z1 + a22 * z2 + be2 * e1 + bu2 * u,
                a30 * z0 + a31 * z1 + a32 * z2 + a33 * z3 + be3 * e1 + bu3 * u,
            )

        return step4

    def step_n(z: tuple[float, ...], e1: float, u: float) -> tuple[float, ...]:
        return tuple(
            sum(aij * zj for aij, zj in zip(row, z, strict=True)) + bei * e1 + bui * u
            for row, bei, bui in zip(a, be, bu, strict=True)
        )

    return step_n
