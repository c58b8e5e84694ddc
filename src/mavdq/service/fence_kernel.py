"""The geofence's check of one tick, where nothing is clamped, as straight-line float code.

:class:`~mavdq.service.geofence.FenceGuard` runs every tick between an ATTITUDE and the
setpoint that answers it. Almost always the vehicle is inside the fence and the mission's
reference is inside the limits its stopping distances leave: then the reference passes as
it is, and only the vehicle's clearance is kept. :class:`QuickCheck` tells that case with
the operations of ``Fence.clearance``, ``Fence.stopping`` and ``Fence.clamp`` inlined, in
the same order (tests/service/test_fence_kernel.py holds them equal); any other case goes
to the guard's own methods, which stay the reference.

Plain typed Python that imports nothing but ``math`` and ``typing``, compiled by mypyc at
install like mavdq's other kernels (:mod:`mavdq.compiled`): ~6 µs of Python per tick, cold
after the period's sleep, becomes a fraction of one.
"""

from __future__ import annotations

from math import hypot
from typing import Any


def _floats(values: Any) -> bool:
    return (
        isinstance(values[0], float)
        and isinstance(values[1], float)
        and isinstance(values[2], float)
    )


class QuickCheck:
    """One fence's figures: ``cylinder`` (radius) or a box (north/east limits), the ceiling,
    the margin, the origin, and the brake's ``T`` and ``a`` (:class:`Braking`) for the walls
    and for the ceiling."""

    def __init__(
        self,
        cylinder: bool,
        limits: tuple[float, ...],
        origin: tuple[float, ...],
        brake: tuple[float, ...],
    ) -> None:
        """``limits``: radius (cylinder) or north min, north max, east min, east max (box),
        then the ceiling's height and the margin, m. ``brake``: walls ``T``, ``a``, ceiling
        ``T``, ``a``."""
        self.cylinder = cylinder
        self.limits = limits
        self.origin = origin
        self.brake = brake
        lim = (*limits, 0.0, 0.0, 0.0, 0.0)
        self.radius: float = lim[0] if cylinder else 0.0
        self.north_min: float = 0.0 if cylinder else lim[0]
        self.north_max: float = 0.0 if cylinder else lim[1]
        self.east_min: float = 0.0 if cylinder else lim[2]
        self.east_max: float = 0.0 if cylinder else lim[3]
        self.height_max: float = lim[1] if cylinder else lim[4]
        self.margin: float = lim[2] if cylinder else lim[5]
        self.n0: float = origin[0]
        self.e0: float = origin[1]
        self.d0: float = origin[2]
        self.wall_lag: float = brake[0]
        self.wall_decel: float = brake[1]
        self.ceiling_lag: float = brake[2]
        self.ceiling_decel: float = brake[3]
        self.clearance = 0.0
        """the vehicle's clearance at the last :meth:`passes` (``Fence.clearance``)"""

    def _walls(self, speed: float) -> float:
        if speed <= 0.0:
            return 0.0
        return speed * self.wall_lag + speed * speed / (2.0 * self.wall_decel)

    def passes(self, here: Any, velocity: Any, reference: Any) -> bool:
        """True when the vehicle at ``here`` moving at ``velocity`` is inside the fence and
        ``reference`` (NED) needs no clamp: the guard then returns it as it is, with
        :attr:`clearance`. False also for a value that is not a Python float (an int, a
        numpy float32: Python's own arithmetic for those is the guard's full path)."""
        if not (_floats(here) and _floats(velocity) and _floats(reference)):
            return False
        px: float = here[0]
        py: float = here[1]
        pz: float = here[2]
        vn: float = velocity[0]
        ve: float = velocity[1]
        vd: float = velocity[2]
        rn: float = reference[0]
        re: float = reference[1]
        rd: float = reference[2]
        n0, e0, d0 = self.n0, self.e0, self.d0
        # Fence.clearance: min() keeps the first of equal values, as this does
        north, east, height = px - n0, py - e0, d0 - pz
        clearance = self.height_max - height
        if self.cylinder:
            inside = self.radius - hypot(north, east)
            if inside < clearance:
                clearance = inside
        else:
            room = north - self.north_min
            clearance = room if room < clearance else clearance
            room = self.north_max - north
            clearance = room if room < clearance else clearance
            room = east - self.east_min
            clearance = room if room < clearance else clearance
            room = self.east_max - east
            clearance = room if room < clearance else clearance
        self.clearance = clearance
        if clearance < 0.0:
            return False
        # Fence.stopping, then Fence.clamp of the reference with it
        speed = -vd
        up = 0.0
        if not speed <= 0.0:
            up = speed * self.ceiling_lag + speed * speed / (2.0 * self.ceiling_decel)
        margin = self.margin
        north, east, down = rn - n0, re - e0, rd - d0
        if self.cylinder:
            radius = hypot(px - n0, py - e0)
            speed = (vn * (px - n0) + ve * (py - e0)) / radius if radius > 0.0 else hypot(vn, ve)
            limit = self.radius - margin - self._walls(speed)
            limit = limit if limit > 0.0 else 0.0
            if hypot(north, east) > limit:
                return False
        else:
            if not self._inside(north, self.north_min, self.north_max, -vn, vn):
                return False
            if not self._inside(east, self.east_min, self.east_max, -ve, ve):
                return False
        ceiling = self.height_max - margin - up
        ceiling = -(ceiling if ceiling > 0.0 else 0.0)
        return not down < ceiling

    def _inside(
        self, value: float, low: float, high: float, toward_low: float, toward_high: float
    ) -> bool:
        """``_room`` and ``_clamp`` of one box axis: ``value`` within the limits that the
        margin and the stopping distances toward each end leave."""
        margin = self.margin
        inner_low, inner_high = low + margin, high - margin
        stop_low, stop_high = self._walls(toward_low), self._walls(toward_high)
        lowest = inner_low + stop_low
        lowest = lowest if lowest < inner_high else inner_high
        highest = inner_high - stop_high
        highest = highest if highest > inner_low else inner_low
        return not (value < lowest or value > highest)
