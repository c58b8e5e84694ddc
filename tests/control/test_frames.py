"""DESIGN §1 signs: one mapping module, and steps that move the vehicle the right way."""

from __future__ import annotations

from math import pi

import numpy as np
import pytest

from flight_harness import PointQuad, fly, hold
from mavdq.control.decoupled import DecoupledController, wrap_angle
from mavdq.control.frames import (
    body_rates_from_euler,
    euler_rates,
    heading_to_ned,
    longitudinal_angle,
    ned_to_heading,
)
from mavdq.control.types import RateSetpoint
from mavdq.model import channel_models


def test_euler_rate_maps_are_inverse() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        roll, pitch = rng.uniform(-1.2, 1.2, size=2)
        rates = tuple(rng.normal(size=3))
        back = body_rates_from_euler(euler_rates(rates, roll, pitch), roll, pitch)
        np.testing.assert_allclose(back, rates, atol=1e-12)


def test_heading_frame() -> None:
    assert ned_to_heading(1.0, 0.0, 0.0) == pytest.approx((1.0, 0.0))
    # Facing east, north is to the left and east straight ahead.
    assert ned_to_heading(1.0, 0.0, pi / 2) == pytest.approx((0.0, -1.0))
    assert ned_to_heading(0.0, 1.0, pi / 2) == pytest.approx((1.0, 0.0))
    assert heading_to_ned(*ned_to_heading(0.3, -0.7, 1.1), 1.1) == pytest.approx((0.3, -0.7))


def test_longitudinal_angle_is_nose_down_positive() -> None:
    assert longitudinal_angle(-0.1) == pytest.approx(0.1)


@pytest.mark.parametrize("config_name", ["x650", "paper"])
def test_linear_models_have_positive_b(config_name, request) -> None:
    """Table 1's signs: a positive channel angle accelerates the channel positively."""
    for model in channel_models(request.getfixturevalue(config_name)).values():
        A, B = model.A(), model.B()
        assert B[-1, 0] > 0
        if model.order == 4:
            assert A[1, 2] > 0


@pytest.mark.parametrize(
    ("yaw_deg", "target", "first_command"),
    [
        (0.0, (1.0, 0.0), ("q", -1)),  # north at yaw 0: pitch nose-down (q < 0)
        (0.0, (0.0, 1.0), ("p", +1)),  # east at yaw 0: roll right
        (90.0, (1.0, 0.0), ("p", -1)),  # north while facing east: roll left
        (90.0, (0.0, 1.0), ("q", -1)),  # east while facing east: nose-down
    ],
)
def test_steps_move_the_vehicle_the_right_way(x650, yaw_deg, target, first_command) -> None:
    yaw = np.radians(yaw_deg)
    controller = DecoupledController(x650)
    plant = PointQuad(hover_thrust=x650.channels.z.model.hover_thrust)
    plant.position[:] = (0.0, 0.0, -1.0)
    plant.euler[2] = yaw
    goal = (target[0], target[1], -1.0)
    controller.reset(plant.state(), hold(goal, yaw)(0.0))
    setpoint = controller.update(plant.state(), hold(goal, yaw)(0.0))
    assert isinstance(setpoint, RateSetpoint)
    axis, sign = first_command
    value = setpoint.body_rates[0 if axis == "p" else 1]
    assert np.sign(value) == sign, setpoint
    history = fly(controller, plant, hold(goal, yaw), seconds=8.0)
    final = history[-1][1]
    np.testing.assert_allclose(final[:2], goal[:2], atol=0.05)
    assert final[2] == pytest.approx(-1.0, abs=0.05)
    assert wrap_angle(plant.euler[2] - yaw) == pytest.approx(0.0, abs=0.02)


def test_height_and_yaw_signs(x650) -> None:
    controller = DecoupledController(x650)
    plant = PointQuad(hover_thrust=x650.channels.z.model.hover_thrust)
    plant.position[:] = (0.0, 0.0, -1.0)
    goal_yaw = np.radians(30.0)
    history = fly(controller, plant, hold((0.0, 0.0, -2.0), goal_yaw), seconds=8.0)
    assert history[0][3].thrust > x650.channels.z.model.hover_thrust  # climb: more thrust
    assert history[0][3].body_rates[2] > 0  # yaw right: positive r
    assert plant.position[2] == pytest.approx(-2.0, abs=0.03)
    assert plant.euler[2] == pytest.approx(goal_yaw, abs=0.02)


def test_yaw_error_takes_the_short_way(x650) -> None:
    controller = DecoupledController(x650)
    plant = PointQuad(hover_thrust=x650.channels.z.model.hover_thrust)
    plant.euler[2] = np.radians(170.0)
    plant.position[2] = -1.0
    setpoint = fly(controller, plant, hold((0.0, 0.0, -1.0), np.radians(-170.0)), 0.02)[0][3]
    assert setpoint.body_rates[2] > 0  # 170° -> -170° is +20°, not -340°


def test_torque_level_flies_the_paper_gains(paper) -> None:
    """Paper config through torque output: the same signs hold at torque level."""
    controller = DecoupledController(paper)
    plant = PointQuad(
        mass=paper.torque_output.mass_kg, inertia=tuple(paper.torque_output.inertia_kg_m2)
    )
    plant.position[:] = (0.0, 0.0, -0.6)
    history = fly(controller, plant, hold((1.0, 1.0, -0.6)), seconds=15.0, substeps=2)
    final = history[-1][1]
    np.testing.assert_allclose(final[:2], (1.0, 1.0), atol=0.1)
    assert final[2] == pytest.approx(-0.6, abs=0.05)
