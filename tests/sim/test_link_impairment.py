"""Telemetry gaps: the block-drawn uniforms are the same random stream as one draw each."""

from __future__ import annotations

import math

import numpy as np

from mavdq.sim.autopilot.link import LinkImpairment


def _reference_gaps(seed: int, probability: float, gap_max: float, ticks: int) -> list[float]:
    """The gap rule drawing ``rng.random()`` once per use, as first written."""
    rng = np.random.default_rng(seed)
    gap_until = -math.inf
    starts = []
    for i in range(ticks):
        t = i * 0.01
        if t < gap_until:
            continue
        if rng.random() < probability * 0.01:
            gap_until = t + gap_max * (1.0 - rng.random())
            starts.append(gap_until)
    return starts


def test_gaps_follow_the_seeded_stream_draw_for_draw() -> None:
    link = LinkImpairment(0.0, 5.0, 0.2, np.random.default_rng(7))
    starts = []
    for i in range(3000):  # 30 s: several 256-draw blocks, several gaps
        before = link.gap_until
        link.update(i * 0.01, 0.01, flying=True)
        if link.gap_until != before:
            starts.append(link.gap_until)
    assert len(starts) > 20
    assert starts == _reference_gaps(7, 5.0, 0.2, 3000)
