"""The estimate guard (:mod:`mavdq.service.estimate_kernel`) gives the same positions,
velocities and resets to the bit whichever form runs, compiled or interpreted, on
sequences of samples with noise, jumps, spikes, gaps, reordered samples, reset counter
changes and reboots."""

from __future__ import annotations

import random
import struct
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavdq.config import load_controller_config
from mavdq.config.schema import EstimateSettings
from mavdq.service import estimate

REPO = Path(__file__).resolve().parents[2]
BASE = load_controller_config(REPO / "configs/x650.yaml").estimate
KERNELS: dict[str, ModuleType] = {"installed": estimate.KERNEL, "source": estimate.load_source()}

SAMPLE, EXPECT, RESTART, SEEN = "sample", "expect", "restart", "seen"
Event = tuple[str, int, tuple[float, float, float]]
"""kind, the time step to the sample (ms) and the estimate's jump at it (NED m)"""


def _bits(values: tuple[float, ...]) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def _events() -> st.SearchStrategy[list[Event]]:
    jump = st.one_of(
        st.just((0.0, 0.0, 0.0)),
        st.tuples(*(st.sampled_from([0.0, 0.03, -0.2, 0.6, -1.5]),) * 3),
    )
    step_ms = st.sampled_from([10, 20, 20, 20, 33, 0, -15, 300, 1500])
    sample = st.tuples(st.just(SAMPLE), step_ms, st.one_of(st.just((0.0, 0.0, 0.0)), jump))
    other = st.tuples(st.sampled_from([EXPECT, EXPECT, RESTART, SEEN]), st.just(0), jump)
    return st.lists(st.one_of(sample, sample, sample, sample, sample, other), max_size=300)


def _fly(
    kernel: ModuleType, config: EstimateSettings, events: list[Event], seed: int, *, wander: bool
) -> list[Any]:
    """Everything the guard says along the events: each output and, after each event, its
    offsets, velocity correction and resets, as bits. ``wander``: the velocity walks at
    random and 2 % of the samples are spikes; else a steady drift under the noise."""
    guard = kernel.EstimateConditioner(config)
    rng = random.Random(seed)
    t, position, velocity = 1000, [0.0, 0.0, -1.0], [0.2, -0.1, 0.0]
    bias = (0.1, -0.05, 0.02)  # a velocity that disagrees with its position
    said: list[Any] = []
    for kind, step_ms, jump in events:
        if kind == RESTART:
            guard.restart()
        elif kind == EXPECT:
            guard.expect_reset()
        elif kind == SEEN:
            guard.counter_seen()
        else:
            t += step_ms
            for i in range(3):
                velocity[i] += rng.gauss(0.0, 0.05) if wander else 0.0
                position[i] += velocity[i] * max(step_ms, 0) / 1000.0 + jump[i]
            values = (
                *(p + rng.gauss(0.0, 0.01) for p in position),
                *(v + b + rng.gauss(0.0, 0.005) for v, b in zip(velocity, bias, strict=True)),
            )
            if wander and rng.random() < 0.02:  # a single-sample spike
                values = tuple(v + rng.gauss(0.0, 1.0) for v in values)
            said.append(_bits(guard.condition(t, values)))
        said.append(
            (
                _bits(guard.offset),
                _bits(guard.velocity_correction),
                _bits((guard.max_velocity_correction,)),
                [(r.time_boot_ms, _bits(r.step_ned), r.source) for r in guard.resets],
            )
        )
    return said


@settings(max_examples=150, deadline=None)
@given(
    events=_events(),
    seed=st.integers(0, 2**32 - 1),
    look_back=st.booleans(),
    omega=st.sampled_from([0.0, 0.5, BASE.velocity_consistency_rad_s]),
    min_step=st.sampled_from([0.05, BASE.reset_min_step_m]),
    max_gap=st.sampled_from([0.1, BASE.max_gap_s]),
)
def test_the_compiled_and_the_interpreted_guard_say_the_same_to_the_bit(
    events: list[Event], seed: int, look_back: bool, omega: float, min_step: float, max_gap: float
) -> None:
    config = BASE.model_copy(
        update={
            "velocity_consistency_rad_s": omega,
            "reset_min_step_m": min_step,
            "max_gap_s": max_gap,
        }
    )
    if look_back:
        events = [(SEEN, 0, (0.0, 0.0, 0.0)), *events]
    installed, source = (
        _fly(KERNELS[k], config, events, seed, wander=True) for k in ("installed", "source")
    )
    assert installed == source


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_a_reset_the_counter_announces_late_is_taken_where_it_came(kernel: str) -> None:
    """The look-back, in either form: the jump came four samples before the counter's
    change, inside the gate, and the guard goes back to take it there (the sequences
    above reach this path too)."""
    events: list[Event] = [(SEEN, 0, (0.0, 0.0, 0.0))]
    events += [(SAMPLE, 20, (0.0, 0.0, 0.0))] * 200  # 4 s: past the noise learning
    events += [(SAMPLE, 20, (0.06, 0.0, 0.0))]  # inside the gate: not inferred
    events += [(SAMPLE, 20, (0.0, 0.0, 0.0))] * 3 + [(EXPECT, 0, (0.0, 0.0, 0.0))]
    *_, (_, _, _, resets) = _fly(KERNELS[kernel], BASE, events, seed=1, wander=False)
    ((_, step_bits, source),) = resets
    assert source == "counter"
    assert struct.unpack("<3d", step_bits)[0] == pytest.approx(0.06, abs=0.02)
