"""The autopilot's body-rate loop, after PX4 ``src/lib/rate_control/rate_control.cpp``.

``torque = P·e + I∫e − D·ω̇ + FF·ω_sp`` per axis, on torque normalised by the
allocator; the integral is frozen while landed, reduced for large errors
(PX4's 400°/s ``i_factor``), clamped to the integrator limit, and not pushed
further into an axis the allocator reported saturated (anti-windup).

Beyond PX4's library, for a mock that behaves like SITL seen from outside:
- the measured rate is first-order low-passed (PX4 ``IMU_GYRO_CUTOFF``) and ω̇ is
  the low-passed derivative (``IMU_DGYRO_CUTOFF``), both simplified to first order;
- the setpoint may be acceleration-limited (ArduPilot ``ATC_ACCEL_*_MAX`` input
  shaping), which is what makes yaw look acceleration-limited from outside.
"""

from __future__ import annotations

import math

from mavdq.rotations import Vec3
from mavdq.sim.physics.allocation import NO_SATURATION, Saturation
from mavdq.sim.physics.params import RateControl

I_FACTOR_RATE = math.radians(400.0)  # PX4 RateControl::updateIntegral


def _lowpass_alpha(cutoff_hz: float, dt: float) -> float:
    return 1.0 if cutoff_hz <= 0.0 else 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)


class RateController:
    """PX4-style rate PID; ``update`` is called once per rate-loop tick with its ``dt``.

    The reference form: ``Plant._run`` inlines ``update`` on this object's state
    (tests/sim/test_physics_fused.py holds the two equal, bit for bit).
    """

    __slots__ = (
        "_a_d",
        "_a_g",
        "_accel",
        "_accel_limit",
        "_d",
        "_dt",
        "_ff",
        "_gyro",
        "_i",
        "_int",
        "_int_lim",
        "_p",
        "_prev_gyro",
        "_rate_limit",
        "_sat",
        "_shaped",
    )

    def __init__(self, cfg: RateControl, dt: float) -> None:
        self._p = cfg.p
        self._i = cfg.i
        self._d = cfg.d
        self._ff = cfg.ff
        self._int_lim = cfg.integrator_limit
        self._rate_limit = cfg.rate_limit_rad_s
        self._accel_limit = tuple(a * dt for a in cfg.accel_limit_rad_s2)
        self._dt = dt
        self._a_g = _lowpass_alpha(cfg.gyro_cutoff_hz, dt)
        self._a_d = _lowpass_alpha(cfg.dterm_cutoff_hz, dt)
        self.reset()

    def reset(self, rates: Vec3 = (0.0, 0.0, 0.0)) -> None:
        """Forget integrals, filters and shaping (disarm, reset)."""
        self._int = [0.0, 0.0, 0.0]
        self._gyro = list(rates)
        self._prev_gyro = list(rates)
        self._accel = [0.0, 0.0, 0.0]
        self._shaped = [0.0, 0.0, 0.0]
        self._sat: Saturation = NO_SATURATION

    def reset_integral(self) -> None:
        self._int = [0.0, 0.0, 0.0]

    def set_saturation(self, sat: Saturation) -> None:
        """What the allocator could not deliver: ``(+r, +p, +y, −r, −p, −y)``."""
        self._sat = sat

    @property
    def integral(self) -> Vec3:
        return (self._int[0], self._int[1], self._int[2])

    @property
    def shaped_setpoint(self) -> Vec3:
        return (self._shaped[0], self._shaped[1], self._shaped[2])

    def update(self, rates: Vec3, setpoint: Vec3, landed: bool) -> Vec3:
        """Normalised torque ``(roll, pitch, yaw)`` for measured ``rates`` and ``setpoint``."""
        dt = self._dt
        a_g = self._a_g
        a_d = self._a_d
        gyro = self._gyro
        prev = self._prev_gyro
        accel = self._accel
        shaped = self._shaped
        integ = self._int
        sat = self._sat
        kp, ki, kd, kff = self._p, self._i, self._d, self._ff
        rate_limit, accel_step, int_lim = self._rate_limit, self._accel_limit, self._int_lim
        out = [0.0, 0.0, 0.0]
        for i in (0, 1, 2):
            lim = rate_limit[i]
            sp = setpoint[i]
            sp = lim if sp > lim else (-lim if sp < -lim else sp)
            step = accel_step[i]
            if step > 0.0:
                last = shaped[i]
                if sp > last + step:
                    sp = last + step
                elif sp < last - step:
                    sp = last - step
            shaped[i] = sp
            g = gyro[i] + a_g * (rates[i] - gyro[i])
            accel[i] += a_d * ((g - prev[i]) / dt - accel[i])
            prev[i] = gyro[i] = g
            err = sp - g
            out[i] = kp[i] * err + integ[i] - kd[i] * accel[i] + kff[i] * sp
            if landed:
                continue
            if (sat[i] and err > 0.0) or (sat[i + 3] and err < 0.0):
                err = 0.0  # do not push further into a saturated direction
            f = err / I_FACTOR_RATE
            f = 1.0 - f * f
            if f < 0.0:
                f = 0.0
            v = integ[i] + f * ki[i] * err * dt
            lim = int_lim[i]
            integ[i] = lim if v > lim else (-lim if v < -lim else v)
        return (out[0], out[1], out[2])
