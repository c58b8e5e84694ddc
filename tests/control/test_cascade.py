"""The PX4-style cascade (mavdq.control.cascade): its pure pieces against PX4's behaviour,
the controller's state handling, and whole missions flown in lockstep on the mock."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from mavdq.config import load_controller_config
from mavdq.control.cascade import (
    LOG_COLUMNS,
    CascadeController,
    acceleration_to_thrust,
    attitude_rates,
    constrain_xy,
    saturate_thrust,
    thrust_to_attitude,
)
from mavdq.control.registry import make_controller
from mavdq.control.types import RateSetpoint, Reference, VehicleState
from mavdq.errors import UserError
from mavdq.mission import load_mission
from mavdq.model.channel_model import GRAVITY
from mavdq.rotations import quat_from_euler, quat_to_euler
from mavdq.service.flight import FlightPlan
from mavdq.service.runner import LinkChoice, fly

REPO = Path(__file__).resolve().parents[2]
HOVER = 0.55
TILT = math.radians(30.0)
LIMITS = {"hover_thrust": HOVER, "thrust_min": 0.08, "thrust_max": 0.95, "xy_margin": 0.3}


def _attitude_for(acc: tuple[float, float, float], yaw: float) -> tuple[float, float, float]:
    thrust = acceleration_to_thrust(acc, HOVER, TILT, 0.08)
    return quat_to_euler(thrust_to_attitude(thrust, yaw))


def _tilt(thrust: tuple[float, float, float]) -> float:
    """angle between the thrust vector and NED up, rad"""
    return math.acos(-thrust[2] / math.sqrt(sum(t * t for t in thrust)))


# --- thrust vector and attitude setpoint ---------------------------------------------


def test_a_north_acceleration_demand_pitches_nose_down() -> None:
    roll, pitch, yaw = _attitude_for((2.0, 0.0, 0.0), 0.0)
    assert pitch == pytest.approx(-math.atan2(2.0, GRAVITY))  # FRD: negative is nose down
    assert roll == pytest.approx(0.0, abs=1e-12) and yaw == pytest.approx(0.0, abs=1e-12)


def test_an_east_demand_rolls_right() -> None:
    roll, pitch, _ = _attitude_for((0.0, 2.0, 0.0), 0.0)
    assert roll == pytest.approx(math.atan2(2.0, GRAVITY))
    assert pitch == pytest.approx(0.0, abs=1e-12)


def test_at_yaw_90_a_north_demand_is_a_left_roll() -> None:
    """Facing east, north is to the vehicle's left: the same demand becomes a roll."""
    roll, pitch, yaw = _attitude_for((2.0, 0.0, 0.0), math.pi / 2)
    assert roll == pytest.approx(-math.atan2(2.0, GRAVITY))
    assert pitch == pytest.approx(0.0, abs=1e-12)
    assert yaw == pytest.approx(math.pi / 2)


def test_the_thrust_compensates_the_planned_tilt() -> None:
    """Hover thrust makes 1 g: tilted, the collective grows so the vertical part still does."""
    thrust = acceleration_to_thrust((2.0, 0.0, 0.0), HOVER, TILT, 0.08)
    assert thrust[2] == pytest.approx(-HOVER)
    assert thrust[0] == pytest.approx(HOVER * 2.0 / GRAVITY)
    assert _tilt(thrust) == pytest.approx(math.atan2(2.0, GRAVITY))  # within the limit: as asked
    climb = acceleration_to_thrust((0.0, 0.0, -GRAVITY), HOVER, TILT, 0.08)
    assert climb == pytest.approx((0.0, 0.0, -2.0 * HOVER))


@pytest.mark.parametrize("direction_deg", [0.0, 37.0, 90.0, 200.0, -45.0])
@pytest.mark.parametrize("size", [8.0, 30.0, 1e4])
def test_the_tilt_limit_holds_and_keeps_the_direction(direction_deg: float, size: float) -> None:
    d = math.radians(direction_deg)
    thrust = acceleration_to_thrust(
        (size * math.cos(d), size * math.sin(d), 0.0), HOVER, TILT, 0.08
    )
    assert _tilt(thrust) == pytest.approx(TILT)  # all three ask for more than 30°
    assert math.atan2(thrust[1], thrust[0]) == pytest.approx(d if d <= math.pi else d - 2 * math.pi)


