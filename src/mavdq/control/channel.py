"""One SISO channel: ``u = u_N + u_R`` (Eq. 5), ``u_N = -K e`` (Eq. 6), ``u_R`` by the
discrete robust compensator (Eqs. 8-10, :mod:`mavdq.control.compensator`).

Like PX4's ``RateControl`` this class has no I/O and no clock: the loop period
is fixed at construction (the compensator is discretised exactly for it) and
limits arrive with each update. The tick's arithmetic and the compensator's state
live in a :class:`~mavdq.control.rate_kernel.ChannelCore` (plain floats, compiled at
install), not numpy: a tick is a few dozen multiply-adds, where numpy's per-call
overhead would dominate, and the decoupled controller's fused rate tick drives the
same core.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from mavdq.control.compensator import compensator_realisation
from mavdq.control.discretise import zoh
from mavdq.control.rate_kernel_select import ChannelCore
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

        real = compensator_realisation(model, f)
        ad, bd = zoh(real.A, real.B, dt)
        self._order = model.order
        self._ad_matrix, self._bd_matrix = ad, bd
        out_gain = float(real.C[0, -1])  # u_R = g (z_n - e_1), g = fⁿ/b
        self.core = ChannelCore(
            model.name,
            model.order,
            self.K,
            out_gain,
            tuple(float(v) for v in ad.ravel()),
            tuple(float(v) for v in bd[:, 0]),
            tuple(float(v) for v in bd[:, 1]),
            bool(compensate),
        )
        """the channel's state and per-tick arithmetic (:mod:`mavdq.control.rate_kernel`)"""
        # u_R = α e_1 + β u at the steady state for constant e_1 and u (reset): β = 1,
        # α = a0/b-like, zero for the shipped models (no position stiffness).
        steady = np.linalg.solve(np.eye(model.order) - ad, bd)[-1]
        self._steady_u_r = (
            out_gain * (float(steady[0]) - 1.0),
            out_gain * float(steady[1]),
        )

    @property
    def compensate(self) -> bool:
        """False flies the nominal controller alone (``u_R = 0``)."""
        return self.core.compensate

    @property
    def frozen(self) -> bool:
        """True holds the compensator states (stale telemetry: nothing to integrate)."""
        return self.core.frozen

    @frozen.setter
    def frozen(self, frozen: bool) -> None:
        self.core.frozen = bool(frozen)

    # ------------------------------------------------------------------ state

    def reset(self, e1: float = 0.0, u: float = 0.0) -> None:
        """Start the compensator at its steady state for constant ``e_1`` and applied ``u``.

        A compensator started at zero sees its own start as a step disturbance;
        at the steady state of the current signals it starts with no transient.
        """
        n = self.model.order
        w = np.array([e1, u])
        z = np.linalg.solve(np.eye(n) - self._ad_matrix, self._bd_matrix @ w)
        self.core.set_states(tuple(float(v) for v in z))
        self.core.set_last(u, 0.0, 0.0, 0.0, False)

    def resume(self, e1: float) -> None:
        """:meth:`reset` for constant ``e_1`` at the steady state that keeps the last
        ``u_R``: what the compensator had learned of the disturbance. (That steady state
        holds ``u_R = α e_1 + β u``: the ``u`` that keeps it is solved for.)"""
        learned = self.core.u_robust
        alpha, beta = self._steady_u_r
        u = (learned - alpha * e1) / beta if self.compensate and beta != 0.0 else 0.0
        self.reset(e1, u)
        self.core.set_last(u, 0.0, learned if self.compensate else 0.0, 0.0, False)

    @property
    def unsaturated_robust(self) -> float | None:
        """The last tick's ``u_R`` when all of its command was applied, else None."""
        core = self.core
        return None if core.saturated else core.u_robust

    @property
    def status(self) -> ChannelStatus:
        core = self.core
        return ChannelStatus(
            core.u, core.u_nominal, core.u_robust, core.u_ff, core.saturated, core.states()
        )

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
        if self._order == 4:
            return self.core.command(e[0], e[1], e[2], e[3], u_ff, u_min, u_max)
        return self.core.command(e[0], e[1], 0.0, 0.0, u_ff, u_min, u_max)

    def apply(self, u: float) -> None:
        """The second half: the compensator advances on ``u``, the input that was applied
        after :meth:`command` (its own ``u``, or what the output stage left of it, which
        then counts as saturated)."""
        self.core.apply(u)


Step = Callable[[tuple[float, ...], float, float], tuple[float, ...]]


def compensator_step(ad: np.ndarray, bd: np.ndarray) -> Step:
    """``z_{k+1} = A_d z_k + B_d [e_1, u]ᵀ`` as straight-line float code for n = 2, a loop
    otherwise (the extended controller's observer; the channels' own compensators advance
    in their :class:`~mavdq.control.rate_kernel.ChannelCore`).

    A general loop costs several times more per tick than the unrolled form.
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

    def step_n(z: tuple[float, ...], e1: float, u: float) -> tuple[float, ...]:
        return tuple(
            sum(aij * zj for aij, zj in zip(row, z, strict=True)) + bei * e1 + bui * u
            for row, bei, bui in zip(a, be, bu, strict=True)
        )

    return step_n
