"""The mock's navigation-estimate errors (scenario ``estimator``): a wandering position, an
independent velocity error, resets that move the estimate and not the vehicle; and
scenario events timed from the first arming."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from mavdq.sim.physics import MockConfig, Plant


def _errors(plant: Plant, seconds: float, rate_hz: float = 50.0) -> tuple[np.ndarray, ...]:
    """Measured minus true position and velocity, and the measured ones, at ``rate_hz``."""
    dp, dv, p, v = [], [], [], []
    for _ in range(int(seconds * rate_hz)):
        plant.advance_to(plant.t + 1.0 / rate_hz)
        true, measured = plant.true_state(), plant.measured_state()
        dp.append(np.subtract(measured.position_ned, true.position_ned))
        dv.append(np.subtract(measured.velocity_ned, true.velocity_ned))
        p.append(measured.position_ned)
        v.append(measured.velocity_ned)
    return np.array(dp), np.array(dv), np.array(p), np.array(v)


def test_the_estimate_wanders_and_disagrees_with_its_own_velocity(
    hovering_plant: Callable[..., Plant], mock_config: Callable[[str], MockConfig]
) -> None:
    est = mock_config("estimator").scenario.estimator
    assert est is not None
    plant = hovering_plant("estimator", seed=4)
    t0 = plant.t
    dp, dv, p, v = _errors(plant, 400.0)
    # the resets' steps stay (the EKF snapped to another fix); what is left is the wander
    assert plant.estimator is not None
    times = t0 + np.arange(1, len(dp) + 1) / 50.0
    steps = np.zeros((len(dp), 2))
    for t, step in plant.estimator.reset_log:
        steps[times >= t - 1e-9] += step[:2]
    wander = dp[:, :2] - steps
    assert 0.5 * est.position_wander_m < wander.std(axis=0).min()
    assert wander.std(axis=0).max() < 2.0 * est.position_wander_m
    assert dv[:, :2].std(axis=0) == pytest.approx([est.velocity_error_m_s] * 2, rel=0.3)
    assert np.abs(dp[:, 2]).max() < 0.1  # no vertical wander (the default noise only)
    # not the integral of its own velocity, resets aside: over 25 s they part by decimetres
    window = 25 * 50
    p_smooth = p[:, :2] - steps
    drifts = [
        (p_smooth[k + window] - p_smooth[k]) - v[k : k + window, :2].sum(axis=0) / 50.0
        for k in range(0, len(p) - window, window)
    ]
    drift = np.array(drifts)
    assert np.abs(drift).max() > 0.1
    # each error is independent of the other: no correlation to speak of
    corr = np.corrcoef(np.diff(dp[:, 0]), dv[1:, 0])[0, 1]
    assert abs(corr) < 0.2


def test_random_resets_step_the_estimate_within_the_configured_range(
    hovering_plant: Callable[..., Plant], mock_config: Callable[[str], MockConfig]
) -> None:
    est = mock_config("estimator").scenario.estimator
    assert est is not None
    plant = hovering_plant("estimator", seed=1)
    _errors(plant, 300.0, rate_hz=20.0)
    errors = plant.estimator
    assert errors is not None
    # 300 s at a mean interval of 15 s: 20 expected, Poisson
    assert 8 <= errors.resets <= 35
    low, high = est.reset_step_m
    for _t, step in errors.reset_log:
        assert low - 1e-9 <= float(np.hypot(step[0], step[1])) <= high + 1e-9


def test_a_scheduled_reset_moves_the_estimate_not_the_vehicle(
    mock_config: Callable[[str], MockConfig],
) -> None:
    cfg = mock_config("estimator_reset")
    est = cfg.scenario.estimator
    assert est is not None
    (reset,) = est.scheduled
    plant = Plant(cfg)
    plant.advance_to(5.0)  # on the ground, disarmed: no time base yet
    plant.set_armed(True)
    armed_at = plant.t
    plant.advance_to(armed_at + reset.at_s - 0.05)
    before = np.subtract(plant.measured_state().position_ned, plant.true_state().position_ned)
    true_before = plant.true_state().position_ned
    plant.advance_to(armed_at + reset.at_s + 0.05)
    after = np.subtract(plant.measured_state().position_ned, plant.true_state().position_ned)
    assert after - before == pytest.approx(reset.step_m, abs=0.02)
    assert np.subtract(plant.true_state().position_ned, true_before) == pytest.approx(
        [0.0, 0.0, 0.0], abs=1e-6
    )
    assert plant.estimator is not None and plant.estimator.resets == 1


def test_the_same_seed_gives_the_same_estimate(hovering_plant: Callable[..., Plant]) -> None:
    a, b = hovering_plant("estimator", seed=9), hovering_plant("estimator", seed=9)
    assert np.array_equal(_errors(a, 20.0)[2], _errors(b, 20.0)[2])
    c = hovering_plant("estimator", seed=10)
    assert not np.array_equal(_errors(a, 5.0)[2], _errors(c, 5.0)[2])


def test_a_gust_waits_for_the_first_arming(mock_config: Callable[[str], MockConfig]) -> None:
    """Timed from boot, the gust blew while `fly` was still in its preflight."""
    cfg = mock_config("gust")
    g = cfg.scenario.gust
    assert g is not None and g.time_base == "armed"
    plant = Plant(cfg)
    plant.reset(position_ned=(0.0, 0.0, -50.0), airborne=False)
    plant.advance_to(g.start_s + g.duration_s + 5.0)  # long past start_s after boot
    assert plant.true_state().velocity_ned == (0.0, 0.0, 0.0)
    assert abs(plant._dist.force_at(plant.t)[1]) == 0.0
    plant.set_armed(True)
    armed_at = plant.t
    peak = armed_at + g.start_s + g.duration_s / 2
    assert plant._dist.force_at(peak)[1] == pytest.approx(g.peak_force_ned_n[1])
    assert plant._dist.force_at(armed_at + g.start_s - 0.01)[1] == 0.0
