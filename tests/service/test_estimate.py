"""The estimate guard on recorded-like LOCAL_POSITION_NED sequences: resets are taken out,
noise is never a reset, and a velocity that disagrees with its position is made to agree."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mavdq.config import load_controller_config
from mavdq.config.schema import EstimateSettings
from mavdq.service.estimate import EstimateConditioner, Values
from mavdq.service.state import StateAssembler

X650 = Path(__file__).resolve().parents[2] / "configs" / "x650.yaml"
RATE_HZ = 50.0
DT_MS = int(1000 / RATE_HZ)


@pytest.fixture
def settings() -> EstimateSettings:
    return load_controller_config(X650).estimate


def _guard(settings: EstimateSettings) -> EstimateConditioner:
    """The guard on a link whose autopilot sends a reset counter (PX4's ODOMETRY)."""
    cond = EstimateConditioner(settings)
    cond.counter_seen()
    return cond


def hover_track(
    seconds: float, *, noise_m: float = 0.005, seed: int = 0
) -> tuple[list[int], np.ndarray]:
    """A hover's slow sway (±5 cm, 0.2 Hz) sampled at 50 Hz: true positions and velocities,
    with white position noise and half as much velocity noise, as SITL's estimate shows."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE_HZ)
    t = np.arange(n) / RATE_HZ
    w = 2 * math.pi * 0.2
    pos = np.stack([0.05 * np.sin(w * t), 0.03 * np.cos(w * t), -1.0 + 0 * t], axis=1)
    vel = np.stack([0.05 * w * np.cos(w * t), -0.03 * w * np.sin(w * t), 0 * t], axis=1)
    pos = pos + noise_m * rng.standard_normal(pos.shape)
    vel = vel + 0.5 * noise_m * rng.standard_normal(vel.shape)
    times = [1000 + k * DT_MS for k in range(n)]
    return times, np.concatenate([pos, vel], axis=1)


def run(cond: EstimateConditioner, times: list[int], samples: np.ndarray) -> np.ndarray:
    out = []
    for t, row in zip(times, samples, strict=True):
        values: Values = tuple(float(v) for v in row)  # type: ignore[assignment]
        out.append(cond.condition(t, values))
    return np.array(out)


def test_a_half_metre_reset_is_taken_out_and_the_position_stays_continuous(
    settings: EstimateSettings,
) -> None:
    times, samples = hover_track(20.0)
    k = int(12.0 * RATE_HZ)
    samples[k:, 0] += 0.5  # the EKF snapped 0.5 m north at 12 s
    samples[k:, 1] -= 0.2
    cond = _guard(settings)
    used = run(cond, times, samples)
    assert len(cond.resets) == 1
    reset = cond.resets[0]
    assert reset.time_boot_ms == times[k] and reset.source == "step"
    assert reset.step_ned[0] == pytest.approx(0.5, abs=0.02)
    assert reset.step_ned[1] == pytest.approx(-0.2, abs=0.02)
    jumps = np.abs(np.diff(used[:, :3], axis=0))
    assert jumps.max() < 0.03  # the sway and the noise, nothing of the step
    truth_after = samples[k:, :2] - (0.5, -0.2)
    assert np.abs(used[k:, :2] - truth_after).max() < 0.02


def test_without_the_guard_the_same_step_reaches_the_controller(
    settings: EstimateSettings,
) -> None:
    """The test above can fail: with the gate out of reach, nothing is taken out."""
    times, samples = hover_track(20.0)
    samples[600:, 0] += 0.5
    cond = _guard(settings.model_copy(update={"reset_min_step_m": 100.0}))
    used = run(cond, times, samples)
    assert cond.resets == []
    assert np.abs(np.diff(used[:, 0])).max() > 0.45


@pytest.mark.parametrize("noise_m", [0.005, 0.05])
def test_sensor_noise_is_never_a_reset(settings: EstimateSettings, noise_m: float) -> None:
    """0.05 m is the mock's `noisy` scenario: the innovation's σ is learnt, not assumed."""
    times, samples = hover_track(120.0, noise_m=noise_m, seed=3)
    cond = _guard(settings)
    run(cond, times, samples)
    assert cond.resets == []


def test_a_one_sample_spike_cancels_itself(settings: EstimateSettings) -> None:
    times, samples = hover_track(10.0)
    samples[300, 1] += 0.8
    cond = _guard(settings)
    used = run(cond, times, samples)
    assert len(cond.resets) == 2
    assert sum(r.step_ned[1] for r in cond.resets) == pytest.approx(0.0, abs=0.03)
    assert abs(cond.offset[1]) < 0.03
    assert np.abs(np.diff(used[:, 1])).max() < 0.03


def test_a_reported_reset_is_taken_whatever_its_size(settings: EstimateSettings) -> None:
    """ODOMETRY.reset_counter: a 4 cm step, well inside the gate, is still a reset."""
    times, samples = hover_track(10.0)
    samples[400:, 0] += 0.04
    cond = _guard(settings)
    for i, (t, row) in enumerate(zip(times, samples, strict=True)):
        if i == 400:
            cond.expect_reset()
        cond.condition(t, tuple(float(v) for v in row))  # type: ignore[arg-type]
    assert [r.source for r in cond.resets] == ["counter"]
    assert cond.resets[0].step_ned[0] == pytest.approx(0.04, abs=0.01)


@pytest.mark.parametrize("jump_first", [False, True])
def test_a_reported_reset_moves_only_what_stood_out_from_the_noise(
    settings: EstimateSettings, jump_first: bool
) -> None:
    """A horizontal reset announced by the counter, whether the jump comes before or after
    the counter's ODOMETRY: the height's innovation is noise, and stays in the height."""
    times, samples = hover_track(10.0)
    samples[400:, 0] += 0.04
    cond = _guard(settings)
    for i, (t, row) in enumerate(zip(times, samples, strict=True)):
        if i == 400 and not jump_first:
            cond.expect_reset()
        cond.condition(t, tuple(float(v) for v in row))  # type: ignore[arg-type]
        if i == 400 and jump_first:
            cond.expect_reset()
    (reset,) = cond.resets
    assert reset.source == "counter"
    assert reset.step_ned[0] == pytest.approx(0.04, abs=0.02)
    assert reset.step_ned[2] == 0.0


def test_a_counter_that_comes_late_takes_the_jump_where_it_was(settings: EstimateSettings) -> None:
    """ODOMETRY (30 Hz) says so three LOCAL_POSITION_NED samples after the jump, with the
    step inference off: the guard goes back to the jump, takes all of it there, and the
    velocity observer never sees it as motion."""
    times, samples = hover_track(10.0)
    samples[400:, 0] += 0.3
    cond = _guard(settings.model_copy(update={"reset_min_step_m": 100.0}))
    used = []
    for i, (t, row) in enumerate(zip(times, samples, strict=True)):
        used.append(cond.condition(t, tuple(float(v) for v in row)))  # type: ignore[arg-type]
        if i == 403:
            cond.expect_reset()
    (reset,) = cond.resets
    assert (reset.source, reset.time_boot_ms) == ("counter", times[400])
    assert reset.step_ned[0] == pytest.approx(0.3, abs=0.015)
    assert cond.max_velocity_correction < 0.05
    after = np.array(used[404:])
    assert np.abs(after[:, 0]).max() < 0.08  # the hover's ±5 cm sway, not the jump


def test_a_counter_change_after_an_inferred_reset_confirms_it(settings: EstimateSettings) -> None:
    """The big reset is inferred from its step; ODOMETRY's counter says so 20 ms later, on
    a sample whose height innovation happens to stand out (3 σ, inside the gate): that is
    noise, and the reset already taken is the one the counter counts."""
    times, samples = hover_track(10.0)
    samples[400:, 0] += 0.5
    samples[402, 2] += 0.03
    cond = _guard(settings)
    for i, (t, row) in enumerate(zip(times, samples, strict=True)):
        cond.condition(t, tuple(float(v) for v in row))  # type: ignore[arg-type]
        if i == 402:
            cond.expect_reset()
    assert [r.source for r in cond.resets] == ["step"]
    assert cond.offset[2] == 0.0


def test_no_reset_is_inferred_across_a_telemetry_gap(settings: EstimateSettings) -> None:
    times, samples = hover_track(10.0)
    gap = settings.max_gap_s + 0.2
    times = [t + (int(gap * 1000) if i >= 300 else 0) for i, t in enumerate(times)]
    samples[300:, 0] += 0.5  # the vehicle may well have moved in a 0.7 s gap
    cond = _guard(settings)
    run(cond, times, samples)
    assert cond.resets == []


def test_a_velocity_that_disagrees_with_its_position_is_corrected(
    settings: EstimateSettings,
) -> None:
    """PX4 SIH: y drifting 0.12 m/s away from the integral of vy (3 m in 25 s)."""
    times, samples = hover_track(25.0)
    t = (np.array(times) - times[0]) / 1000.0
    samples[:, 1] += 0.12 * t
    cond = _guard(settings)
    used = run(cond, times, samples)
    last_5s = slice(-int(5 * RATE_HZ), None)
    assert used[last_5s, 4].mean() - samples[last_5s, 4].mean() == pytest.approx(0.12, abs=0.01)
    assert cond.resets == []  # a drift is not a reset


def test_a_consistent_estimate_is_left_alone(settings: EstimateSettings) -> None:
    times, samples = hover_track(30.0)
    cond = _guard(settings)
    used = run(cond, times, samples)
    correction = used[:, 3:] - samples[:, 3:]
    assert np.sqrt(np.mean(correction**2)) < 0.005  # m/s: the noise the observer passes
    assert np.abs(correction).max() < 0.02
    assert np.abs(used[:, :3] - samples[:, :3]).max() == 0.0


class _Position:
    def __init__(self, time_boot_ms: int, values: Values) -> None:
        self.time_boot_ms = time_boot_ms
        self.x, self.y, self.z, self.vx, self.vy, self.vz = values

    def get_srcSystem(self) -> int:
        return 1

    def get_srcComponent(self) -> int:
        return 1


def test_the_assembler_still_refuses_a_duplicate_of_a_corrected_sample(
    settings: EstimateSettings,
) -> None:
    """Duplicates are recognised by the values as reported, not as corrected."""
    state = StateAssembler(1, estimate=settings)
    drifting = [(1000 + 20 * k, (0.0, 0.01 * k, -1.0, 0.0, 0.0, 0.0)) for k in range(100)]
    for t, values in drifting:
        assert state.on_local_position(_Position(t, values), 0.0)
    t, values = drifting[-1]
    assert not state.on_local_position(_Position(t, values), 0.0)
    assert state.rejections["duplicate"] == 1
    counts = state.counts()["estimate"]
    assert isinstance(counts, dict) and counts["resets"] == 0


def test_a_reported_reset_that_came_before_its_odometry_is_taken_back(
    settings: EstimateSettings,
) -> None:
    """ODOMETRY after the LOCAL_POSITION_NED that carried the jump: the jump (4 cm, inside
    the gate) is taken out of every later sample, and not taken twice."""
    times, samples = hover_track(10.0)
    samples[400:, 0] += 0.04
    cond = _guard(settings)
    used = []
    for i, (t, row) in enumerate(zip(times, samples, strict=True)):
        used.append(cond.condition(t, tuple(float(v) for v in row)))  # type: ignore[arg-type]
        if i == 400:
            cond.expect_reset()
    assert [r.source for r in cond.resets] == ["counter"]
    assert cond.resets[0].step_ned[0] == pytest.approx(0.04, abs=0.01)
    after = np.array(used[401:])[:, 0] - (samples[401:, 0] - 0.04)
    assert np.abs(after).max() < 0.01


def test_a_reported_reset_is_taken_across_a_telemetry_gap(settings: EstimateSettings) -> None:
    """A counter-announced reset in a gap is still taken (none is inferred there)."""
    times, samples = hover_track(10.0)
    gap_ms = int((settings.max_gap_s + 0.3) * 1000)
    times = [t + (gap_ms if i >= 300 else 0) for i, t in enumerate(times)]
    samples[300:, 0] += 0.6
    cond = _guard(settings)
    for i, (t, row) in enumerate(zip(times, samples, strict=True)):
        if i == 300:
            cond.expect_reset()
        cond.condition(t, tuple(float(v) for v in row))  # type: ignore[arg-type]
    assert [r.source for r in cond.resets] == ["counter"]
    assert cond.resets[0].step_ned[0] == pytest.approx(0.6, abs=0.05)


def test_the_assembler_turns_an_odometry_reset_counter_change_into_a_reset(
    settings: EstimateSettings,
) -> None:
    state = StateAssembler(1, estimate=settings)
    for k in range(200):
        assert state.on_local_position(_Position(1000 + 20 * k, (0.0, 0.0, -1.0, 0.0, 0.0, 0.0)), 0)
    odometry = _Position(5000, (0.0,) * 6)
    state.on_odometry_reset_counter(odometry, 3)  # the first counter seen: no change yet
    state.on_odometry_reset_counter(odometry, 3)
    assert state.estimate is not None and state.estimate.resets == []
    state.on_odometry_reset_counter(odometry, 4)
    state.on_local_position(_Position(1000 + 20 * 200, (0.05, 0.0, -1.0, 0.0, 0.0, 0.0)), 0)
    assert [r.source for r in state.estimate.resets] == ["counter"]
    assert state.position is not None
    assert state.position.values[0] == pytest.approx(0.0, abs=1e-9)  # the 5 cm taken out


def test_a_reported_reset_that_moves_no_position_moves_nothing(
    settings: EstimateSettings,
) -> None:
    """PX4's ODOMETRY.reset_counter also counts its attitude and velocity resets (a heading
    realignment after take-off): the next innovation is then noise, and taking it for a
    step would move the mission's frame by it and report a reset that never was."""
    times, samples = hover_track(10.0, noise_m=0.005, seed=5)
    cond = _guard(settings)
    for i, (t, row) in enumerate(zip(times, samples, strict=True)):
        if i == 400:
            cond.expect_reset()
        cond.condition(t, tuple(float(v) for v in row))  # type: ignore[arg-type]
    assert cond.resets == [] and cond.offset == (0.0, 0.0, 0.0)


