"""The identification flight's excitation, as pure functions: per channel a train of
doublets, then a multisine, each added to the channel's input ``u_i`` (DESIGN §2's rate
level: ``θ_ch'`` for x and y, ``ψ'`` for yaw, normalised thrust for z) while the decoupled
controller holds the hover, and a rest between channels.

Doublets are what a rate loop's step figure is measured with (PX4's and ArduPilot's
tuning guides step the rate setpoint); the multisine spreads the input's power over the
band the design cares about (0.3-4 Hz by default: equally spaced tones) with Schroeder
phases, which keep its crest factor near 2, so a small peak carries much power. Both
start and end at zero: the multisine is faded in and out over ``fade_s``.

The schedule and the mission that flies it are built from the same
:class:`~mavdq.config.schema.ExcitationSettings`, so the phases a user sees in the
progress line are the windows the excitation runs in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mavdq.config.schema import ChannelExcitation, ExcitationSettings
from mavdq.control.types import RateSetpoint
from mavdq.model.channel_model import ChannelName

SegmentKind = Literal["doublets", "multisine"]
MULTISINE_GRID_PER_S = 1000
"""samples per second of the grid the multisine's peak is normalised on"""


@dataclass(frozen=True, slots=True)
class Segment:
    """One channel's doublets or multisine, in mission time."""

    channel: ChannelName
    kind: SegmentKind
    start_s: float
    duration_s: float

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    @property
    def phase_name(self) -> str:
        return f"excite {self.channel}: {self.kind}"


