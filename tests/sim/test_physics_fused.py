"""The plant's fused stepper is the module pipeline, bit for bit.

``Plant._run`` inlines the rate loop, allocator, motor lag, rotor forces and rigid
body into one loop for speed (benchmarks/bench_plant.py), in ``mavdq.sim.physics.kernel``;
both the installed kernel (compiled by mypyc where the build could) and its source run
interpreted are checked. Here a reference stepper composes
the modules themselves (``RateController.update``, ``Allocator.allocate``,
``MotorLag.step``, ``RotorForces.wrench``, ``step_body``, ``Disturbances.step``) in the
order the Plant docstring gives, on a second plant with the same seed, and every state
must come out identical: a single changed rounding anywhere fails the comparison. The
allocator's desaturation and the attitude law, unrolled too, are checked against their
first, loop-and-helper forms the same way.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from mavdq.rotations import Quat, quat_from_euler, quat_normalize
from mavdq.sim.physics import G, MockConfig, Plant, kernel_select
from mavdq.sim.physics.allocation import Allocator
from mavdq.sim.physics.attitude_control import (
    AttitudeController,
    _conj_mul,
    _mul,
    _z_axis,
    quat_between,
)
from mavdq.sim.physics.rigid_body import step_body
from mavdq.sim.physics.sensors import SensorModel

_EPS = 1e-9  # Plant's _TIME_EPS


def _reference_inner_tick(p: Plant) -> None:
    """The inner loop composed of the modules (Plant docstring, step 1)."""
    t = p._k * p.physics_dt + _EPS
    while p._queue and p._queue[0][0] <= t:
        _, p._mode, p._active = p._queue.popleft()
    if not p._armed:
        p._cmd = (0.0, 0.0, 0.0, 0.0)
        return
    s = p._body
    if p._mode == 2:  # torque
        roll, pitch, yaw, thrust = p._active
    else:
        if p._mode == 1:  # attitude
            q_sp, thrust, ff = p._active
            rates_sp = p._att_ctrl.rate_setpoint((s[6], s[7], s[8], s[9]), q_sp, ff)
        else:
            rates_sp = p._active[:3]
            thrust = p._active[3]
        if p._boost_enabled:
            b = p._boost
            cos_tilt = 1.0 - 2.0 * (s[7] * s[7] + s[8] * s[8])
            inverted = min(1.0, max(0.0, b.inverted_gain * cos_tilt))
            boost = 1.0 / min(1.0, max(b.min_cos_tilt, cos_tilt))
            thrust = min(1.0, max(0.0, thrust * inverted * boost))
        roll, pitch, yaw = p._rate_ctrl.update((s[10], s[11], s[12]), rates_sp, p._landed)
    p._cmd, sat = p._alloc.allocate(roll, pitch, yaw, thrust)
    p._rate_ctrl.set_saturation(sat)


def _reference_run(p: Plant, n: int) -> None:
    fn = fe = fd = wn = we = wd = 0.0
    accel = p._accel
    for _ in range(n):
        if p._k % p._decimation == 0:
            _reference_inner_tick(p)
        p._motors = p._lag.step(p._motors, p._cmd)
        thrust, tx, ty, tz = p._forces.wrench(p._motors)
        if p._dist.active:
            fn, fe, fd, wn, we, wd = p._dist.step(p._k * p.physics_dt)
        p._body, an, ae, ad, p._landed = step_body(
            p._body, thrust, tx, ty, tz, fn, fe, fd, wn, we, wd, p._landed,
            p.physics_dt, p._body_params,
        )  # fmt: skip
        accel = (an, ae, ad)
        p._k += 1
    p._accel = accel
    p.t = p._k * p.physics_dt


def _command(plant: Plant, mode: str, i: int) -> None:
    t = plant.t
    if mode == "rate":
        rates = (0.8 * math.sin(3 * t), 0.6 * math.cos(2 * t), 0.5 * math.sin(t))
        plant.set_rate_setpoint(rates, plant.hover_thrust + 0.05 * math.sin(t))
    elif mode == "attitude":
        q = quat_from_euler(0.3 * math.sin(t), 0.2 * math.cos(t), 0.6 * t)
        plant.set_attitude_setpoint(q, plant.hover_thrust, (0.0, 0.0, 0.1))
    elif mode == "torque":
        weight = plant.config.plant.airframe.mass_kg * G
        torque = (0.05 * math.sin(5 * t), 0.04 * math.cos(5 * t), 0.01)
        plant.set_torque_input(torque, weight * (1.0 + 0.05 * math.sin(2 * t)))
    elif mode == "saturating":  # allocator desaturation, anti-windup, falls and touchdowns
        thrust = 0.95 if i % 50 < 25 else 0.05
        plant.set_rate_setpoint((4.0 * math.sin(7 * t), -3.0, 3.0 * math.cos(5 * t)), thrust)
    elif mode == "ground":  # take-offs, touchdowns, disarm and re-arm on the ground
        plant.set_rate_setpoint((0.0, 0.0, 0.3), 0.8 if (i // 40) % 2 == 0 else 0.2)
        if i == 120:
            plant.set_armed(False)
        if i == 140:
            plant.set_armed(True)


# The kernel as installed (mypyc-compiled where the build could compile it) and its
# source run interpreted: both must be the module pipeline, bit for bit.
KERNELS = {
    "installed": kernel_select.KERNEL.run_steps,
    "source": kernel_select.load_source().run_steps,
}


def _pair(cfg: MockConfig, mode: str, kernel: str = "installed") -> tuple[Plant, Plant]:
    plants = (Plant(cfg, seed=5, kernel=KERNELS[kernel]), Plant(cfg, seed=5))
    for p in plants:
        if mode == "ground":
            p.set_armed(True)
        else:
            p.reset(position_ned=(1.0, 2.0, -30.0), yaw=0.3, airborne=True, thrust_for_hover=True)
        if mode == "boost":
            p.set_angle_boost(True)
    return plants


@pytest.mark.parametrize("kernel", list(KERNELS))
@pytest.mark.parametrize("mode", ["rate", "attitude", "torque", "saturating", "ground", "boost"])
@pytest.mark.parametrize("scenario", ["calm", "turbulence", "gust", "motor_loss", "cg_offset"])
def test_fused_stepper_equals_the_module_pipeline(
    mock_config: Callable[[str], MockConfig], scenario: str, mode: str, kernel: str
) -> None:
    fused, reference = _pair(mock_config(scenario), mode, kernel)
    command = "rate" if mode == "boost" else mode
    steps = [1, 4, 5, 2, 3, 7]  # uneven batches: the rate loop's phase moves across calls
    for i in range(160):
        for p in (fused, reference):
            _command(p, command, i)
        n = steps[i % len(steps)]
        fused._run(n)
        _reference_run(reference, n)
        assert fused.true_state() == reference.true_state(), (i, fused.t)
        assert fused.rate_control_integral == reference.rate_control_integral
        assert fused._rate_ctrl.shaped_setpoint == reference._rate_ctrl.shaped_setpoint
    assert fused.t > 1.0


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_the_comparison_can_fail(mock_config: Callable[[str], MockConfig], kernel: str) -> None:
    """One rounding's difference (a gain off by one ulp) is caught by the comparison."""
    fused, reference = _pair(mock_config("calm"), "rate", kernel)
    kp = reference._rate_ctrl._p
    reference._rate_ctrl._p = (math.nextafter(kp[0], 1.0), kp[1], kp[2])
    for i in range(50):
        for p in (fused, reference):
            _command(p, "rate", i)
        fused._run(5)
        _reference_run(reference, 5)
    assert fused.true_state() != reference.true_state()


