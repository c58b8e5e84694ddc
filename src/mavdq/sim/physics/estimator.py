"""The navigation estimate's own errors: what an EKF adds on top of sensor noise.

PX4's SIH/EKF shows an offboard client a horizontal position that wanders from the
truth, a velocity whose error is independent of the position's (so the position is not
the integral of the velocity), and now and then a position reset (DESIGN §7). Each
error is a first-order Gauss-Markov process per horizontal axis, discretised exactly
over the time since the last read (``x ← a x + σ √(1 − a²) n``, ``a = exp(−Δt/τ)``),
so reading more or less often samples the same process. The position's passes one
more first-order lag (``position_wander_smoothing_s``): an EKF's position error is
smooth between fixes, where a bare Gauss-Markov process moves like white velocity
noise; its driving σ is scaled so that the smoothed wander keeps the configured RMS.
A reset adds a step to the position error that stays (the EKF snapped to another fix):
the estimate jumps, the vehicle does not.
"""

from __future__ import annotations

import math

import numpy as np

from mavdq.sim.physics.params import Estimator

Offsets = tuple[tuple[float, float, float], tuple[float, float, float]]
"""(position error, velocity error), NED, added to the measured state."""

_ZERO: Offsets = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


class EstimatorErrors:
    """Seeded estimate errors, advanced to the plant time of each read."""

    def __init__(self, cfg: Estimator, rng: np.random.Generator) -> None:
        self._cfg = cfg
        self._rng = rng
        self._t: float | None = None
        self._armed_at: float | None = None
        self._scheduled = sorted(cfg.scheduled, key=lambda r: r.at_s)
        self._next_scheduled = 0
        self._next_random = self._draw_interval()
        self._offsets = _ZERO
        self.resets = 0
        """position resets so far (random and scheduled)"""
        self.reset_log: list[tuple[float, tuple[float, float, float]]] = []
        """(plant time, step NED) of each reset, for tests and logs"""
        self._z_step = 0.0
        # Start from the stationary distribution: a vehicle boots with its estimate
        # already as wrong as it will be on average.
        tau, smooth = cfg.position_wander_tau_s, cfg.position_wander_smoothing_s
        self._driving_sigma = cfg.position_wander_m * math.sqrt((tau + smooth) / tau)
        """σ of the unsmoothed wander: RMS after a lag of T on a GM of τ is σ √(τ/(τ+T))"""
        s_d, s_p, s_v = self._driving_sigma, cfg.position_wander_m, cfg.velocity_error_m_s
        n = rng.standard_normal(6)
        self._driving = [s_d * float(n[0]), s_d * float(n[1])]
        self._position = [s_p * float(n[4]), s_p * float(n[5])]
        self._velocity = [s_v * float(n[2]), s_v * float(n[3])]
        self._steps = [0.0, 0.0]
        """the sum of the resets' horizontal steps so far"""

    def _draw_interval(self) -> float:
        mean = self._cfg.reset_interval_s
        return math.inf if mean <= 0.0 else float(self._rng.exponential(mean))

    def armed_at(self, t: float) -> None:
        """The first arming: scheduled resets count from it."""
        if self._armed_at is None:
            self._armed_at = t

    def _reset(self, t: float, step: tuple[float, float, float]) -> None:
        self._steps[0] += step[0]
        self._steps[1] += step[1]
        self._z_step += step[2]
        self.resets += 1
        self.reset_log.append((t, step))

    def _random_step(self) -> tuple[float, float, float]:
        low, high = self._cfg.reset_step_m
        length = float(self._rng.uniform(low, high))
        heading = float(self._rng.uniform(0.0, 2.0 * math.pi))
        return (length * math.cos(heading), length * math.sin(heading), 0.0)

    def at(self, t: float) -> Offsets:
        """The errors at plant time ``t`` (the same ``t`` twice: the same errors)."""
        last = self._t
        if last is not None and t <= last:
            return self._offsets
        self._t = t
        cfg = self._cfg
        if last is not None:
            dt = t - last
            n = self._rng.standard_normal(4)
            for values, sigma, tau, k in (
                (self._driving, self._driving_sigma, cfg.position_wander_tau_s, 0),
                (self._velocity, cfg.velocity_error_m_s, cfg.velocity_error_tau_s, 2),
            ):
                a = math.exp(-dt / tau)
                b = sigma * math.sqrt(1.0 - a * a)
                values[0] = a * values[0] + b * float(n[k])
                values[1] = a * values[1] + b * float(n[k + 1])
            smooth = cfg.position_wander_smoothing_s
            a_s = math.exp(-dt / smooth) if smooth > 0.0 else 0.0
            for i in (0, 1):
                self._position[i] = a_s * self._position[i] + (1.0 - a_s) * self._driving[i]
            self._next_random -= dt
            while self._next_random <= 0.0:
                self._reset(t, self._random_step())
                self._next_random += self._draw_interval()
        armed = self._armed_at
        while armed is not None and self._next_scheduled < len(self._scheduled):
            due = self._scheduled[self._next_scheduled]
            if armed + due.at_s > t:
                break
            self._reset(t, due.step_m)
            self._next_scheduled += 1
        p, v, steps = self._position, self._velocity, self._steps
        self._offsets = ((p[0] + steps[0], p[1] + steps[1], self._z_step), (v[0], v[1], 0.0))
        return self._offsets
