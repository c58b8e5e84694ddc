"""``extended``: the translational compensator against what enters at the acceleration
level, and the paper's compensator against what enters at the input; in lockstep on the
mock, measured against the truth."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lockstep_harness import fly_scenario
from mavdq.config import load_controller_config
from mavdq.control.discretise import zoh
from mavdq.control.extended import (
    ExtendedController,
    TranslationalCompensator,
    translational_model,
)
from mavdq.control.types import Reference, VehicleState
from mavdq.errors import UserError

REPO = Path(__file__).resolve().parents[2]
X650 = REPO / "configs" / "x650.yaml"
PAPER_TABLE1 = REPO / "configs" / "paper-table1.yaml"
HOVER = REPO / "missions" / "hover.yaml"


def _steady(report: dict, axis: str) -> float:
    return float(report["axes_true"][axis]["steady_max_abs"])


# --- the compensator alone ---------------------------------------------------------------


@pytest.mark.parametrize("disturbance", [(0.5, -0.25), (-1.0, 0.0)])
def test_the_translational_compensator_estimates_a_constant_acceleration(
    disturbance: tuple[float, float],
) -> None:
    """ξ'' = a + d with a = 0 applied: a_R converges to −d (Eq. 8's form, order 2)."""
    config = load_controller_config(X650)
    assert config.extended is not None
    dt = 0.01
    outer = TranslationalCompensator(translational_model(config), config.extended.f_o, dt)
    outer.reset((0.0, 0.0), (0.0, 0.0))
    # the exact double integrator per axis, the disturbance held over each step
    phi, gamma = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), dt)
    xs = [np.zeros(2), np.zeros(2)]
    for _ in range(int(10.0 / dt)):
        pos = (float(xs[0][0]), float(xs[1][0]))
        outer.output(pos, (float(xs[0][1]), float(xs[1][1])), (0.0, 0.0))
        outer.advance(pos, (0.0, 0.0))
        xs = [phi @ xs[i] + (gamma * disturbance[i]).ravel() for i in (0, 1)]
    pos = (float(xs[0][0]), float(xs[1][0]))
    a_r, a_r_dot = outer.output(pos, (float(xs[0][1]), float(xs[1][1])), (0.0, 0.0))
    assert a_r == pytest.approx((-disturbance[0], -disturbance[1]), abs=1e-3)
    assert a_r_dot == pytest.approx((0.0, 0.0), abs=1e-3)


def test_a_reference_move_is_not_a_disturbance() -> None:
    """Driven by the position and the applied acceleration, the compensator sees a move the
    vehicle makes on purpose (a = ξ'') as no disturbance at all."""
    config = load_controller_config(X650)
    assert config.extended is not None
    dt = 0.01
    outer = TranslationalCompensator(translational_model(config), config.extended.f_o, dt)
    outer.reset((0.0, 0.0), (0.0, 0.0))
    phi, gamma = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), dt)
    x = np.zeros(2)
    worst = 0.0
    for k in range(int(6.0 / dt)):
        a = 1.0 if k * dt < 1.0 else (-1.0 if k * dt < 2.0 else 0.0)  # 1 m there and stop
        a_r, _ = outer.output((float(x[0]), 0.0), (float(x[1]), 0.0), (a, 0.0))
        worst = max(worst, abs(a_r[0]))
        outer.advance((float(x[0]), 0.0), (a, 0.0))
        x = phi @ x + (gamma * a).ravel()
    assert x[0] == pytest.approx(1.0, abs=1e-9)
    # only where the acceleration jumps (a hold mismatch, one sample): 0.04 % of g
    assert worst < 0.005
    a_r, _ = outer.output((float(x[0]), 0.0), (float(x[1]), 0.0), (0.0, 0.0))
    assert abs(a_r[0]) < 1e-4  # and gone again (e^{-f_o t})