def _fly(
    cond: EstimateConditioner,
    times: list[int],
    samples: np.ndarray,
    counter_after: tuple[int, ...],
) -> None:
    """Every sample through the guard, a counter change after each index in
    ``counter_after`` (ODOMETRY arriving after that LOCAL_POSITION_NED)."""
    for i, (t, row) in enumerate(zip(times, samples, strict=True)):
        cond.condition(t, tuple(float(v) for v in row))  # type: ignore[arg-type]
        if i in counter_after:
            cond.expect_reset()


def test_an_inferred_reset_absorbs_one_counter_change_and_the_next_is_a_new_reset(
    settings: EstimateSettings,
) -> None:
    """EKF2 resets north-east, then 200 ms later down, each with its own counter step."""
    times, samples = hover_track(10.0)
    samples[400:, 0] += 0.5  # inferred from its step
    samples[410:, 2] += 0.06  # inside the gate: only its counter says so
    cond = _guard(settings)
    _fly(cond, times, samples, (402, 412))
    assert [r.source for r in cond.resets] == ["step", "counter"]
    assert cond.resets[1].step_ned[2] == pytest.approx(0.06, abs=0.02)
    assert cond.offset[2] == pytest.approx(0.06, abs=0.02)


def test_after_a_reboot_an_old_lifes_reset_confirms_nothing(settings: EstimateSettings) -> None:
    times, samples = hover_track(10.0)
    samples[400:, 0] += 0.5
    cond = _guard(settings)
    _fly(cond, times, samples, ())
    cond.restart()  # a new time base: time_boot_ms from 1000 again
    again_times, again = hover_track(10.0, seed=1)
    again[400:, 0] += 0.04
    _fly(cond, again_times, again, (402,))
    assert [r.source for r in cond.resets] == ["step", "counter"]
    assert cond.resets[1].step_ned[0] == pytest.approx(0.04, abs=0.015)


