"""Telemetry link effects of the scenario: latency on every packet, gaps in the streams."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import all as mavlink

if TYPE_CHECKING:
    from numpy.random import Generator

# Streams a telemetry gap silences (the plant config's Telemetry: "attitude/position streams").
GAPPED_STREAMS = frozenset(
    {
        mavlink.MAVLINK_MSG_ID_ATTITUDE,
        mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mavlink.MAVLINK_MSG_ID_ODOMETRY,
    }
)


_UNIFORM_BLOCK = 256  # uniforms drawn per numpy call (one call costs about as much as 200)


@dataclass(slots=True)
class LinkImpairment:
    """Telemetry latency and gaps from the scenario (``telemetry`` in configs/mock-x650.yaml)."""

    latency_s: float = 0.0
    gap_probability: float = 0.0  # per second of flight
    gap_max_s: float = 0.0
    rng: Generator | None = None  # the plant's telemetry_rng (seeded with the plant)
    gap_until: float = -math.inf
    # uniforms drawn ahead, consumed in order: the same sequence as one ``random()`` each
    _uniforms: list[float] = field(default_factory=list)
    _next: int = 0

    def _uniform(self) -> float:
        if self._next >= len(self._uniforms):
            if self.rng is None:
                raise ValueError("telemetry gaps need an rng (LinkImpairment.rng)")
            self._uniforms = self.rng.random(_UNIFORM_BLOCK).tolist()
            self._next = 0
        u = self._uniforms[self._next]
        self._next += 1
        return u

    def update(self, t: float, dt: float, flying: bool) -> None:
        if not flying or self.gap_probability <= 0.0 or self.gap_max_s <= 0.0 or t < self.gap_until:
            return
        if self._uniform() < self.gap_probability * dt:
            # (0, gap_max_s]: uniform on [0, 1) mirrored
            self.gap_until = t + self.gap_max_s * (1.0 - self._uniform())

    def silenced(self, t: float) -> bool:
        return t < self.gap_until