def test_the_shift_turns_with_the_heading_not_the_estimate() -> None:
    """A south-pushing shift (a_R north < 0) is a nose-up pitch shift at yaw 0, and at yaw
    90° (facing east, south on the right) a right-roll shift (positive φ): the state
    lives in NED, only its output rotates."""
    config = load_controller_config(X650)
    reference = Reference(
        position=(0.0, 0.0, -1.0), velocity=(0.0, 0.0, 0.0), acceleration=(0.0, 0.0, 0.0),
        jerk=(0.0, 0.0, 0.0), snap=(0.0, 0.0, 0.0), yaw=0.0, yaw_rate=0.0, yaw_accel=0.0,
    )  # fmt: skip
    shifts = {}
    for yaw in (0.0, np.pi / 2):
        controller = ExtendedController(config)
        state = VehicleState(
            position_ned=(0.0, 0.0, -1.0), velocity_ned=(0.0, 0.0, 0.0),
            euler=(0.0, 0.0, yaw), body_rates=(0.0, 0.0, 0.0),
        )  # fmt: skip
        controller.reset(state, reference)
        controller.outer._x = [(0.0, -0.1), (0.0, 0.0)]  # a_R north = f_o² · (−0.1) < 0
        controller.update(state, reference)
        shifts[yaw] = controller.status().extra
    a_n = shifts[0.0][0]
    assert a_n < 0.0
    assert shifts[0.0][2] == pytest.approx(a_n / 9.81) and shifts[0.0][3] == pytest.approx(0.0)
    assert shifts[np.pi / 2][2] == pytest.approx(0.0, abs=1e-12)
    assert shifts[np.pi / 2][3] == pytest.approx(-a_n / 9.81)


def test_a_config_without_an_extended_section_is_refused_in_one_line() -> None:
    config = load_controller_config(X650)
    with pytest.raises(UserError, match=r"needs an `extended:` section"):
        ExtendedController(config.model_copy(update={"extended": None}))


def test_x_and_y_must_share_their_translational_model() -> None:
    config = load_controller_config(X650)
    y = config.channels.y.model_copy(
        update={"model": config.channels.y.model.model_copy(update={"a1": -0.3})}
    )
    odd = config.model_copy(update={"channels": config.channels.model_copy(update={"y": y})})
    with pytest.raises(UserError, match="share a0 and a1"):
        ExtendedController(odd)


# --- in flight, against the truth --------------------------------------------------------


def test_extended_removes_the_wind_offset_that_paper_and_nominal_leave(tmp_path: Path) -> None:
    """DESIGN §3: the paper's compensator leaves e_x1 = k3·d/(k1·b1) under a constant
    force, whatever f is; 1.0 N north + 0.5 N east on 2 kg leaves 0.36 m / 0.18 m."""
    reports = {c: fly_scenario(HOVER, "wind", tmp_path / c, controller=c)
               for c in ("paper", "nominal", "extended")}  # fmt: skip
    for controller in ("paper", "nominal"):
        assert _steady(reports[controller], "x") > 0.3
        assert _steady(reports[controller], "y") > 0.15
        assert not reports[controller]["passed"]
    assert _steady(reports["extended"], "x") < 0.02
    assert _steady(reports["extended"], "y") < 0.02
    assert reports["extended"]["passed"]


def test_extended_removes_an_attitude_bias_of_three_tenths_of_a_degree(tmp_path: Path) -> None:
    paper = fly_scenario(HOVER, "attitude_bias", tmp_path / "p", controller="paper")
    extended = fly_scenario(HOVER, "attitude_bias", tmp_path / "e", controller="extended")
    for axis in ("x", "y"):
        assert _steady(paper, axis) > 0.03
        assert _steady(extended, axis) < 0.02


