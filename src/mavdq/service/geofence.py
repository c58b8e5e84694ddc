"""The geofence: a box or a cylinder around the take-off point (config ``geofence:``, or
the mission's own), enforced on the reference mavdq flies.

* The brake: each tick, the vehicle's stopping distance toward each face of the fence,
  ``D(v)`` (:class:`Braking`, from its velocity), is taken off that face's limit
  (``margin_m`` inside the fence): the reference is clamped where the vehicle, at its
  current speed, can still stop inside. The clamped axes hold still (zero velocity and
  higher derivatives: a clamped position with the mission's feed-forward would still
  drive out). As the vehicle slows, ``D`` shrinks and the hold point moves out to the
  limit, so even a slow approach ends ``margin_m`` from the fence.
* A vehicle found outside the fence (wind, overshoot) is given the point ``margin_m``
  inside the fence nearest to it, whatever the mission asks.
* Either for longer than ``land_after_s`` without a break: the mission keeps pushing
  out, and the flight lands (:mod:`.flight` watches :meth:`FenceGuard.pushing_for`).

There is no floor: landing and take-off need the ground.

A tick where the vehicle is inside and nothing is clamped, nearly every tick of a flight,
is told by a compiled copy of :meth:`Fence.clearance`, :meth:`Fence.stopping` and
:meth:`Fence.clamp` (:mod:`.fence_kernel`, the same operations): it runs between an
ATTITUDE and the setpoint that answers it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy.linalg import expm

from mavdq import compiled
from mavdq.analysis import closed_loop_matrix
from mavdq.config.schema import BoxFence, ControllerConfig, CylinderFence
from mavdq.control.types import Reference, Vec3
from mavdq.mission.schema import GEOFENCE_MARK
from mavdq.model.channel_model import GRAVITY, ChannelName, channel_models
from mavdq.service.loop import ReferenceSource

QUICK_SOURCE = Path(__file__).with_name("fence_kernel.py")
QUICK_KERNEL, QUICK_KERNEL_KIND = compiled.load(
    "mavdq.service.fence_kernel", QUICK_SOURCE, "geofence check", "mavdq.service._fence_source"
)
"""The module :class:`FenceGuard`'s quick check comes from, and how it runs."""
if TYPE_CHECKING:
    from mavdq.service.fence_kernel import QuickCheck
else:
    QuickCheck = QUICK_KERNEL.QuickCheck

FenceConfig = CylinderFence | BoxFence
Motion = tuple[Vec3, Vec3]
"""the vehicle's NED position (m) and velocity (m/s)"""
ZERO: Vec3 = (0.0, 0.0, 0.0)

STEPS_PER_OCTAVE = 256
"""Overshoot sampling: steps at each step length, which then doubles (a step is ~0.4 % of
the time it falls at: the peak is under-read by ~1e-5 of itself)."""
FAST_STEP_FRACTION = 0.02
"""The first step, as a fraction of the fastest closed-loop pole's time constant."""
SLOWEST_DECAY = 10.0
"""Sample until the slowest closed-loop pole has decayed by e^-this."""


# --- how the vehicle stops ---------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Braking:
    """``D(v) = v·T + v²/(2a)``: how far a vehicle moving at ``v`` toward a face still goes
    once its reference stops. ``T`` is the loop's overshoot per unit speed (the linear
    closed loop's, plus the response delay), ``a`` the deceleration its limits allow
    (the saturated part)."""

    lag_s: float
    """T, s"""
    decel_m_s2: float
    """a, m/s²"""

    def distance(self, speed: float) -> float:
        """``D(v)`` for a speed ``v`` toward the face, m (0 moving away or still)."""
        if speed <= 0.0:
            return 0.0
        return speed * self.lag_s + speed * speed / (2.0 * self.decel_m_s2)


@dataclass(frozen=True, slots=True)
class FenceBrake:
    """Braking toward the fence's walls (x, y channels) and its ceiling (height channel)."""

    horizontal: Braking
    vertical: Braking


def overshoot_per_speed(a_h: np.ndarray) -> float:
    """``max_t e_1(t)`` of ``e' = A_H e`` from ``e(0) = [0, 1, 0, …]``, s: how far past a
    reference that stops the nominal closed loop (Eq. 7) carries a vehicle moving at unit
    speed. Sampled exactly (``e^{A_H h}`` and its powers) on steps that double every
    ``STEPS_PER_OCTAVE`` (one exponential: ``e^{A_H·2h}`` is its square)."""
    eigenvalues = np.linalg.eigvals(a_h)
    step = FAST_STEP_FRACTION / float(np.abs(eigenvalues).max())
    horizon = SLOWEST_DECAY / float(np.abs(eigenvalues.real).min())
    state = np.zeros(a_h.shape[0])
    state[1] = 1.0
    phi = expm(a_h * step)
    t, peak = 0.0, 0.0
    while t < horizon:
        powers = phi[None]  # Φ¹ .. Φ^k, doubled until k = STEPS_PER_OCTAVE
        while powers.shape[0] < STEPS_PER_OCTAVE:
            powers = np.concatenate([powers, powers @ powers[-1]])
        states = powers[:STEPS_PER_OCTAVE] @ state
        peak = max(peak, float(states[:, 0].max()))
        state = states[-1]
        t += STEPS_PER_OCTAVE * step
        step *= 2.0
        phi = phi @ phi
    return peak