def test_thrust_limits_put_vertical_first_but_keep_a_horizontal_margin() -> None:
    demand = acceleration_to_thrust((5.0, 0.0, -25.0), HOVER, TILT, 0.08)
    assert math.hypot(demand[0], demand[2]) > 0.95
    limited, _ = saturate_thrust(demand, (5.0, 0.0, -25.0), (0.0, 0.0, 0.0), **_sat())
    assert math.sqrt(sum(t * t for t in limited)) == pytest.approx(0.95)
    assert limited[0] == pytest.approx(min(demand[0], 0.3))  # the margin, or all it asked
    within, _ = saturate_thrust((0.1, 0.0, -0.6), (1.8, 0.0, 0.0), (0.0, 0.0, 0.0), **_sat())
    assert within == (0.1, 0.0, -0.6)


def test_constrain_xy_keeps_the_position_correction_first() -> None:
    assert constrain_xy((1.0, 0.0), (1.0, 0.0), 12.0) == (2.0, 0.0)
    # the correction alone is over the limit: it is scaled, the feed-forward dropped
    assert constrain_xy((20.0, 0.0), (0.0, 5.0), 12.0) == pytest.approx((12.0, 0.0))
    # the correction fits: it stays whole and the feed-forward fills up to the limit
    vx, vy = constrain_xy((6.0, 0.0), (0.0, 30.0), 12.0)
    assert vx == pytest.approx(6.0) and math.hypot(vx, vy) == pytest.approx(12.0)


# --- anti-windup ---------------------------------------------------------------------


def _sat() -> dict[str, float]:
    return {**LIMITS, "xy_vel_p": 1.8}


def test_the_vertical_integrator_stops_winding_into_a_saturated_thrust() -> None:
    full = (0.0, 0.0, -1.2)  # more than thrust_max, upwards
    _, into = saturate_thrust(full, (0.0, 0.0, -20.0), (0.0, 0.0, -2.0), **_sat())
    assert into[2] == 0.0  # wants more climb: frozen
    _, out = saturate_thrust(full, (0.0, 0.0, -20.0), (0.0, 0.0, 0.5), **_sat())
    assert out[2] == 0.5  # an error back out of saturation still unwinds it
    idle = (0.0, 0.0, -0.08)  # at thrust_min
    _, down = saturate_thrust(idle, (0.0, 0.0, 9.0), (0.0, 0.0, 1.0), **_sat())
    assert down[2] == 0.0


def test_the_horizontal_integrator_is_tracking_anti_windup() -> None:
    """Unsaturated, the integrator takes the velocity error as it is; saturated, it takes
    the error less 2/K_p times the acceleration the limits cut off (Rundqwist)."""
    thrust = acceleration_to_thrust((1.0, 0.0, 0.0), HOVER, TILT, 0.08)
    _, error = saturate_thrust(thrust, (1.0, 0.0, 0.0), (0.5, 0.0, 0.0), **_sat())
    assert error[0] == pytest.approx(0.5)
    thrust = acceleration_to_thrust((20.0, 0.0, 0.0), HOVER, TILT, 0.08)
    limited, error = saturate_thrust(thrust, (20.0, 0.0, 0.0), (5.0, 0.0, 0.0), **_sat())
    delivered = limited[0] * GRAVITY / HOVER  # g·tan(30°)
    assert delivered == pytest.approx(GRAVITY * math.tan(TILT))
    assert error[0] == pytest.approx(5.0 - 2.0 / 1.8 * (20.0 - delivered))
    assert error[0] < 0.0  # winding back, not up