@pytest.mark.slow
def test_a_tilt_of_the_estimate_fixed_in_ned_moves_the_paper_in_yaw_turns_not_extended(
    tmp_path: Path,
) -> None:
    """The signature ArduPilot SITL shows on the waypoints mission: excursions that build
    in each 90° turn and decay after it. A NED-fixed tilt of the estimate (estimate_tilt)
    makes them, where the same 0.3° as a body-frame bias (attitude_bias), which turns with
    the vehicle, does not: the heading frame turns under the paper's channel compensators'
    states. extended holds the NED part in NED, within the 0.05 m a yaw turn may cost."""
    waypoints = REPO / "missions" / "waypoints.yaml"
    flown = {
        (scenario, c): fly_scenario(waypoints, scenario, tmp_path / f"{scenario}-{c}", controller=c)
        for scenario, c in (("estimate_tilt", "paper"), ("attitude_bias", "paper"),
                            ("estimate_tilt", "extended"))
    }  # fmt: skip
    for axis in ("x", "y"):
        ned = flown["estimate_tilt", "paper"]["axes_true"][axis]["max_abs"]
        body = flown["attitude_bias", "paper"]["axes_true"][axis]["max_abs"]
        assert ned > body + 0.01, (axis, ned, body)
        assert flown["estimate_tilt", "extended"]["axes_true"][axis]["max_abs"] <= 0.05


def test_the_paper_compensator_removes_the_height_offset_mass_error_leaves(
    tmp_path: Path,
) -> None:
    """+20 % mass enters at the height channel's input: Eq. 10's home ground."""
    nominal = fly_scenario(HOVER, "mass_error", tmp_path / "n", controller="nominal")
    paper = fly_scenario(HOVER, "mass_error", tmp_path / "p", controller="paper")
    assert _steady(nominal, "z") > 0.3
    assert _steady(paper, "z") < 0.01


@pytest.mark.slow
def test_extended_costs_paper_at_most_a_fifth_of_a_millimetre_on_a_calm_or_default_day(
    tmp_path: Path,
) -> None:
    """Calm: the same (nothing to reject). Default (sensor noise, telemetry gaps): at most
    0.2 mm more RMS on any axis (seed 0's hover: y +0.13 mm, +18 %; over 20 seeds x is
    +11 %, which misses "within 10 %": position noise below f_o, where F_o·G_t⁻¹
    differentiates the position twice, docs/extended.md), and a step is flown better."""
    step_x = REPO / "missions" / "step_x.yaml"
    for scenario in ("calm", "default"):
        for mission in (HOVER, step_x):
            flown = {
                c: fly_scenario(mission, scenario, tmp_path / f"{scenario}-{mission.stem}-{c}",
                                controller=c)["axes_true"]
                for c in ("paper", "extended")
            }  # fmt: skip
            for axis in ("x", "y", "z"):
                paper, extended = flown["paper"][axis]["rms"], flown["extended"][axis]["rms"]
                assert extended <= paper + 2e-4, (scenario, mission.stem, axis)
            if mission == step_x:
                assert flown["extended"]["x"]["rms"] < flown["paper"]["x"]["rms"]


def test_extended_refuses_the_torque_level_table1_config_without_its_section() -> None:
    config = load_controller_config(PAPER_TABLE1)
    assert config.extended is None
    with pytest.raises(UserError):
        ExtendedController(config)


def test_a_refused_non_finite_state_leaves_extended_flying(x650) -> None:
    """A NaN position is refused by reset() and update() alike, before any state of the
    translational compensator takes it: the next finite tick flies, and the logged
    status stays finite (a NaN kept there would refuse every tick after it)."""
    controller = ExtendedController(x650)
    good = VehicleState((0.2, -0.1, -1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    bad = VehicleState((math.nan, -0.1, -1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    reference = Reference((0.0, 0.0, -1.0))
    with pytest.raises(ValueError):
        controller.reset(bad, reference)
    setpoint = controller.update(good, reference)
    assert all(math.isfinite(v) for v in (*setpoint.body_rates, setpoint.thrust))  # type: ignore[union-attr]
    with pytest.raises(ValueError):
        controller.update(bad, reference)
    assert all(math.isfinite(v) for v in controller.status().extra)
    controller.update(good, reference)
