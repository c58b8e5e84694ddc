"""Reference segments carry consistent derivatives: each is the numerical derivative of the
one before it, so the error states (which need r … r'''') see one smooth trajectory."""

from __future__ import annotations

import numpy as np
import pytest

from mavdq.reference import Circle, ShapedMove, smooth_step
from mavdq.reference.shaping import PEAK_VELOCITY_FACTOR


def _stack(segment, times):
    refs = [segment.sample(t) for t in times]
    return np.array(
        [[r.position, r.velocity, r.acceleration, r.jerk, r.snap] for r in refs]
    )  # (n, 5, 3)


def _check_derivatives(values: np.ndarray, dt: float, atol: float) -> None:
    for k in range(4):
        numeric = np.gradient(values[:, k], dt, axis=0)
        np.testing.assert_allclose(numeric[2:-2], values[2:-2, k + 1], atol=atol)


def test_smooth_step_ends_and_peak() -> None:
    assert smooth_step(0.0, 2.0) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert smooth_step(2.0, 2.0) == (1.0, 0.0, 0.0, 0.0, 0.0)
    assert smooth_step(1.0, 2.0)[0] == pytest.approx(0.5)
    assert smooth_step(1.0, 2.0)[1] == pytest.approx(PEAK_VELOCITY_FACTOR / 2.0)
    # The first four derivatives vanish at both ends (continuity with a hold).
    for t in (1e-6, 2.0 - 1e-6):
        assert all(abs(v) < 1e-3 for v in smooth_step(t, 2.0)[1:])


def test_shaped_move_derivatives_are_consistent() -> None:
    move = ShapedMove((0.0, 0.0, -1.0), (2.0, -1.0, -1.5), 0.0, 1.0, 3.0, 4.0)
    times = np.linspace(0.0, 4.0, 40_001)
    _check_derivatives(_stack(move, times), times[1] - times[0], atol=5e-3)
    assert move.sample(4.0).position == pytest.approx((2.0, -1.0, -1.5))
    assert move.sample(4.0).yaw == pytest.approx(1.0)


def test_raw_step_jumps() -> None:
    move = ShapedMove((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.0, 0.0, 0.0, 2.0)
    assert move.sample(0.0).position == (1.0, 0.0, 0.0)
    assert move.sample(0.0).velocity == (0.0, 0.0, 0.0)


def test_circle_derivatives_and_radius() -> None:
    circle = Circle((1.0, 2.0, -1.0), 1.0, 2 * np.pi / 10.0, 3.0, 0.0, 20.0)
    times = np.linspace(0.0, 20.0, 40_001)
    values = _stack(circle, times)
    _check_derivatives(values, times[1] - times[0], atol=2e-3)
    radii = np.hypot(values[:, 0, 0] - 1.0, values[:, 0, 1] - 2.0)
    np.testing.assert_allclose(radii, 1.0, atol=1e-12)
    # Between the ramps the speed is rate · radius.
    cruise = values[times.searchsorted(10.0)]
    assert np.hypot(cruise[1, 0], cruise[1, 1]) == pytest.approx(2 * np.pi / 10.0)
    assert circle.sample(0.0).position == pytest.approx(circle.start)


def test_a_circle_ramps_down_to_rest_so_the_next_phase_starts_without_a_jump() -> None:
    """The ramp down over the last ramp_s: at the end velocity, acceleration, jerk and
    snap are zero (a shaped move or a hold follows from rest), the position where the
    phase left it; a duration too short for both ramps is refused."""
    circle = Circle((0.0, 0.0, -1.0), 1.0, 2 * np.pi / 20.0, 4.0, 0.0, 44.0)
    end = circle.sample(44.0)
    for derivative in (end.velocity, end.acceleration, end.jerk, end.snap):
        assert derivative == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert circle.sample(44.0 - 1e-9).position == pytest.approx(end.position, abs=1e-9)
    assert circle.end[0] == end.position
    # each ramp turns rate · ramp_s / 2: 44 s at 0.1π rad/s less one ramp
    angle = np.arctan2(end.position[1], end.position[0])
    assert angle == pytest.approx(np.remainder(2 * np.pi / 20.0 * 40.0 + np.pi, 2 * np.pi) - np.pi)
    with pytest.raises(ValueError, match="cannot ramp up and down"):
        Circle((0.0, 0.0, -1.0), 1.0, 1.0, 3.0, 0.0, 5.0)


def test_clockwise_circle_goes_north_then_east() -> None:
    circle = Circle((0.0, 0.0, -1.0), 1.0, 0.5, 0.0, 0.0, 10.0)
    start = circle.sample(0.0)
    assert start.position[:2] == pytest.approx((1.0, 0.0))
    assert start.velocity[1] > 0  # heading east from the north point: clockwise from above