@pytest.mark.parametrize("scenario", ["default", "noisy"])
def test_measured_state_is_sensor_model_on_the_true_state(
    mock_config: Callable[[str], MockConfig], scenario: str
) -> None:
    cfg = mock_config(scenario)
    plant = Plant(cfg, seed=2)
    plant.reset(position_ned=(0.0, 0.0, -10.0), airborne=True, thrust_for_hover=True)
    # the same seed stream the plant gives its sensors (SeedSequence.spawn: 2nd child)
    sensor_seq = np.random.SeedSequence(2).spawn(3)[1]
    model = SensorModel(cfg.scenario.sensors, np.random.default_rng(sensor_seq))
    for i in range(600):  # past one block of pre-drawn normals
        plant.set_rate_setpoint((0.3 * math.sin(i), 0.2, -0.1), plant.hover_thrust)
        plant.step(0.01)
        assert plant.measured_state() == model.measure(plant.true_state())


@pytest.mark.parametrize("scenario", ["calm", "default", "noisy"])
def test_measured_kinematics_are_measured_states_fields(
    mock_config: Callable[[str], MockConfig], scenario: str
) -> None:
    """The face's per-tick read draws the same noise and gives the same numbers."""
    cfg = mock_config(scenario)
    full, lean = Plant(cfg, seed=3), Plant(cfg, seed=3)
    for i in range(600):
        for p in (full, lean):
            p.set_armed(True)
            p.set_rate_setpoint((0.3 * math.sin(i), 0.2, -0.1), 0.65)
            p.step(0.01)
        s = full.measured_state()
        expected = (s.position_ned, s.velocity_ned, s.quaternion, s.body_rates_frd, s.euler)
        assert lean.measured_kinematics() == expected
        assert lean.landed == s.landed
    assert not full.landed  # it did fly: the comparison covered the airborne case