def test_far_from_the_target_the_integrators_stay_bounded(x650) -> None:
    """5 m north of and 10 m below the target, standing still for 30 s of ticks: the
    vertical integrator never moves (thrust at its max, wanting more), and the horizontal
    one settles where tracking anti-windup puts it instead of growing by K_i·e·t: at the
    horizontal acceleration the vertical saturation leaves (the margin, MPC_THR_XY_MARG)
    less K_p/2 times the velocity error."""
    controller = CascadeController(x650)
    state = VehicleState((-5.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    reference = Reference(position=(0.0, 0.0, -10.0))
    controller.reset(state, reference)
    for _ in range(3000):
        setpoint = controller.update(state, reference)
    gains = x650.cascade
    vel_error = gains.xy_p * 5.0
    hover = x650.channels.z.model.hover_thrust
    delivered = gains.thr_xy_marg * GRAVITY / hover
    settled = delivered - gains.xy_vel_p_acc * vel_error / 2.0
    assert controller.velocity_integral[0] == pytest.approx(settled, rel=1e-5)
    assert settled < 0.1 * gains.xy_vel_i_acc * vel_error * 30.0
    assert controller.velocity_integral[2] == 0.0
    assert isinstance(setpoint, RateSetpoint)
    assert setpoint.thrust == pytest.approx(x650.limits.thrust_max)


# --- attitude P ------------------------------------------------------------------------


def test_small_attitude_errors_are_euler_errors_times_the_gains() -> None:
    """For small angles the quaternion law is the Euler-error P: 2·sin(α/2) ≈ α."""
    gains, weight = (4.0, 4.0, 2.8), 0.4
    level = (1.0, 0.0, 0.0, 0.0)
    for axis, angle in ((0, 0.02), (1, -0.03), (2, 0.05)):
        euler = [0.0, 0.0, 0.0]
        euler[axis] = angle
        rates = attitude_rates(quat_from_euler(*euler), level, gains, weight)
        expected = [0.0, 0.0, 0.0]
        expected[axis] = -gains[axis] * angle
        assert rates == pytest.approx(expected, rel=2e-3, abs=1e-12)


def test_tilt_comes_first_and_yaw_is_weighted() -> None:
    """A pure tilt error asks no yaw rate; a pure yaw error no roll or pitch rate, and only
    ``yaw_weight`` of its rotation (PX4's reduced attitude)."""
    gains, weight = (4.0, 4.0, 2.8), 0.4
    level = (1.0, 0.0, 0.0, 0.0)
    tilt_only = attitude_rates(quat_from_euler(0.3, -0.2, 0.0), level, gains, 0.0)
    assert tilt_only[2] == pytest.approx(0.0, abs=1e-12)
    yaw_error = 1.5
    p, q, r = attitude_rates(quat_from_euler(0.0, 0.0, yaw_error), level, gains, weight)
    assert p == pytest.approx(0.0, abs=1e-12) and q == pytest.approx(0.0, abs=1e-12)
    assert r == pytest.approx(-2.0 * math.sin(weight * yaw_error / 2.0) * gains[2] / weight)


# --- the controller --------------------------------------------------------------------

STILL = VehicleState((0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_the_torque_level_is_refused_by_name(paper) -> None:
    with pytest.raises(UserError, match=r"input: torque.*only input: rate"):
        make_controller("cascade", paper)


def test_a_config_without_a_cascade_section_is_refused(x650) -> None:
    with pytest.raises(UserError, match="no cascade: section"):
        CascadeController(x650.model_copy(update={"cascade": None}))


def test_the_reference_is_fed_forward(x650) -> None:
    """At the reference, at rest: the acceleration setpoint is the reference's own, and
    the attitude setpoint the tilt it needs; the yaw rate is fed forward too."""
    controller = CascadeController(x650)
    reference = Reference(position=(0.0, 0.0, -1.0), acceleration=(1.0, 0.0, 0.0), yaw_rate=0.2)
    controller.reset(STILL, reference)
    setpoint = controller.update(STILL, reference)
    extra = dict(zip(LOG_COLUMNS, controller.status().extra, strict=True))
    assert (extra["asp_n"], extra["asp_e"], extra["asp_d"]) == pytest.approx((1.0, 0.0, 0.0))
    assert extra["pitch_sp"] == pytest.approx(-math.atan2(1.0, GRAVITY))
    assert isinstance(setpoint, RateSetpoint)
    assert setpoint.body_rates[1] < 0.0  # pitching nose down towards it
    assert setpoint.body_rates[2] == pytest.approx(0.2)


def test_the_log_records_the_cascade_internals(x650) -> None:
    controller = CascadeController(x650)
    state = VehicleState((-1.0, 0.0, -1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    reference = Reference(position=(0.0, 0.0, -1.0))
    controller.reset(state, reference)
    controller.update(state, reference)
    status = controller.status()
    extra = dict(zip(LOG_COLUMNS, status.extra, strict=True))
    assert extra["vsp_n"] == pytest.approx(x650.cascade.xy_p)  # 1 m behind: P on the error
    assert extra["asp_n"] == pytest.approx(x650.cascade.xy_vel_p_acc * x650.cascade.xy_p)
    assert extra["vint_n"] > 0.0 and extra["pitch_sp"] < 0.0 and extra["thr_sp"] > HOVER
    assert status.errors["x"][0] == pytest.approx(-1.0)  # position minus reference, forward


def test_frozen_holds_the_integrators_and_a_nan_moves_nothing(x650) -> None:
    controller = CascadeController(x650)
    state = VehicleState((-1.0, 0.5, -0.8), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    reference = Reference(position=(0.0, 0.0, -1.0))
    controller.reset(state, reference)
    controller.update(state, reference)
    wound = controller.velocity_integral
    controller.set_frozen(True)
    for _ in range(50):
        controller.update(state, reference)
    assert controller.velocity_integral == wound
    controller.set_frozen(False)
    bad = VehicleState((math.nan, 0.0, -1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="non-finite"):
        controller.update(bad, reference)
    assert controller.velocity_integral == wound


def test_without_tilt_compensation_the_autopilot_boost_is_undone(x650) -> None:
    """ArduPilot divides the thrust by the measured tilt itself: the cascade multiplies it
    back in, so the rotors still make the planned collective."""
    tilted = VehicleState((0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (0.2, -0.1, 0.0), (0.0, 0.0, 0.0))
    reference = Reference(position=(0.0, 0.0, -1.0))
    sent = {}
    for compensated in (True, False):
        controller = CascadeController(x650, tilt_compensation=compensated)
        controller.reset(tilted, reference)
        setpoint = controller.update(tilted, reference)
        assert isinstance(setpoint, RateSetpoint)
        sent[compensated] = setpoint.thrust
    assert sent[False] == pytest.approx(sent[True] * math.cos(0.2) * math.cos(-0.1))


# --- whole missions in lockstep on the built-in mock ----------------------------------


class _Quiet:
    def status(self, text: str) -> None:
        pass

    def progress(self, *args: object) -> None:
        pass


def _fly(mission_name: str, tmp_path: Path, scenario: str = "default") -> dict[str, object]:
    mission_path = REPO / "missions" / f"{mission_name}.yaml"
    config_path = REPO / "configs/x650.yaml"
    plan = FlightPlan(
        mission=load_mission(mission_path),
        mission_path=str(mission_path),
        config=load_controller_config(config_path),
        config_path=str(config_path),
        log_dir=tmp_path / mission_name,
        arm_allowed=True,
        builtin_mock=True,
        controller="cascade",
    )
    outcome = fly(plan, LinkChoice(url=None, mock_scenario=scenario), ui=_Quiet())
    header = (outcome.log_dir / "flight.csv").read_text().splitlines()[0].split(",")
    assert header[-len(LOG_COLUMNS) :] == list(LOG_COLUMNS)
    return outcome.report


@pytest.mark.parametrize(
    "mission_name",
    [pytest.param(name, marks=pytest.mark.slow) for name in ("hover", "circle")] + ["step_x"],
)
def test_the_cascade_flies_the_missions_in_lockstep(mission_name: str, tmp_path: Path) -> None:
    report = _fly(mission_name, tmp_path)
    assert report["passed"], report
    assert report["failsafes"] == []


def test_the_cascade_holds_position_in_wind(tmp_path: Path) -> None:
    """The velocity integrators take out the steady wind force the paper's compensator
    leaves as an offset (README: 0.36 m): PX4's reason to have them."""
    report = _fly("hover", tmp_path, scenario="wind")
    assert report["passed"], report
    axes = report["axes"]
    assert isinstance(axes, dict)
    assert axes["x"]["steady_max_abs"] < 0.1 and axes["y"]["steady_max_abs"] < 0.1
