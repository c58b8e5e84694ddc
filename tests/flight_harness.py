"""A minimal rigid-body point model for controller-layer tests (no MAVLink, no mock).

Position/velocity in NED, ZYX Euler attitude, body rates following the rate
setpoint through a first-order lag (rate level) or torque/inertia (torque level).
The full 6-DOF mock lives in ``mavdq.sim``; this exists so the controller layer's
tests need nothing but the controller.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import cos, sin

import numpy as np

from mavdq.control.frames import euler_rates
from mavdq.control.types import RateSetpoint, Reference, TorqueSetpoint, VehicleState

G = 9.80665


@dataclass
class PointQuad:
    tau: float = 0.05
    hover_thrust: float = 0.57
    mass: float = 2.0
    inertia: tuple[float, float, float] = (0.0217, 0.0217, 0.04)
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    euler: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rates: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def state(self) -> VehicleState:
        return VehicleState(
            tuple(self.position), tuple(self.velocity), tuple(self.euler), tuple(self.rates)
        )

    def step(self, setpoint: RateSetpoint | TorqueSetpoint, dt: float) -> None:
        """One explicit Euler step (velocity first, position from the new velocity), in
        Python floats: numpy's per-call cost on 3-vectors made it 2.6x slower, and the
        control tests step it ten times a tick."""
        rates = self.rates.tolist()
        if isinstance(setpoint, RateSetpoint):
            k = dt / self.tau
            rates = [w + (c - w) * k for w, c in zip(rates, setpoint.body_rates, strict=True)]
            lift = setpoint.thrust / self.hover_thrust * self.mass * G
        else:
            torque, inertia = setpoint.torque_frd, self.inertia
            rates = [w + t / i * dt for w, t, i in zip(rates, torque, inertia, strict=True)]
            lift = setpoint.thrust_n
        self.rates[:] = rates
        roll, pitch, yaw = self.euler.tolist()
        d_roll, d_pitch, d_yaw = euler_rates((rates[0], rates[1], rates[2]), roll, pitch)
        roll, pitch, yaw = roll + d_roll * dt, pitch + d_pitch * dt, yaw + d_yaw * dt
        self.euler[:] = (roll, pitch, yaw)
        cr, sr, cp, sp = cos(roll), sin(roll), cos(pitch), sin(pitch)
        cy, sy = cos(yaw), sin(yaw)
        down = -lift / self.mass  # the thrust's acceleration along body z, then in NED
        accel = (
            (cy * sp * cr + sy * sr) * down,
            (sy * sp * cr - cy * sr) * down,
            cp * cr * down + G,
        )
        velocity = [v + a * dt for v, a in zip(self.velocity.tolist(), accel, strict=True)]
        self.velocity[:] = velocity
        self.position[:] = [
            x + v * dt for x, v in zip(self.position.tolist(), velocity, strict=True)
        ]


def fly(controller, plant: PointQuad, reference, seconds: float, substeps: int = 10):
    """Run ``controller`` against ``plant`` for ``seconds``; ``reference(t) -> Reference``."""
    dt = controller.dt
    controller.reset(plant.state(), reference(0.0))
    history = []
    for k in range(round(seconds / dt)):
        t = k * dt
        setpoint = controller.update(plant.state(), reference(t))
        for _ in range(substeps):
            plant.step(setpoint, dt / substeps)
        history.append((t, plant.position.copy(), plant.euler.copy(), setpoint))
    return history


def hold(position: tuple[float, float, float], yaw: float = 0.0):
    ref = Reference(position=position, yaw=yaw)
    return lambda t: ref