def fence_brake(config: ControllerConfig) -> FenceBrake:
    """The brake's figures, all from ``config``.

    * ``T``: :func:`overshoot_per_speed` of ``A_iH = A_i - B_i K_i`` (the larger of x and y
      for the walls, z for the ceiling; at rate level ``A_iH`` holds the rate loop's
      ``-1/τ`` pole already) plus ``fence_brake.response_delay_s``, which no model holds.
    * walls: ``a = g·tan(limits.tilt_deg)``, level flight's deceleration at the tilt limit.
    * ceiling: the smaller of the thrust floor's deceleration (``g(1 - thrust_min/T_hover)``
      at rate level, ``g - thrust_min_n/m`` at torque level) and
      ``vertical_speed_gain·descent_speed_max_m_s``, where the descent limit holds the
      height channel's acceleration command.
    """
    models = channel_models(config)
    delay = config.fence_brake.response_delay_s

    def lag(channel: ChannelName) -> float:
        gains = np.asarray(getattr(config.channels, channel).K, dtype=float)
        return overshoot_per_speed(closed_loop_matrix(models[channel], gains)) + delay

    limits = config.limits
    if config.input == "rate":
        floor = GRAVITY * (1.0 - config.limits.thrust_min / config.channels.z.model.hover_thrust)
    else:
        floor = GRAVITY - config.limits.thrust_min_n / config.torque_output.mass_kg
    descent = limits.vertical_speed_gain * limits.descent_speed_max_m_s
    tilt = GRAVITY * math.tan(math.radians(limits.tilt_deg))
    return FenceBrake(
        horizontal=Braking(max(lag("x"), lag("y")), tilt),
        vertical=Braking(lag("z"), min(floor, descent)),
    )


class Stopping(NamedTuple):
    """The vehicle's stopping distance ``D(v)`` toward each face of the fence, m (0: not
    moving toward it). A named tuple: one is built every tick, for a fraction of a
    dataclass's cost."""

    north: float = 0.0
    south: float = 0.0
    east: float = 0.0
    west: float = 0.0
    outward: float = 0.0
    """radially, for a cylinder"""
    up: float = 0.0

    def largest(self) -> float:
        return max(self.north, self.south, self.east, self.west, self.outward, self.up)


STILL = Stopping()