def _desaturate_reference(
    alloc: Allocator, sp: list[float], roll: float, pitch: float, yaw: float
) -> tuple[tuple[float, ...], tuple[bool, ...]]:
    """PX4 mixAirmodeDisabled + mixYaw, as first written: lists and loops over all motors."""

    def gain(vec: list[float], upper: float) -> float:
        k_min = k_max = 0.0
        for i in range(4):
            if abs(vec[i]) < 0.2:
                continue
            if sp[i] < 0.0:
                k_min, k_max = min(k_min, -sp[i] / vec[i]), max(k_max, -sp[i] / vec[i])
            if sp[i] > upper:
                k = (upper - sp[i]) / vec[i]
                k_min, k_max = min(k_min, k), max(k_max, k)
        return k_min + k_max

    def along(vec: list[float], upper: float, increase_only: bool) -> None:
        g = gain(vec, upper)
        if increase_only and g < 0.0:
            return
        for i in range(4):
            sp[i] += g * vec[i]
        g = 0.5 * gain(vec, upper)
        for i in range(4):
            sp[i] += g * vec[i]

    mix = alloc.mix
    thrust_z = [-row[3] for row in mix]
    along(thrust_z, 1.0, True)
    along([row[0] for row in mix], 1.0, False)
    along([row[1] for row in mix], 1.0, False)
    yaw_vec = [row[2] for row in mix]
    for i in range(4):
        sp[i] += yaw_vec[i] * yaw
    along(yaw_vec, 1.0 + alloc.yaw_margin, False)
    along(thrust_z, 1.0, True)
    u = [min(1.0, max(0.0, v)) for v in sp]
    achieved = [sum(r[i] * u[i] for i in range(4)) for r in alloc.unmix]
    left = [w - a for w, a in zip((roll, pitch, yaw), achieved, strict=True)]
    return tuple(u), tuple([v > 1e-6 for v in left] + [v < -1e-6 for v in left])


