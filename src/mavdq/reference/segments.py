"""Reference segments: hold, shaped move (or raw step), circle.

Each is plain data plus ``sample(t)``; a mission is a :class:`~.timeline.Timeline`
of them.
"""

from __future__ import annotations

from cmath import exp as cexp
from dataclasses import dataclass, field
from math import pi
from typing import Protocol

from mavdq.control.types import Reference, Vec3
from mavdq.reference.shaping import STEP_DONE, smooth_step

ZERO: Vec3 = (0.0, 0.0, 0.0)


class Segment(Protocol):
    @property
    def duration(self) -> float:
        """Seconds the segment lasts."""
        ...

    def sample(self, t: float) -> Reference: ...

    @property
    def end(self) -> tuple[Vec3, float]:
        """Position and yaw at the end: where the next segment starts."""
        ...


@dataclass(frozen=True)
class Hold:
    """Constant position and yaw."""

    position: Vec3
    yaw: float
    duration: float
    _held: Reference = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_held", Reference(position=self.position, yaw=self.yaw))

    def sample(self, t: float) -> Reference:
        return self._held

    @property
    def end(self) -> tuple[Vec3, float]:
        return self.position, self.yaw


@dataclass(frozen=True)
class ShapedMove:
    """From ``start`` to ``goal`` (and yaw to ``goal_yaw``) over ``shape_s`` by the smooth
    step, then holds to ``duration``. ``shape_s = 0`` is a raw step."""

    start: Vec3
    goal: Vec3
    start_yaw: float
    goal_yaw: float
    shape_s: float
    duration: float
    _delta: tuple[float, float, float, float] = field(init=False, repr=False, compare=False)
    """goal − start in north, east, down and (the short way round) yaw"""
    _held: Reference = field(init=False, repr=False, compare=False)
    """the reference once the step is done, as :meth:`_at` computes it for ``s = 1``"""

    def __post_init__(self) -> None:
        (n0, e0, d0), (n1, e1, d1) = self.start, self.goal
        yaw_delta = (self.goal_yaw - self.start_yaw + pi) % (2 * pi) - pi
        object.__setattr__(self, "_delta", (n1 - n0, e1 - e0, d1 - d0, yaw_delta))
        object.__setattr__(self, "_held", self._at(STEP_DONE))

    def sample(self, t: float) -> Reference:
        # The move is done for most of a mission's ticks: its reference is then a constant.
        if t >= self.shape_s:
            return self._held
        return self._at(smooth_step(t, self.shape_s))

    def _at(self, s: tuple[float, float, float, float, float]) -> Reference:
        """``start + (goal − start)·s(t)`` with the derivatives of ``s`` (:func:`smooth_step`)."""
        dn, de, dd, yaw_delta = self._delta
        s0, s1, s2, s3, s4 = s
        n0, e0, d0 = self.start
        return Reference(
            position=(n0 + dn * s0, e0 + de * s0, d0 + dd * s0),
            velocity=(dn * s1, de * s1, dd * s1),
            acceleration=(dn * s2, de * s2, dd * s2),
            jerk=(dn * s3, de * s3, dd * s3),
            snap=(dn * s4, de * s4, dd * s4),
            yaw=self.start_yaw + yaw_delta * s0,
            yaw_rate=yaw_delta * s1,
            yaw_accel=yaw_delta * s2,
        )

    @property
    def end(self) -> tuple[Vec3, float]:
        return self.goal, self.goal_yaw


def _ramp_integral(tau: float) -> float:
    """∫_0^τ s(x) dx of the smooth step: 21τ⁶ − 60τ⁷ + 67.5τ⁸ − 35τ⁹ + 7τ¹⁰."""
    return tau**6 * (21.0 + tau * (-60.0 + tau * (67.5 + tau * (-35.0 + 7.0 * tau))))


@dataclass(frozen=True)
class Circle:
    """Horizontal circle about ``center`` (NED) starting at phase ``phase0`` (rad from north);
    ``rate > 0`` turns north → east (clockwise seen from above). The angular rate ramps
    up smoothly over ``ramp_s``, stays at ``rate`` (rad/s), and ramps down to rest over
    the last ``ramp_s`` of ``duration``, so the first four derivatives of the position are
    continuous into the circle and out of it (the next phase starts from rest)."""

    center: Vec3
    radius: float
    rate: float
    ramp_s: float
    yaw: float
    duration: float
    phase0: float = 0.0

    def __post_init__(self) -> None:
        if self.ramp_s > 0.0 and self.duration < 2.0 * self.ramp_s:
            raise ValueError(
                f"a circle of {self.duration:g} s cannot ramp up and down over "
                f"{self.ramp_s:g} s each"
            )

    def _phase(self, t: float) -> tuple[float, float, float, float, float]:
        """``(φ, φ', φ'', φ''', φ'''')``: φ' = rate · s(t/ramp) up, then
        rate · (1 − s((t − duration + ramp)/ramp)) down; each ramp turns rate · ramp / 2."""
        w, T, D = self.rate, self.ramp_s, self.duration
        if T <= 0.0:
            return (self.phase0 + w * t, w, 0.0, 0.0, 0.0)
        if t >= D:
            return (self.phase0 + w * (D - T), 0.0, 0.0, 0.0, 0.0)
        down_from = D - T
        if t >= down_from:
            u = t - down_from
            s = smooth_step(u, T)
            cruise = self.phase0 + w * T / 2.0 + w * (down_from - T)
            return (
                cruise + w * u - w * T * _ramp_integral(u / T),
                w * (1.0 - s[0]),
                -w * s[1],
                -w * s[2],
                -w * s[3],
            )
        if t >= T:
            # ∫_0^T s = T/2, so the phase continues from there.
            return (self.phase0 + w * T / 2.0 + w * (t - T), w, 0.0, 0.0, 0.0)
        s = smooth_step(t, T)
        return (self.phase0 + w * T * _ramp_integral(t / T), w * s[0], w * s[1], w * s[2], w * s[3])

    def sample(self, t: float) -> Reference:
        p0, p1, p2, p3, p4 = self._phase(t)
        z = self.radius * cexp(1j * p0)
        # Derivatives of R·e^{iφ(t)} by the chain rule.
        d1 = 1j * p1 * z
        d2 = (1j * p2 - p1**2) * z
        d3 = (1j * p3 - 3 * p1 * p2 - 1j * p1**3) * z
        d4 = (1j * p4 - 4 * p1 * p3 - 3 * p2**2 - 6j * p1**2 * p2 + p1**4) * z
        cx, cy, cz = self.center
        return Reference(
            position=(cx + z.real, cy + z.imag, cz),
            velocity=(d1.real, d1.imag, 0.0),
            acceleration=(d2.real, d2.imag, 0.0),
            jerk=(d3.real, d3.imag, 0.0),
            snap=(d4.real, d4.imag, 0.0),
            yaw=self.yaw,
        )

    @property
    def start(self) -> Vec3:
        cx, cy, cz = self.center
        z = self.radius * cexp(1j * self.phase0)
        return (cx + z.real, cy + z.imag, cz)

    @property
    def end(self) -> tuple[Vec3, float]:
        ref = self.sample(self.duration)
        return ref.position, self.yaw
