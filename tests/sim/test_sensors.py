"""The sensor model's attitude errors: which frame a bias lives in decides what a yaw
turn does to it."""

from __future__ import annotations

import math

import numpy as np

from mavdq.rotations import quat_from_axis_angle_vector, quat_from_euler, quat_multiply
from mavdq.sim.physics.params import Sensors
from mavdq.sim.physics.sensors import SensorModel

TILT = 0.01  # rad


def _measured_euler(sensors: Sensors, yaw: float) -> tuple[float, float, float]:
    model = SensorModel(sensors, np.random.default_rng(0))
    body = (0.0, 0.0, -5.0, 0.0, 0.0, 0.0, *quat_from_euler(0.0, 0.0, yaw), 0.0, 0.0, 0.0)
    return model.measure_kinematics(body)[4]


def test_a_ned_tilt_keeps_its_direction_while_the_vehicle_yaws() -> None:
    """About north the estimate's thrust axis leans east: a right roll at heading north,
    a nose-down pitch at heading east."""
    ned = Sensors(attitude_tilt_ned_rad=(TILT, 0.0))
    roll, pitch, _ = _measured_euler(ned, 0.0)
    assert math.isclose(roll, TILT, rel_tol=1e-6) and abs(pitch) < 1e-9
    roll, pitch, yaw = _measured_euler(ned, math.pi / 2)
    assert abs(roll) < 1e-9 and math.isclose(pitch, -TILT, rel_tol=1e-6)
    assert math.isclose(yaw, math.pi / 2, abs_tol=1e-9)


def test_a_body_bias_turns_with_the_vehicle() -> None:
    body = Sensors(attitude_bias_rad=(TILT, 0.0, 0.0))
    for yaw in (0.0, math.pi / 2):
        roll, pitch, _ = _measured_euler(body, yaw)
        assert math.isclose(roll, TILT, rel_tol=1e-6) and abs(pitch) < 1e-9


def test_without_a_tilt_the_attitude_is_the_body_frame_formula_exactly() -> None:
    """``q ⊗ exp(bias + noise)`` to the last bit, with the draws the model takes: without
    a tilt the NED step leaves the measurement as it was before the step existed."""
    noisy = Sensors(attitude_noise_rad=0.01, attitude_bias_rad=(0.002, -0.001, 0.003))
    q = quat_from_euler(0.1, -0.2, 0.7)
    body = (1.0, 2.0, -5.0, 0.1, 0.0, 0.0, *q, 0.3, 0.0, 0.0)
    measured = SensorModel(noisy, np.random.default_rng(3)).measure_kinematics(body)[2]
    n = np.random.default_rng(3).standard_normal((512, 12)).tolist()[0]  # the first draw
    bias, sigma = noisy.attitude_bias_rad, noisy.attitude_noise_rad
    rv = (bias[0] + sigma * n[6], bias[1] + sigma * n[7], bias[2] + sigma * n[8])
    assert measured == quat_multiply(q, quat_from_axis_angle_vector(rv))