def test_a_second_counter_change_keeps_the_reset_the_first_took(
    settings: EstimateSettings,
) -> None:
    """An 8 cm reset two samples after a 4 σ blip of the height: the first change takes the
    reset at the jump; the second (another of EKF2's five counters) finds nothing after it
    and must not go back to the blip, which would undo the reset."""
    times, samples = hover_track(10.0)
    samples[398, 2] += 0.02
    samples[400:, 0] += 0.08
    cond = _guard(settings)
    _fly(cond, times, samples, (402, 403))
    (reset,) = cond.resets
    assert (reset.source, reset.time_boot_ms) == ("counter", times[400])
    assert reset.step_ned[0] == pytest.approx(0.08, abs=0.015)


def test_a_reset_during_a_telemetry_gap_announced_after_the_gap_is_taken(
    settings: EstimateSettings,
) -> None:
    """The counter's ODOMETRY comes after the first LOCAL_POSITION_NED after a 0.8 s gap:
    that sample has no innovation to look back at, and the reset is taken across the gap."""
    times, samples = hover_track(10.0)
    times = [t + (800 if i >= 300 else 0) for i, t in enumerate(times)]
    samples[300:, 0] += 0.6
    cond = _guard(settings)
    _fly(cond, times, samples, (300,))
    (reset,) = cond.resets
    assert (reset.source, reset.time_boot_ms) == ("counter", times[300])
    assert reset.step_ned[0] == pytest.approx(0.6, abs=0.05)