def test_desaturation_equals_the_loop_form(mock_config: Callable[[str], MockConfig]) -> None:
    plant_cfg = mock_config("calm").plant
    alloc = Allocator.for_airframe(plant_cfg.airframe, plant_cfg.allocation.yaw_margin)
    rng = np.random.default_rng(7)
    saturated = 0
    for roll, pitch, yaw, thrust in rng.uniform(-1.0, 1.0, (3000, 4)).tolist():
        thrust = 0.5 + thrust * 0.6  # -0.1 .. 1.1
        u, sat = alloc.allocate(roll, pitch, yaw, thrust)
        m = alloc.mix
        sp = [r[0] * roll + r[1] * pitch + r[3] * thrust for r in m]
        in_range = all(0.0 <= v <= 1.0 for v in sp) and all(
            0.0 <= v + r[2] * yaw <= 1.0 for v, r in zip(sp, m, strict=True)
        )
        if in_range:
            continue
        saturated += 1
        assert (u, sat) == _desaturate_reference(alloc, sp, roll, pitch, yaw)
    assert saturated > 1000


def _rate_setpoint_reference(
    ctrl: AttitudeController, q: Quat, q_sp: Quat, ff: tuple[float, float, float]
) -> tuple[float, float, float]:
    """PX4's AttitudeControl::update as first written, from the quaternion helpers."""
    qd_red = quat_between(_z_axis(q), _z_axis(q_sp))
    if abs(qd_red[1]) > 1.0 - 1e-5 or abs(qd_red[2]) > 1.0 - 1e-5:
        qd_red = q_sp
    else:
        qd_red = _mul(qd_red, q)
    mw, _, _, mz = _conj_mul(qd_red, q_sp)
    if mw < 0.0:
        mw, mz = -mw, -mz
    mw, mz = min(1.0, mw), max(-1.0, min(1.0, mz))
    yw = ctrl._yaw_weight
    yaw_part = (math.cos(yw * math.acos(mw)), 0.0, 0.0, math.sin(yw * math.asin(mz)))
    ew, ex, ey, ez = _conj_mul(q, _mul(qd_red, yaw_part))
    s = 2.0 if ew >= 0.0 else -2.0
    gains = (ctrl._kp, ctrl._kq, ctrl._kr)
    out = [s * e * k + f for e, k, f in zip((ex, ey, ez), gains, ff, strict=True)]
    return tuple(max(-lim, min(lim, v)) for v, lim in zip(out, ctrl._lim, strict=True))  # type: ignore[return-value]


def test_attitude_control_equals_the_helper_form(mock_config: Callable[[str], MockConfig]) -> None:
    ctrl = AttitudeController(mock_config("calm").plant.attitude_control)
    rng = np.random.default_rng(11)
    pairs: list[tuple[Quat, Quat]] = []
    for _ in range(1500):
        q = quat_normalize(tuple(rng.normal(size=4).tolist()))  # type: ignore[arg-type]
        near = np.array(q) + rng.normal(scale=0.05, size=4)
        pairs.append((q, quat_normalize(tuple(near.tolist()))))  # type: ignore[arg-type]
        pairs.append((q, quat_normalize(tuple(rng.normal(size=4).tolist()))))  # type: ignore[arg-type]
    for yaw in np.linspace(-3.0, 3.0, 25).tolist():  # thrust axes opposite, or nearly
        for roll, pitch in ((math.pi, 0.0), (0.0, math.pi), (math.pi - 1e-7, 0.0)):
            pairs.append((quat_from_euler(0.0, 0.0, yaw), quat_from_euler(roll, pitch, yaw)))
    branches = set()
    for q, q_sp in pairs:
        ff = (0.1, -0.2, 0.05)
        assert ctrl.rate_setpoint(q, q_sp, ff) == _rate_setpoint_reference(ctrl, q, q_sp, ff)
        red = quat_between(_z_axis(q), _z_axis(q_sp))
        branches.add(abs(red[1]) > 1.0 - 1e-5 or abs(red[2]) > 1.0 - 1e-5)
    assert branches == {True, False}  # both of PX4's cases were compared