# --- the fence ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Fence:
    """The fence placed at ``origin`` (NED, the take-off point on the ground)."""

    config: FenceConfig
    origin: Vec3

    def describe(self) -> str:
        c = self.config
        if isinstance(c, CylinderFence):
            where = f"cylinder of radius {c.radius_m:g} m"
        else:
            where = (
                f"box north {c.north_min_m:g}..{c.north_max_m:g} m, "
                f"east {c.east_min_m:g}..{c.east_max_m:g} m"
            )
        return f"{where}, ceiling {c.height_max_m:g} m above take-off"

    def quick_check(self, brake: FenceBrake) -> QuickCheck:
        """:meth:`clearance`, :meth:`stopping` and :meth:`clamp` for the tick where nothing is
        clamped, in one compiled piece (:mod:`mavdq.service.fence_kernel`)."""
        c = self.config
        if isinstance(c, CylinderFence):
            limits: tuple[float, ...] = (c.radius_m, c.height_max_m, c.margin_m)
        else:
            limits = (
                c.north_min_m, c.north_max_m, c.east_min_m, c.east_max_m, c.height_max_m,
                c.margin_m,
            )  # fmt: skip
        walls, ceiling = brake.horizontal, brake.vertical
        return QuickCheck(
            isinstance(c, CylinderFence),
            tuple(float(v) for v in limits),
            tuple(float(v) for v in self.origin),
            (walls.lag_s, walls.decel_m_s2, ceiling.lag_s, ceiling.decel_m_s2),
        )

    def clamp(
        self, position: Vec3, margin: float, stopping: Stopping = STILL
    ) -> tuple[Vec3, tuple[bool, bool, bool]]:
        """The point ``margin`` (and, toward each face, its ``stopping`` distance) inside the
        fence nearest to ``position`` (itself when it is inside), and which NED axes were
        moved. A stopping distance deeper than the room puts the limit at the opposite
        face's (the axis, the take-off height): the hardest braking there is."""
        c = self.config
        n0, e0, d0 = self.origin
        north, east, down = position[0] - n0, position[1] - e0, position[2] - d0
        if isinstance(c, CylinderFence):
            limit = max(0.0, c.radius_m - margin - stopping.outward)
            radius = math.hypot(north, east)
            out_n = out_e = radius > limit
            if out_n:
                north, east = north * limit / radius, east * limit / radius
        else:
            north, out_n = _clamp(
                north, *_room(c.north_min_m, c.north_max_m, margin, stopping.south, stopping.north)
            )
            east, out_e = _clamp(
                east, *_room(c.east_min_m, c.east_max_m, margin, stopping.west, stopping.east)
            )
        ceiling = -max(0.0, c.height_max_m - margin - stopping.up)  # NED down, from the origin
        out_d = down < ceiling
        if out_d:
            down = ceiling
        return (north + n0, east + e0, down + d0), (out_n, out_e, out_d)

    def stopping(self, position: Vec3, velocity: Vec3, brake: FenceBrake) -> Stopping:
        """``D(v)`` toward each face for a vehicle at ``position`` moving at ``velocity``;
        a cylinder's outward speed is along the vehicle's own radius (all of its horizontal
        speed when it is on the axis)."""
        walls, ceiling = brake.horizontal.distance, brake.vertical.distance
        vn, ve, vd = velocity
        up = ceiling(-vd)
        if isinstance(self.config, CylinderFence):
            north, east = position[0] - self.origin[0], position[1] - self.origin[1]
            radius = math.hypot(north, east)
            speed = (vn * north + ve * east) / radius if radius > 0.0 else math.hypot(vn, ve)
            return Stopping(outward=walls(speed), up=up)
        return Stopping(north=walls(vn), south=walls(-vn), east=walls(ve), west=walls(-ve), up=up)

    def clearance(self, position: Vec3) -> float:
        """How far ``position`` lies inside the fence, m (negative outside)."""
        c = self.config
        n0, e0, d0 = self.origin
        north, east, height = position[0] - n0, position[1] - e0, d0 - position[2]
        below = c.height_max_m - height
        if isinstance(c, CylinderFence):
            return min(below, c.radius_m - math.hypot(north, east))
        return min(
            below,
            north - c.north_min_m,
            c.north_max_m - north,
            east - c.east_min_m,
            c.east_max_m - east,
        )

    def distance_outside(self, position: Vec3) -> float:
        """How far ``position`` lies outside the fence, m (0 inside): ``-clearance``, exactly
        (each of its terms is a clearance term negated)."""
        clearance = self.clearance(position)
        return -clearance if clearance < 0.0 else 0.0


def _room(
    low: float, high: float, margin: float, stop_low: float, stop_high: float
) -> tuple[float, float]:
    """An axis's limits: ``margin`` and the stopping distance toward each end inside
    ``low..high``."""
    inner_low, inner_high = low + margin, high - margin
    return min(inner_high, inner_low + stop_low), max(inner_low, inner_high - stop_high)


def _clamp(value: float, low: float, high: float) -> tuple[float, bool]:
    if value < low:
        return low, True
    if value > high:
        return high, True
    return value, False


def _held(vector: Vec3, moved: tuple[bool, bool, bool]) -> Vec3:
    """The derivative with the clamped axes held still."""
    return (
        0.0 if moved[0] else vector[0],
        0.0 if moved[1] else vector[1],
        0.0 if moved[2] else vector[2],
    )


@dataclass
class FenceStats:
    """For the report: how long the fence acted, how hard it braked, and how close to the
    fence (or how far out) the vehicle ever got."""

    reference_clamped_ticks: int = 0
    vehicle_outside_ticks: int = 0
    max_outside_m: float = 0.0
    closest_approach_m: float = math.inf
    """the vehicle's smallest clearance inside the fence (negative: it was outside)"""
    braking_s: float = 0.0
    """mission time from each push's first brake (a limit tightened by ``D(v)`` held the
    reference) until the vehicle no longer moved toward the fence, summed"""
    max_stopping_distance_m: float = 0.0
    """the largest ``D(v)`` the brake took off a limit it held the reference at"""
    events: list[str] = field(default_factory=list)
    """one line per kind of breach, in the order they first happened"""