def test_a_new_estimators_counter_from_zero_is_no_reset(settings: EstimateSettings) -> None:
    """PX4 reboots: EKF2's counter starts again at 0; 5 -> 0 is a new life, not a reset."""
    limits = load_controller_config(X650).samples
    state = StateAssembler(1, limits, estimate=settings)
    for k in range(200):
        state.on_local_position(_Position(300_000 + 20 * k, (0.0, 0.0, -1.0, 0.0, 0.0, 0.0)), 0)
    state.on_odometry_reset_counter(_Position(304_000, (0.0,) * 6), 5)
    for k in range(200):  # the new life: time_boot_ms from 1 s, the estimate settling
        z = -1.0 + (0.03 if k >= 100 else 0.0)
        state.on_local_position(_Position(1000 + 20 * k, (0.0, 0.0, z, 0.0, 0.0, 0.0)), 0)
        if k == 100:
            state.on_odometry_reset_counter(_Position(1000 + 20 * k, (0.0,) * 6), 0)
    assert state.reboots == 1
    assert state.estimate is not None and state.estimate.resets == []


def test_a_late_counter_judges_the_jump_against_the_noise_before_it(
    settings: EstimateSettings,
) -> None:
    """A jump just beyond 3 σ, its counter three samples late: the jump's own innovation,
    and the ones after it while the observer takes it in, widen the noise estimate; judged
    against that, the jump would look like noise and the reset would be lost."""
    times, samples = hover_track(10.0)
    samples[400:, 1] += 0.018
    cond = _guard(settings.model_copy(update={"reset_min_step_m": 100.0}))
    _fly(cond, times, samples, (403,))
    (reset,) = cond.resets
    assert (reset.source, reset.time_boot_ms) == ("counter", times[400])