@dataclass(frozen=True, slots=True)
class Doublets:
    """``count`` doublets of ``amplitude``: +A for ``width_s``, -A for ``width_s``, then
    ``gap_s`` at rest; the sign alternates from one doublet to the next, so the train
    leaves no net angle or speed behind."""

    amplitude: float
    width_s: float
    gap_s: float
    count: int

    @property
    def duration_s(self) -> float:
        return self.count * (2.0 * self.width_s + self.gap_s)

    def value(self, tau: float) -> float:
        period = 2.0 * self.width_s + self.gap_s
        if tau < 0.0 or tau >= self.duration_s:
            return 0.0
        k = int(tau // period)
        phase = tau - k * period
        sign = 1.0 if k % 2 == 0 else -1.0
        if phase < self.width_s:
            return sign * self.amplitude
        if phase < 2.0 * self.width_s:
            return -sign * self.amplitude
        return 0.0


@dataclass(frozen=True, slots=True)
class Multisine:
    """Sum of equal tones, Schroeder-phased, scaled so its peak is ``amplitude``."""

    frequencies_hz: tuple[float, ...]
    phases_rad: tuple[float, ...]
    scale: float
    duration_s: float
    fade_s: float

    @classmethod
    def design(
        cls, amplitude: float, band_hz: tuple[float, float], tones: int, duration_s: float,
        fade_s: float,
    ) -> Multisine:  # fmt: skip
        low, high = band_hz
        frequencies = tuple(float(f) for f in np.linspace(low, high, tones))
        # Schroeder (1970): φ_k = -π k (k - 1) / n keeps the sum's crest factor low.
        phases = tuple(-math.pi * k * (k - 1) / tones for k in range(1, tones + 1))
        unit = cls(frequencies, phases, 1.0, duration_s, fade_s)
        grid = np.linspace(0.0, duration_s, max(2, int(duration_s * MULTISINE_GRID_PER_S)))
        # The peak of `value` itself on the grid: numpy finds where it lies (10 000
        # points at once), `value` then decides among the few points within rounding of
        # numpy's peak, so the scale is the one `value` gives the flight, to the last bit.
        rough = np.abs(unit._values(grid))
        near = grid[rough >= rough.max() * (1.0 - 1e-9)]
        peak = max(abs(unit.value(float(t))) for t in near)
        return cls(frequencies, phases, amplitude / peak, duration_s, fade_s)

    def _values(self, tau: np.ndarray) -> np.ndarray:
        """:meth:`value` on an array of times in ``[0, duration_s]``, to rounding."""
        total = np.zeros_like(tau)
        for f, phase in zip(self.frequencies_hz, self.phases_rad, strict=True):
            total += np.sin(2.0 * math.pi * f * tau + phase)
        edge = np.minimum(tau, self.duration_s - tau)
        fade = np.ones_like(tau)
        fading = edge < self.fade_s  # none without a fade (fade_s 0)
        fade[fading] = 0.5 - 0.5 * np.cos(math.pi * edge[fading] / self.fade_s)
        on = (tau >= 0.0) & (tau < self.duration_s)
        return np.where(on, self.scale * fade * total, 0.0)

    def value(self, tau: float) -> float:
        if tau < 0.0 or tau >= self.duration_s:
            return 0.0
        total = sum(
            math.sin(2.0 * math.pi * f * tau + phase)
            for f, phase in zip(self.frequencies_hz, self.phases_rad, strict=True)
        )
        edge = min(tau, self.duration_s - tau)
        fade = 1.0 if edge >= self.fade_s else 0.5 - 0.5 * math.cos(math.pi * edge / self.fade_s)
        return self.scale * fade * total


def channel_signals(
    settings: ExcitationSettings, channel: ChannelName
) -> tuple[Doublets, Multisine]:
    shape: ChannelExcitation = getattr(settings.channels, channel)
    doublets = Doublets(
        shape.doublet_amplitude, shape.doublet_width_s, settings.doublet_gap_s, settings.doublets
    )
    multisine = Multisine.design(
        shape.multisine_amplitude,
        (settings.multisine_band_hz[0], settings.multisine_band_hz[1]),
        settings.multisine_tones,
        settings.multisine_s,
        settings.multisine_fade_s,
    )
    return doublets, multisine


@dataclass(frozen=True)
class Schedule:
    """Every channel's segments in mission time, and the signal each one adds."""

    segments: tuple[Segment, ...]
    signals: dict[tuple[ChannelName, SegmentKind], Doublets | Multisine]
    end_s: float
    """mission time when the last channel's rest is over"""

    def at(self, t: float) -> tuple[Segment | None, float]:
        """The segment running at mission time ``t`` and the input it adds (0 outside)."""
        for segment in self.segments:
            if segment.start_s <= t < segment.end_s:
                signal = self.signals[(segment.channel, segment.kind)]
                return segment, signal.value(t - segment.start_s)
        return None, 0.0

    def remaining_s(self, t: float) -> float:
        return max(0.0, self.end_s - t)


def build_schedule(
    settings: ExcitationSettings, channels: tuple[ChannelName, ...], start_s: float
) -> Schedule:
    """Doublets, a rest, the multisine, a rest, for each channel in turn from ``start_s``."""
    segments: list[Segment] = []
    signals: dict[tuple[ChannelName, SegmentKind], Doublets | Multisine] = {}
    t = start_s
    for channel in channels:
        doublets, multisine = channel_signals(settings, channel)
        pair: tuple[tuple[SegmentKind, Doublets | Multisine], ...] = (
            ("doublets", doublets),
            ("multisine", multisine),
        )
        for kind, signal in pair:
            segment = Segment(channel, kind, t, signal.duration_s)
            segments.append(segment)
            signals[(channel, segment.kind)] = signal
            t = segment.end_s + settings.rest_s
    return Schedule(tuple(segments), signals, t)


def add_to_setpoint(
    setpoint: RateSetpoint,
    channel: ChannelName,
    value: float,
    limits: tuple[float, float, float, float],
) -> RateSetpoint:
    """``value`` added to ``channel``'s input in the setpoint, inside the autopilot's limits.

    ``limits``: (roll/pitch rate, yaw rate in rad/s, thrust min, thrust max). The signs are
    DESIGN §1's channel frame: x moves forward with ``θ_ch = -pitch`` (so ``q -= u``), y
    with roll (``p += u``)."""
    rate_max, yaw_max, thrust_min, thrust_max = limits
    p, q, r = setpoint.body_rates
    thrust = setpoint.thrust
    if channel == "x":
        q = _clip(q - value, rate_max)
    elif channel == "y":
        p = _clip(p + value, rate_max)
    elif channel == "yaw":
        r = _clip(r + value, yaw_max)
    else:
        thrust = min(max(thrust + value, thrust_min), thrust_max)
    return RateSetpoint((p, q, r), thrust)


def _clip(value: float, limit: float) -> float:
    return min(max(value, -limit), limit)
