"""The 6-DOF rigid body alone: gravity, gyroscopic dynamics, integration accuracy, ground."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavdq.rotations import quat_rotate
from mavdq.sim.physics.rigid_body import BodyParams, BodyState, G, level_state, step_body

DT = 0.002
X500 = BodyParams(mass=2.0, ixx=0.0217, iyy=0.0217, izz=0.04, drag_x=0.0, drag_y=0.0, drag_z=0.0)
ASYMMETRIC = BodyParams(mass=2.0, ixx=0.02, iyy=0.03, izz=0.045, drag_x=0.0, drag_y=0.0, drag_z=0.0)


def _free(
    s: BodyState,
    bp: BodyParams,
    steps: int,
    thrust: float = 0.0,
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[BodyState, bool]:
    landed = False
    for _ in range(steps):
        s, _, _, _, landed = step_body(s, thrust, *torque, 0, 0, 0, 0, 0, 0, landed, DT, bp)
    return s, landed


def _momentum_and_energy(s: BodyState, bp: BodyParams) -> tuple[np.ndarray, float]:
    q = (s[6], s[7], s[8], s[9])
    w = (s[10], s[11], s[12])
    h_body = (bp.ixx * w[0], bp.iyy * w[1], bp.izz * w[2])
    energy = 0.5 * (bp.ixx * w[0] ** 2 + bp.iyy * w[1] ** 2 + bp.izz * w[2] ** 2)
    return np.array(quat_rotate(q, h_body)), energy


def test_zero_thrust_falls_at_g() -> None:
    s0 = level_state(0.0, 0.0, -100.0, 0.3)
    s, landed = _free(s0, X500, 1000)  # 2 s
    t = 1000 * DT
    assert not landed
    assert s[5] == pytest.approx(G * t, rel=1e-9)
    assert s[2] - s0[2] == pytest.approx(0.5 * G * t * t, rel=1e-9)
    assert s[0] == pytest.approx(0.0, abs=1e-12) and s[1] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("bp", [X500, ASYMMETRIC], ids=["x500", "asymmetric"])
def test_torque_free_spin_conserves_momentum_and_energy(bp: BodyParams) -> None:
    s0 = level_state(0.0, 0.0, -1000.0, 0.0)
    # Spin about a general axis: the gyroscopic term makes the body rates wander.
    s0 = (*s0[:10], 2.0, -1.0, 5.0)
    h0, e0 = _momentum_and_energy(s0, bp)
    s, _ = _free(s0, bp, 2500)  # 5 s
    h, e = _momentum_and_energy(s, bp)
    assert np.linalg.norm(h - h0) / np.linalg.norm(h0) < 1e-4
    assert abs(e - e0) / e0 < 1e-5
    # ...and the rates really did move (the check above is not trivially satisfied).
    assert abs(s[10] - 2.0) > 0.1 or abs(s[11] + 1.0) > 0.1


def test_intermediate_axis_is_unstable() -> None:
    """A spin about the middle principal axis tumbles: the gyroscopic term is really there."""
    s0 = level_state(0.0, 0.0, -1000.0, 0.0)
    s0 = (*s0[:10], 1e-3, 4.0, 1e-3)  # Iyy is the intermediate axis of ASYMMETRIC
    s, _ = _free(s0, ASYMMETRIC, 2500)
    w0 = math.sqrt(1e-6 + 16.0 + 1e-6)
    assert abs(s[10]) + abs(s[12]) > 0.1 * w0


def test_constant_torque_gives_torque_over_inertia() -> None:
    s0 = level_state(0.0, 0.0, -1000.0, 0.0)
    s, _ = _free(s0, X500, 100, thrust=2.0 * G, torque=(0.01, 0.0, 0.0))
    assert s[10] == pytest.approx(0.01 / X500.ixx * 100 * DT, rel=1e-9)


def test_rests_on_ground_until_thrust_exceeds_weight() -> None:
    s = level_state(1.0, 2.0, 0.0, 0.5)
    weight = X500.mass * G
    landed = True
    for _ in range(200):
        s, _, _, accd, landed = step_body(
            s, 0.9 * weight, 0, 0, 0, 0, 0, 0, 0, 0, 0, landed, DT, X500
        )
    assert landed and s[2] == 0.0 and s[5] == 0.0
    for _ in range(200):
        s, _, _, accd, landed = step_body(
            s, 1.1 * weight, 0, 0, 0, 0, 0, 0, 0, 0, 0, landed, DT, X500
        )
    assert not landed
    assert s[2] < 0.0
    assert accd == pytest.approx(-0.1 * G, rel=1e-9)


def test_touchdown_never_falls_through() -> None:
    s = level_state(0.0, 0.0, -2.0, 0.7)
    s = (*s[:10], 0.5, 0.0, 0.0)  # tumbling a little as it falls
    landed = False
    lowest = -2.0
    for _ in range(2000):
        s, _, _, _, landed = step_body(s, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, landed, DT, X500)
        lowest = max(lowest, s[2])
    assert landed
    assert lowest == 0.0
    assert s[3:6] == (0.0, 0.0, 0.0)
    # Levelled, heading kept: yaw 0.7 survives the touchdown.
    assert s[7] == 0.0 and s[8] == 0.0
    assert 2.0 * math.atan2(s[9], s[6]) == pytest.approx(0.7, abs=0.05)