class FenceGuard:
    """The mission's reference source, kept inside the fence (module docstring).

    ``vehicle()`` returns the vehicle's NED position and velocity (None before the first
    sample); ``brake`` is :func:`fence_brake` of the config. Called once per tick by the
    control loop, with the mission time.
    """

    def __init__(
        self,
        fence: Fence,
        source: ReferenceSource,
        vehicle: Callable[[], Motion | None],
        brake: FenceBrake,
    ) -> None:
        self._fence = fence
        self._brake = brake
        self.source = source
        self.vehicle = vehicle
        self.stats = FenceStats()
        self.pushing_since: float | None = None
        """mission time the current breach began (None: nothing pushes out now)"""
        self._margin = fence.config.margin_m
        self._braking_since: float | None = None
        """mission time the brake first held the reference in this push, until the stop"""
        self._stopped = False
        """this push's braking is over: the vehicle stopped"""
        self._t = 0.0
        self._quick = fence.quick_check(brake)

    @property
    def fence(self) -> Fence:
        """Fixed at construction: the quick check holds a copy of its figures."""
        return self._fence

    @property
    def brake(self) -> FenceBrake:
        """Fixed at construction, as :attr:`fence` is."""
        return self._brake

    def __call__(self, t: float) -> tuple[str, Reference]:
        phase, reference = self.source(t)
        fence, stats = self._fence, self.stats
        self._t = t
        motion = self.vehicle()
        quick = self._quick
        if motion is not None and quick.passes(motion[0], motion[1], reference.position):
            # inside, nothing to clamp: what the path below does then, in short
            stats.closest_approach_m = min(stats.closest_approach_m, quick.clearance)
            self._end_braking(t)
            self._stopped = False
            self.pushing_since = None
            return phase, reference
        stopping = STILL
        if motion is not None:
            here, velocity = motion
            clearance = fence.clearance(here)
            stats.closest_approach_m = min(stats.closest_approach_m, clearance)
            if clearance < 0.0:
                outside = -clearance
                stats.vehicle_outside_ticks += 1
                stats.max_outside_m = max(stats.max_outside_m, outside)
                self._event(
                    f"geofence: vehicle outside the {fence.describe()}: holding at the fence"
                )
                target, _ = fence.clamp(here, self._margin)
                held = Reference(position=target, yaw=reference.yaw)
                return self._pushing(t, f"{phase}{GEOFENCE_MARK}", held)
            stopping = fence.stopping(here, velocity, self._brake)
        position, moved = fence.clamp(reference.position, self._margin, stopping)
        if not any(moved):
            self._end_braking(t)
            self._stopped = False
            self.pushing_since = None
            return phase, reference
        stats.reference_clamped_ticks += 1
        at_margin, beyond_margin = fence.clamp(reference.position, self._margin)
        if position != at_margin:
            stats.max_stopping_distance_m = max(stats.max_stopping_distance_m, stopping.largest())
            if self._braking_since is None and not self._stopped:
                self._braking_since = t
        if stopping.largest() == 0.0 and self._braking_since is not None:
            self._end_braking(t)
            self._stopped = True
        if any(beyond_margin):
            self._event(
                f"geofence: mission reference leaves the {fence.describe()}: holding at the fence"
            )
        else:
            self._event(
                f"geofence: the mission flies at the {fence.describe()} faster than the "
                "vehicle can stop inside: braking"
            )
        clamped = replace(
            reference,
            position=position,
            velocity=_held(reference.velocity, moved),
            acceleration=_held(reference.acceleration, moved),
            jerk=_held(reference.jerk, moved),
            snap=_held(reference.snap, moved),
        )
        return self._pushing(t, f"{phase}{GEOFENCE_MARK}", clamped)

    def _end_braking(self, t: float) -> None:
        if self._braking_since is not None:
            self.stats.braking_s += t - self._braking_since
            self._braking_since = None

    def _pushing(self, t: float, phase: str, reference: Reference) -> tuple[str, Reference]:
        if self.pushing_since is None:
            self.pushing_since = t
        return phase, reference

    def _event(self, text: str) -> None:
        if text not in self.stats.events:
            self.stats.events.append(text)

    def pushing_for(self, t: float) -> float:
        """Seconds the current breach has lasted at mission time ``t`` (0: none)."""
        return 0.0 if self.pushing_since is None else t - self.pushing_since

    def report(self) -> dict[str, object]:
        """The report's ``geofence`` section; the braking figures only once the fence acted
        (a flight that never came near it reports what it always did)."""
        stats = self.stats
        section: dict[str, object] = {
            "fence": self.fence.describe(),
            "reference_clamped_ticks": stats.reference_clamped_ticks,
            "vehicle_outside_ticks": stats.vehicle_outside_ticks,
            "max_outside_m": stats.max_outside_m,
        }
        if stats.reference_clamped_ticks or stats.vehicle_outside_ticks:
            closest = stats.closest_approach_m
            braking = stats.braking_s
            if self._braking_since is not None:  # the flight ended while braking
                braking += self._t - self._braking_since
            section["closest_approach_m"] = closest if math.isfinite(closest) else None
            section["braking_s"] = braking
            section["max_stopping_distance_m"] = stats.max_stopping_distance_m
        return section
