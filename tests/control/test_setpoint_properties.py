"""Properties of ``DecoupledController.update`` over random states and references.

Whatever the state and the reference, finite ones within sane ranges or extreme ones
up to the ``samples:`` limits, every setpoint is finite and respects the config's
body-rate, tilt, thrust and vertical-speed limits; a non-finite input is refused
with ValueError and leaves the controller as it was.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import math
from math import cos, radians
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flight_harness import PointQuad
from mavdq.config import ControllerConfig, load_controller_config
from mavdq.control.channel import ChannelStatus
from mavdq.control.decoupled import DecoupledController
from mavdq.control.frames import body_rates_from_euler, euler_rates
from mavdq.control.types import RateSetpoint, Reference, TorqueSetpoint, VehicleState
from mavdq.model.channel_model import GRAVITY

PROFILE = settings.get_profile("mavdq-safety")
CONFIGS = ("x650.yaml", "paper-table1.yaml", "paper-table1-kz-redesigned.yaml")
TOL = 1e-9


CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs"
LOADED: dict[str, ControllerConfig] = {
    name: load_controller_config(CONFIG_DIR / name) for name in CONFIGS
}


@functools.cache
def _built(config_name: str, tilt_compensation: bool | None) -> DecoupledController:
    kwargs = {} if tilt_compensation is None else {"tilt_compensation": tilt_compensation}
    return DecoupledController(LOADED[config_name], **kwargs)


def fresh_controller(
    config_name: str, tilt_compensation: bool | None = None
) -> DecoupledController:
    """A new controller, as ``DecoupledController(config)`` builds it: a copy of one built
    once, so that each example does not pay for the discretisation again."""
    return copy.deepcopy(_built(config_name, tilt_compensation))


def _vec(bound: float) -> st.SearchStrategy[tuple[float, float, float]]:
    f = st.floats(-bound, bound, allow_nan=False, allow_infinity=False)
    return st.tuples(f, f, f)


def states(
    position: float, speed: float, angle: float, rate: float
) -> st.SearchStrategy[VehicleState]:
    return st.builds(VehicleState, _vec(position), _vec(speed), _vec(angle), _vec(rate))


def references(scale: float) -> st.SearchStrategy[Reference]:
    f = st.floats(-math.pi, math.pi)
    return st.builds(
        Reference,
        position=_vec(scale),
        velocity=_vec(scale / 10),
        acceleration=_vec(scale / 10),
        jerk=_vec(scale / 10),
        snap=_vec(scale / 10),
        yaw=f,
        yaw_rate=st.floats(-scale / 10, scale / 10),
        yaw_accel=st.floats(-scale / 10, scale / 10),
    )


# Sane: what a flying X650 reports. Extreme: anything the sample filter still lets
# through (configs' samples: 10 km, 100 m/s, 180°, 2000 °/s) against far references.
SANE = st.tuples(states(50.0, 10.0, 1.0, 5.0), references(50.0))
EXTREME = st.tuples(states(10_000.0, 100.0, math.pi, radians(2000.0)), references(1e5))
TICKS = st.lists(st.one_of(SANE, EXTREME), min_size=1, max_size=12)


def _check_rate_setpoint(
    controller: DecoupledController, state: VehicleState, sp: RateSetpoint
) -> None:
    config = controller.config
    limits = config.limits
    values = (*sp.body_rates, sp.thrust)
    assert all(math.isfinite(v) for v in values), sp
    rp, yr = radians(limits.roll_pitch_rate_dps), radians(limits.yaw_rate_dps)
    p, q, r = sp.body_rates
    assert abs(p) <= rp + TOL and abs(q) <= rp + TOL and abs(r) <= yr + TOL, sp
    assert limits.thrust_min - TOL <= sp.thrust <= limits.thrust_max + TOL, sp

    # What is sent is what the channels applied: their u (channel units: θ_ch = −θ,
    # φ_ch = φ) mapped to body rates. Where the mapping passed a body-rate limit, the
    # clamp's cut is in the applied u, so the compensators advance on what was sent.
    roll, pitch, _ = state.euler
    applied = {ch: controller.channels[ch].status for ch in ("x", "y", "yaw")}
    mapped = body_rates_from_euler((applied["y"].u, -applied["x"].u, applied["yaw"].u), roll, pitch)
    assert all(abs(a - b) <= 1e-9 for a, b in zip(mapped, sp.body_rates, strict=True)), (
        mapped,
        sp.body_rates,
    )

    # Tilt: each angle channel's command is held to gain·(±limit − angle), so beyond the
    # limit it pulls back toward it; unless a body rate was cut, which mixes the channels.
    clamped = abs(p) >= rp - TOL or abs(q) >= rp - TOL or abs(r) >= yr - TOL
    tilt, gain = radians(limits.tilt_deg), limits.tilt_rate_gain
    box = {}
    for channel, angle in (("x", -pitch), ("y", roll)) if not clamped else ():
        u = applied[channel].u
        upper = min(rp, max(-rp, gain * (tilt - angle)))
        lower = max(-rp, min(rp, gain * (-tilt - angle)))
        box[channel] = (lower, upper)
        assert lower - TOL <= u <= upper + TOL, (channel, angle, u)
        if angle > tilt:
            assert u < 0.0, (channel, angle, u)
        if angle < -tilt:
            assert u > 0.0, (channel, angle, u)

    # And the vehicle's tilt T (cos T = cos φ cos θ), not each angle alone: its rate
    # ∇T·(θ_ch', φ') is held to gain·(limit − T), at least −rate, so a diagonal beyond the
    # limit pulls back too; as far as each channel's own bounds (which win) allow.
    cos_t = cos(roll) * cos(pitch)
    if not clamped and cos_t < 1.0 - 1e-9:
        sin_t = math.sqrt(1.0 - cos_t * cos_t)
        g_x, g_y = cos(roll) * math.sin(-pitch) / sin_t, math.sin(roll) * cos(pitch) / sin_t
        t_dot = g_x * applied["x"].u + g_y * applied["y"].u
        (lo_x, hi_x), (lo_y, hi_y) = box["x"], box["y"]
        least = min(g_x * lo_x, g_x * hi_x) + min(g_y * lo_y, g_y * hi_y)
        rule = max(-rp, gain * (tilt - math.acos(cos_t)))
        bound = max(rule, least)
        assert t_dot <= bound + 1e-6, (roll, pitch, t_dot, bound)
        # Where the rule cut the channels' own commands, it cut no more than it needed to.
        commanded = _commanded(applied["x"], lo_x, hi_x), _commanded(applied["y"], lo_y, hi_y)
        if g_x * commanded[0] + g_y * commanded[1] > rule + 1e-6:
            assert t_dot >= bound - 1e-6, (roll, pitch, t_dot, bound)

    # Vertical speed: the acceleration the thrust asks for, b_z·(T·tilt − T_hover).
    hover = config.channels.z.model.hover_thrust
    b_z = GRAVITY / hover
    used = _tilt_used(controller, state)
    _check_vertical(
        controller,
        state,
        accel=b_z * (sp.thrust * used - hover),
        floor=b_z * (limits.thrust_min * used - hover),
        ceiling=b_z * (limits.thrust_max * used - hover),
    )


def _commanded(status: ChannelStatus, lower: float, upper: float) -> float:
    """The channel's own command within its own bounds, before any rule that mixes the
    channels cut it (the sum in the channel's order)."""
    command = status.u_N + status.u_R + status.u_ff
    return upper if command > upper else (lower if command < lower else command)


def _tilt_used(controller: DecoupledController, state: VehicleState) -> float:
    """The share of thrust the controller counted as vertical (DESIGN §2)."""
    roll, pitch, _ = state.euler
    tilt = cos(roll) * cos(pitch) if controller.tilt_compensation else 1.0
    return max(tilt, cos(radians(controller.config.limits.tilt_deg)) ** 2)


def _check_vertical(
    controller: DecoupledController,
    state: VehicleState,
    *,
    accel: float,
    floor: float,
    ceiling: float,
) -> None:
    """At most gain·(climb limit − climb), at least gain·(−descent limit − climb), unless the
    thrust range [floor, ceiling] itself forbids it; so beyond a limit it pulls back.

    The acceleration meant is the one the vehicle gets: ``accel`` less what the height
    compensator adds to cancel the disturbance (``b_z`` times the controller's
    ``height_limit_shift``), so that a heavy vehicle is held to a light one's speeds."""
    cancelled = controller.models["z"].b[0] * controller.height_limit_shift
    accel, floor, ceiling = accel - cancelled, floor - cancelled, ceiling - cancelled
    limits = controller.config.limits
    climb = -state.velocity_ned[2]
    gain = limits.vertical_speed_gain
    most = gain * (limits.climb_speed_max_m_s - climb)
    least = gain * (-limits.descent_speed_max_m_s - climb)
    tol = 1e-6 * (1.0 + abs(accel))
    assert accel <= max(most, floor) + tol, (climb, accel, most, floor)
    assert accel >= min(least, ceiling) - tol, (climb, accel, least, ceiling)
    if climb > limits.climb_speed_max_m_s:
        assert accel <= max(0.0, floor) + tol, (climb, accel)
    if -climb > limits.descent_speed_max_m_s:
        assert accel >= min(0.0, ceiling) - tol, (climb, accel)


def _check_torque_setpoint(
    controller: DecoupledController, state: VehicleState, sp: TorqueSetpoint
) -> None:
    config = controller.config
    limits = config.limits
    out = config.torque_output
    values = (*sp.torque_frd, sp.thrust_n)
    assert all(math.isfinite(v) for v in values), sp
    assert limits.thrust_min_n * (1 - 1e-9) - TOL <= sp.thrust_n
    assert sp.thrust_n <= limits.thrust_max_n * (1 + 1e-9) + TOL, sp
    # Each Euler acceleration is within angular_accel_max; the body axes mix at most two.
    for torque, inertia in zip(sp.torque_frd, out.inertia_kg_m2, strict=True):
        assert abs(torque) <= 2.0 * inertia * limits.angular_accel_max + TOL, sp
    # Tilt: the angle may turn toward the limit at gain·(limit − angle) at most, and the
    # acceleration is held to accel_gain·(that rate − rate); beyond the limit and still
    # turning out, it pulls back (channel units: θ_ch = −θ, φ_ch = φ).
    roll, pitch, _ = state.euler
    roll_dot, pitch_dot, _ = euler_rates(state.body_rates, roll, pitch)
    tilt, k_angle, k_rate = radians(limits.tilt_deg), limits.tilt_rate_gain, limits.tilt_accel_gain
    for channel, angle, rate in (("x", -pitch, -pitch_dot), ("y", roll, roll_dot)):
        accel = controller.models[channel].b[1] * controller.channels[channel].status.u
        upper = k_rate * (k_angle * (tilt - angle) - rate)
        lower = k_rate * (k_angle * (-tilt - angle) - rate)
        tol = 1e-9 * (1.0 + abs(accel))
        assert accel <= max(upper, -limits.angular_accel_max) + tol, (channel, angle, rate, accel)
        assert accel >= min(lower, limits.angular_accel_max) - tol, (channel, angle, rate, accel)
        if angle > tilt and rate >= 0.0:
            assert accel < 0.0, (channel, angle, rate, accel)
        if angle < -tilt and rate <= 0.0:
            assert accel > 0.0, (channel, angle, rate, accel)
    # And the vehicle's tilt T: its acceleration ∇T·(θ_ch'', φ'') is held to
    # accel_gain·(gain·(limit − T) − T'), at least −angular_accel_max, as far as each
    # channel's own bounds (which win) allow.
    cos_t = cos(roll) * cos(pitch)
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
    if sin_t >= 1e-9:  # neither level nor upside down: T has a direction
        most = limits.angular_accel_max
        g_x, g_y = cos(roll) * math.sin(-pitch) / sin_t, math.sin(roll) * cos(pitch) / sin_t
        t_dot = g_x * -pitch_dot + g_y * roll_dot
        b2 = [controller.models[ch].b[1] for ch in "xy"]
        statuses = [controller.channels[ch].status for ch in "xy"]
        t_ddot = g_x * b2[0] * statuses[0].u + g_y * b2[1] * statuses[1].u
        least = t_cmd = 0.0
        for g, angle, rate, b, status in zip(
            (g_x, g_y), (-pitch, roll), (-pitch_dot, roll_dot), b2, statuses, strict=True
        ):
            upper = min(most, max(-most, k_rate * (k_angle * (tilt - angle) - rate)))
            lower = max(-most, min(most, k_rate * (k_angle * (-tilt - angle) - rate)))
            least += min(g * lower, g * upper)
            t_cmd += g * b * _commanded(status, lower / b, upper / b)
        rule = max(-most, k_rate * (k_angle * (tilt - math.acos(cos_t)) - t_dot))
        bound = max(rule, least)
        tol = 1e-9 * (1.0 + abs(t_ddot) + abs(bound))
        assert t_ddot <= bound + tol, (roll, pitch, t_ddot, bound)
        # Where the rule cut the channels' own commands, it cut no more than it needed to.
        if t_cmd > rule + tol:
            assert t_ddot >= bound - tol, (roll, pitch, t_ddot, bound)
    used = _tilt_used(controller, state)
    mass = out.mass_kg
    _check_vertical(
        controller,
        state,
        accel=sp.thrust_n * used / mass - GRAVITY,
        floor=limits.thrust_min_n * used / mass - GRAVITY,
        ceiling=limits.thrust_max_n * used / mass - GRAVITY,
    )


# Six cases of one property, each drawing up to 12 ticks: a third of the budget each
# (300 examples in all by default) still reaches every limit in every case.
@pytest.mark.parametrize("config_name", CONFIGS)
@pytest.mark.parametrize("tilt_compensation", [True, False])
@settings(PROFILE, max_examples=max(PROFILE.max_examples // 3, 1))
@given(ticks=TICKS)
def test_every_setpoint_is_finite_and_within_the_limits(
    config_name: str, tilt_compensation: bool, ticks: list[tuple[VehicleState, Reference]]
) -> None:
    controller = fresh_controller(config_name, tilt_compensation)
    controller.reset(*ticks[0])
    for state, reference in ticks:
        setpoint = controller.update(state, reference)
        if isinstance(setpoint, RateSetpoint):
            _check_rate_setpoint(controller, state, setpoint)
        else:
            _check_torque_setpoint(controller, state, setpoint)
        for status in controller.status().channels.values():
            assert all(math.isfinite(z) for z in status.z), status


BAD = st.sampled_from([math.nan, math.inf, -math.inf])
FIELDS = st.sampled_from(
    [
        ("state", "position_ned"),
        ("state", "velocity_ned"),
        ("state", "euler"),
        ("state", "body_rates"),
        ("reference", "position"),
        ("reference", "velocity"),
        ("reference", "acceleration"),
        ("reference", "jerk"),
        ("reference", "snap"),
        ("reference", "yaw"),
        ("reference", "yaw_rate"),
        ("reference", "yaw_accel"),
    ]
)


def _poisoned(state: VehicleState, reference: Reference, where: tuple[str, str], index: int,
              bad: float) -> tuple[VehicleState, Reference]:  # fmt: skip
    owner, name = where
    target = state if owner == "state" else reference
    value = getattr(target, name)
    if isinstance(value, tuple):
        value = tuple(bad if i == index else v for i, v in enumerate(value))
    else:
        value = bad
    changed = type(target)(**{**{f: getattr(target, f) for f in target.__slots__}, name: value})
    return (changed, reference) if owner == "state" else (state, changed)  # type: ignore[return-value]


@pytest.mark.parametrize("config_name", ["x650.yaml", "paper-table1.yaml"])
@settings(PROFILE)
@given(tick=SANE, where=FIELDS, index=st.integers(0, 2), bad=BAD)
def test_a_non_finite_input_is_refused_and_changes_nothing(
    config_name: str,
    tick: tuple[VehicleState, Reference],
    where: tuple[str, str],
    index: int,
    bad: float,
) -> None:
    state, reference = tick
    poisoned = _poisoned(state, reference, where, index, bad)
    controller = fresh_controller(config_name)
    twin = fresh_controller(config_name)
    controller.reset(state, reference)
    twin.reset(state, reference)
    with pytest.raises(ValueError, match="non-finite"):
        controller.update(*poisoned)
    # Nothing moved: the next finite tick is the one a controller that never saw it gives.
    assert controller.update(state, reference) == twin.update(state, reference)
    assert controller.status().channels == twin.status().channels


def _far_step_cases() -> list[object]:
    """x650 on every plant; paper-table1's torque-level loop (30 s to learn a weight) on the
    heavy and light plants only in the whole run (``slow``): x650's pin those bounds."""
    cases = []
    for config_name, seconds, learn_s in (
        ("x650.yaml", 8.0, 4.0),
        ("paper-table1-kz-redesigned.yaml", 8.0, 30.0),
    ):
        for heavier, name in ((1.0, "as-configured"), (1.2, "heavy"), (0.85, "light")):
            slow = heavier != 1.0 and config_name != "x650.yaml"
            marks = [pytest.mark.slow] if slow else []
            case = (config_name, seconds, learn_s, heavier)
            cases.append(pytest.param(*case, marks=marks, id=f"{name}-{config_name}"))
    return cases


@pytest.mark.parametrize(("config_name", "seconds", "learn_s", "heavier"), _far_step_cases())
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_a_far_height_step_climbs_and_descends_within_the_speed_limits(
    config_name: str, seconds: float, learn_s: float, direction: float, heavier: float
) -> None:
    """A raw 12 m height step would ask for far more than the limits: the vehicle's
    vertical speed settles at the limit instead, and never exceeds it by more than the
    plant's own lag lets it. So on a vehicle 20 % heavier or 15 % lighter than its config,
    once the height compensator has learnt its weight in a hover (paper-table1's slow
    height loop takes longer), to within what it has still to learn: without the
    compensator's share in the bounds the heavy one descended at 1.48-1.49 m/s for 1.0
    and the light one climbed at 3.37 m/s for 3.0."""
    config = LOADED[config_name]
    limits = config.limits
    controller = DecoupledController(config)
    if config.input == "rate":
        plant = PointQuad(hover_thrust=config.channels.z.model.hover_thrust * heavier)
    else:
        plant = PointQuad(mass=config.torque_output.mass_kg * heavier)  # type: ignore[union-attr]
    plant.position[:] = (0.0, 0.0, -20.0)
    start = Reference(position=(0.0, 0.0, -20.0))
    reference = Reference(position=(0.0, 0.0, -20.0 - direction * 12.0))
    controller.reset(plant.state(), start)

    def tick(target: Reference) -> float:
        setpoint = controller.update(plant.state(), target)
        for _ in range(2):
            plant.step(setpoint, controller.dt / 2)
        return float(-plant.velocity[2])

    for _ in range(round(learn_s / controller.dt)):
        tick(start)
    climbs = [tick(reference) for _ in range(round(seconds / controller.dt))]
    limit = limits.climb_speed_max_m_s if direction > 0 else limits.descent_speed_max_m_s
    fastest = max(climbs) if direction > 0 else -min(climbs)
    over = 1.02 if heavier == 1.0 else 1.05
    assert fastest <= limit * over, (fastest, limit)
    assert fastest >= limit * 0.9, (fastest, limit)  # the limit, not a slower loop


_ANY = st.floats(allow_nan=False, allow_infinity=False)
_ANY_VEC = st.tuples(_ANY, _ANY, _ANY)
ANY_TICK = st.tuples(
    st.builds(VehicleState, _ANY_VEC, _ANY_VEC, _ANY_VEC, _ANY_VEC),
    st.builds(Reference, _ANY_VEC, _ANY_VEC, _ANY_VEC, _ANY_VEC, _ANY_VEC, _ANY, _ANY, _ANY),
)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy overflow in reset, on purpose
@settings(PROFILE)
@given(ticks=st.lists(ANY_TICK, min_size=1, max_size=6))
def test_any_finite_input_gives_a_setpoint_within_the_limits_or_a_value_error(
    ticks: list[tuple[VehicleState, Reference]],
) -> None:
    """Beyond the sample filter's ranges (|x| up to 1.8e308) float overflow is possible:
    then the controller raises ValueError; it never sends what it computed from it."""
    controller = fresh_controller("x650.yaml")
    with contextlib.suppress(ValueError):  # the same refusal, at reset
        controller.reset(*ticks[0])
    for state, reference in ticks:
        try:
            setpoint = controller.update(state, reference)
        except ValueError as exc:
            assert "non-finite" in str(exc)
            continue
        assert isinstance(setpoint, RateSetpoint)
        _check_rate_setpoint(controller, state, setpoint)
