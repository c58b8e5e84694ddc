"""The whole plant: hover, sign conventions, inputs, disturbances, determinism."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from mavdq.rotations import quat_from_euler, quat_multiply, quat_to_rotation_vector
from mavdq.sim.physics import G, MockConfig, Plant


def _run(plant: Plant, duration: float) -> None:
    plant.advance_to(plant.t + duration)


def test_true_hover_thrust_is_x500_figure(mock_config: Callable[[str], MockConfig]) -> None:
    plant = Plant(mock_config("default"))
    # DESIGN §7: the x500 hovers at about 0.57 of full thrust ...
    assert plant.hover_thrust == pytest.approx(0.57, abs=0.01)
    # ... and the autopilot's parameter says otherwise (the compensator must absorb it).
    assert abs(plant.reported_hover_thrust - plant.hover_thrust) > 0.01


def test_hover_thrust_holds_altitude(hovering_plant: Callable[..., Plant]) -> None:
    plant = hovering_plant("calm")
    _run(plant, 5.0)
    s = plant.true_state()
    assert s.position_ned[2] == pytest.approx(-20.0, abs=1e-3)
    assert max(abs(v) for v in s.velocity_ned) < 1e-3
    assert not s.landed


@pytest.mark.parametrize("delta", [-0.03, 0.03])
def test_off_hover_thrust_climbs_or_sinks(
    hovering_plant: Callable[..., Plant], delta: float
) -> None:
    plant = hovering_plant("calm")
    plant.set_rate_setpoint((0.0, 0.0, 0.0), plant.hover_thrust + delta)
    _run(plant, 1.0)
    vd = plant.true_state().velocity_ned[2]
    # u_4 = thrust - hover gives a vertical acceleration of g·u_4/T_hover, up for u_4 > 0.
    expected_acc = -G * delta / plant.hover_thrust
    assert math.copysign(1.0, vd) == math.copysign(1.0, expected_acc)
    assert abs(vd) == pytest.approx(abs(expected_acc) * 1.0, rel=0.15)


@pytest.mark.parametrize(
    ("axis", "euler_index", "name"),
    [(0, 0, "roll right"), (1, 1, "nose up"), (2, 2, "nose right")],
)
def test_positive_rate_turns_the_right_way(
    hovering_plant: Callable[..., Plant], axis: int, euler_index: int, name: str
) -> None:
    plant = hovering_plant("calm")
    rates = [0.0, 0.0, 0.0]
    rates[axis] = 0.5
    plant.set_rate_setpoint((rates[0], rates[1], rates[2]), plant.hover_thrust)
    _run(plant, 0.5)
    s = plant.true_state()
    assert s.body_rates_frd[axis] > 0.3, name
    assert s.euler[euler_index] > 0.05, name
    others = [i for i in range(3) if i != euler_index]
    assert all(abs(s.euler[i]) < 0.02 for i in others), name


def test_roll_right_moves_east_and_nose_down_moves_north(
    hovering_plant: Callable[..., Plant],
) -> None:
    for rates, index in (((0.4, 0.0, 0.0), 1), ((0.0, -0.4, 0.0), 0)):
        plant = hovering_plant("calm")
        plant.set_rate_setpoint(rates, plant.hover_thrust)
        _run(plant, 0.3)
        plant.set_rate_setpoint((0.0, 0.0, 0.0), plant.hover_thrust)
        _run(plant, 1.0)
        assert plant.true_state().velocity_ned[index] > 0.2


def test_attitude_setpoint_is_reached(hovering_plant: Callable[..., Plant]) -> None:
    plant = hovering_plant("calm")
    target = quat_from_euler(math.radians(8.0), math.radians(-5.0), math.radians(30.0))
    plant.set_attitude_setpoint(target, plant.hover_thrust)
    _run(plant, 4.0)
    q = plant.true_state().quaternion
    err = quat_to_rotation_vector(quat_multiply((q[0], -q[1], -q[2], -q[3]), target))
    assert math.degrees(math.sqrt(sum(e * e for e in err))) < 0.5


def test_torque_input_gives_torque_over_inertia(
    hovering_plant: Callable[..., Plant], mock_config: Callable[[str], MockConfig]
) -> None:
    af = mock_config("calm").plant.airframe
    weight = af.mass_kg * G
    for axis, torque in ((0, 0.08), (1, -0.06), (2, 0.03)):
        plant = hovering_plant("calm")
        tau = [0.0, 0.0, 0.0]
        tau[axis] = torque
        plant.set_torque_input((tau[0], tau[1], tau[2]), weight)
        _run(plant, 0.2)  # motors settled (τ_up 12.5 ms, τ_down 25 ms)
        w0 = plant.true_state().body_rates_frd[axis]
        _run(plant, 0.1)
        w1 = plant.true_state().body_rates_frd[axis]
        inertia = af.inertia_kg_m2[axis]
        assert (w1 - w0) / 0.1 == pytest.approx(torque / inertia, rel=0.02)


def test_torque_input_saturates_at_the_motors(hovering_plant: Callable[..., Plant]) -> None:
    plant = hovering_plant("calm")
    plant.set_torque_input((50.0, 0.0, 0.0), 0.0)  # far beyond what 4 rotors can give
    _run(plant, 0.05)
    cmds = plant.true_state().motor_commands
    assert all(0.0 <= c <= 1.0 for c in cmds)


def test_disarmed_motors_stop(hovering_plant: Callable[..., Plant]) -> None:
    plant = hovering_plant("calm")
    plant.set_armed(False)
    _run(plant, 0.5)
    s = plant.true_state()
    assert s.motor_commands == (0.0, 0.0, 0.0, 0.0)
    assert max(s.motor_outputs) < 1e-4
    assert s.velocity_ned[2] > 2.0  # falling


def test_takes_off_from_the_ground_only_above_hover(
    mock_config: Callable[[str], MockConfig],
) -> None:
    plant = Plant(mock_config("calm"))
    plant.set_armed(True)
    plant.set_rate_setpoint((0.0, 0.0, 0.0), plant.hover_thrust - 0.05)
    _run(plant, 1.0)
    assert plant.true_state().landed and plant.true_state().position_ned[2] == 0.0
    plant.set_rate_setpoint((0.0, 0.0, 0.0), plant.hover_thrust + 0.1)
    _run(plant, 1.0)
    s = plant.true_state()
    assert not s.landed and s.position_ned[2] < -0.3
    plant.set_rate_setpoint((0.0, 0.0, 0.0), plant.hover_thrust - 0.1)
    _run(plant, 4.0)
    s = plant.true_state()
    assert s.landed and s.position_ned[2] == 0.0 and s.velocity_ned == (0.0, 0.0, 0.0)


def test_setpoint_is_applied_after_the_transport_delay(
    hovering_plant: Callable[..., Plant], mock_config: Callable[[str], MockConfig]
) -> None:
    delay = mock_config("calm").plant.inner_loop.setpoint_delay_s
    plant = hovering_plant("calm")
    t0 = plant.t
    plant.set_rate_setpoint((1.0, 0.0, 0.0), plant.hover_thrust)
    _run(plant, delay - 0.004)
    assert plant.true_state().motor_commands[0] == pytest.approx(plant.hover_thrust, abs=1e-9)
    plant.advance_to(t0 + delay + plant.rate_loop_dt + 1e-9)
    assert plant.true_state().motor_commands[0] < plant.hover_thrust - 0.01  # roll right: FR down


def test_constant_wind_force_accelerates_as_f_over_m(
    hovering_plant: Callable[..., Plant], mock_config: Callable[[str], MockConfig]
) -> None:
    cfg = mock_config("wind")
    fn, fe, _ = cfg.scenario.wind.force_ned_n
    mass = cfg.plant.airframe.mass_kg
    plant = hovering_plant("wind")
    _run(plant, 0.5)
    v = plant.true_state().velocity_ned
    # Drag is small at these speeds: v ≈ F/m · t, a few % below.
    assert v[0] == pytest.approx(fn / mass * 0.5, rel=0.05)
    assert v[1] == pytest.approx(fe / mass * 0.5, rel=0.05)
    # ...and drifts towards the drag-limited speed F / D.
    _run(plant, 30.0)
    drag = cfg.plant.airframe.linear_drag_n_per_m_s
    v = plant.true_state().velocity_ned
    assert v[0] == pytest.approx(fn / drag[0], rel=0.05)


def test_gust_is_a_one_cosine_pulse(mock_config: Callable[[str], MockConfig]) -> None:
    cfg = mock_config("gust")
    g = cfg.scenario.gust
    assert g is not None
    plant = Plant(cfg)
    plant.reset(position_ned=(0.0, 0.0, -50.0), airborne=True, thrust_for_hover=True)
    plant.set_rate_setpoint((0.0, 0.0, 0.0), plant.hover_thrust)
    plant.advance_to(g.start_s)
    assert abs(plant.true_state().velocity_ned[1]) < 1e-6
    plant.advance_to(g.start_s + g.duration_s)
    # ∫ F_peak (1 - cos)/2 dt = F_peak T / 2 of impulse, less a little drag.
    expected = g.peak_force_ned_n[1] * g.duration_s / 2.0 / cfg.plant.airframe.mass_kg
    assert plant.true_state().velocity_ned[1] == pytest.approx(expected, rel=0.1)


def test_turbulence_moves_the_vehicle_with_the_configured_spread(
    hovering_plant: Callable[..., Plant],
) -> None:
    plant = hovering_plant("turbulence")
    winds = []
    for _ in range(200):
        _run(plant, 0.05)
        winds.append(plant.turbulence_velocity_ned)
    w = np.array(winds)
    assert 0.3 < float(w[:, 0].std()) < 4.0  # sigma 1.5 m/s, correlated over 6 s: loose
    assert abs(plant.true_state().velocity_ned[0]) + abs(plant.true_state().velocity_ned[1]) > 0.01


def test_mass_error_changes_hover_thrust(
    mock_config: Callable[[str], MockConfig], hovering_plant: Callable[..., Plant]
) -> None:
    nominal = Plant(mock_config("calm")).hover_thrust
    cfg = mock_config("mass_error")
    heavy = Plant(cfg)
    assert heavy.hover_thrust == pytest.approx(nominal * cfg.scenario.model_error.mass_factor)
    # The heavier plant sinks on the nominal hover thrust, and holds on its own.
    plant = hovering_plant("mass_error")
    plant.set_rate_setpoint((0.0, 0.0, 0.0), nominal)
    _run(plant, 1.0)
    assert plant.true_state().velocity_ned[2] > 0.5
    plant = hovering_plant("mass_error")
    _run(plant, 2.0)
    assert abs(plant.true_state().velocity_ned[2]) < 1e-3


def test_cg_offset_is_trimmed_by_the_rate_loop_integral(
    hovering_plant: Callable[..., Plant],
) -> None:
    plant = hovering_plant("cg_offset")  # CG forward: thrust pitches the nose down
    _run(plant, 0.3)
    assert plant.true_state().body_rates_frd[1] < -0.01
    _run(plant, 5.0)
    s = plant.true_state()
    assert abs(s.body_rates_frd[1]) < 0.01
    assert plant.rate_control_integral[1] > 0.01  # holds the nose up


def test_motor_loss_needs_more_from_that_motor(hovering_plant: Callable[..., Plant]) -> None:
    plant = hovering_plant("motor_loss")
    _run(plant, 5.0)
    s = plant.true_state()
    assert max(abs(r) for r in s.body_rates_frd) < 0.02
    cmds = s.motor_commands
    assert cmds[0] > max(cmds[1], cmds[2], cmds[3]) + 0.02


def test_angle_boost_scales_thrust_by_tilt(hovering_plant: Callable[..., Plant]) -> None:
    plant = hovering_plant("calm")
    tilt = math.radians(20.0)
    plant.set_attitude_setpoint(quat_from_euler(tilt, 0.0, 0.0), plant.hover_thrust)
    _run(plant, 2.0)
    plain = sum(plant.true_state().motor_commands) / 4.0
    plant.set_angle_boost(True)
    _run(plant, 0.1)
    boosted = sum(plant.true_state().motor_commands) / 4.0
    roll = plant.true_state().euler[0]
    assert boosted / plain == pytest.approx(1.0 / math.cos(roll), rel=0.01)


@pytest.mark.parametrize("scenario", ["calm", "default", "turbulence", "noisy"])
def test_deterministic_for_a_seed(hovering_plant: Callable[..., Plant], scenario: str) -> None:
    def fly(seed: int) -> list[tuple[float, ...]]:
        plant = hovering_plant(scenario, seed=seed)
        out = []
        for i in range(40):
            plant.set_rate_setpoint((0.2 * math.sin(i), 0.1, -0.1), plant.hover_thrust + 0.01)
            _run(plant, 0.05)
            m = plant.measured_state()
            out.append((*m.position_ned, *m.quaternion, *m.body_rates_frd, *m.motor_commands))
        return out

    first, again = fly(7), fly(7)
    assert first == again
    if scenario in ("turbulence", "noisy"):  # the seed really drives the randomness
        assert fly(8) != first


def test_sensor_noise_has_the_configured_spread(
    hovering_plant: Callable[..., Plant], mock_config: Callable[[str], MockConfig]
) -> None:
    sensors = mock_config("noisy").scenario.sensors
    plant = hovering_plant("noisy")
    truth = plant.true_state()
    samples = np.array([plant.measured_state().position_ned for _ in range(2000)])
    err = samples - np.array(truth.position_ned)
    assert err.mean(axis=0) == pytest.approx(sensors.position_bias_m, abs=0.01)
    assert err.std(axis=0) == pytest.approx([sensors.position_noise_m] * 3, rel=0.1)
    calm = hovering_plant("calm")
    assert calm.measured_state() == calm.true_state()


def test_advance_to_steps_on_the_physics_grid(hovering_plant: Callable[..., Plant]) -> None:
    plant = hovering_plant("calm")
    t0 = plant.t
    plant.advance_to(t0 + 0.0105)  # not a whole number of 2 ms steps
    assert plant.t == pytest.approx(t0 + 0.010)
    plant.step(0.01)
    assert plant.t == pytest.approx(t0 + 0.020)


def test_reading_sensors_does_not_change_the_trajectory(
    mock_config: Callable[[str], MockConfig],
) -> None:
    turbulent = mock_config("turbulence")
    noisy_sensors = mock_config("noisy").scenario.sensors
    cfg = turbulent.model_copy(
        update={"scenario": turbulent.scenario.model_copy(update={"sensors": noisy_sensors})}
    )

    def fly(read_every_step: bool) -> tuple[float, ...]:
        plant = Plant(cfg, seed=3)
        plant.reset(position_ned=(0.0, 0.0, -20.0), airborne=True, thrust_for_hover=True)
        for _ in range(200):
            plant.step(0.01)
            if read_every_step:
                plant.measured_state()
        s = plant.true_state()
        return (*s.position_ned, *s.quaternion)

    assert fly(True) == fly(False)
