"""Keep the controller calm on a navigation estimate that resets or disagrees with itself.

Two things a real EKF does that the paper's error states (``e_x1 = ξ − r``,
``e_x2 = ξ' − r'``) do not expect (DESIGN §7):

- **Position resets.** A GPS glitch or a heading reset makes ``LOCAL_POSITION_NED`` jump
  while the vehicle does not move. PX4 says so in ``ODOMETRY.reset_counter``; ArduPilot
  says nothing on the link. A reset is seen as a position step that the velocity does
  not explain: the innovation ``d = p_k − (p_{k−1} + ½(v_{k−1} + v_k) Δt)`` beyond
  ``max(reset_min_step_m, reset_gate_sigmas · σ_d)``, where ``σ_d`` is the usual
  innovation's RMS (so sensor noise is never taken for a reset). The step is then
  subtracted from every later position: the mission's frame moves with the estimate's,
  as PX4's own position controller shifts its setpoint on a reset, and the vehicle
  does not lunge. A single-sample spike gives two opposite steps: it is ignored.
- **Position and velocity that disagree.** On PX4 SIH ``y`` moved 3 m from the integral
  of its own ``vy`` in 25 s. Fed as they are, the velocity error enters ``u_N = −K e``
  at the channel input and holds the vehicle off its reference by about ``k2/k1`` times
  that error. A second-order observer ``p̂' = v + b̂ + l1 (p − p̂)``, ``b̂' = l2 (p − p̂)``
  (``l1 = 2ω``, ``l2 = ω²``, a critically damped pair at ``velocity_consistency_rad_s``)
  estimates the low-frequency disagreement ``b̂``; the velocity flown on is ``v + b̂``,
  which below ``ω`` is the position's own rate of change and above it the reported
  velocity. When the estimate is consistent ``b̂`` stays near zero.

Both work on each sample's own ``time_boot_ms``. Pure Python: no asyncio, no MAVLink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavdq.config.schema import EstimateSettings

Values = tuple[float, float, float, float, float, float]
"""LOCAL_POSITION_NED's x, y, z (m) and vx, vy, vz (m/s)"""


@dataclass(frozen=True, slots=True)
class EstimateReset:
    """One reset of the position estimate, as the flight's report lists it."""

    time_boot_ms: int
    step_ned: tuple[float, float, float]
    """how far the estimate jumped, NED metres (now subtracted from every position)"""
    source: str
    """``"step"`` (inferred from the innovation) or ``"counter"`` (the autopilot said so)"""

    def as_dict(self) -> dict[str, object]:
        return {
            "time_boot_ms": self.time_boot_ms,
            "step_ned_m": [round(v, 4) for v in self.step_ned],
            "source": self.source,
        }


class EstimateConditioner:
    """Turns each LOCAL_POSITION_NED sample into the one the controller flies on."""

    def __init__(self, settings: EstimateSettings) -> None:
        self.settings = settings
        omega = settings.velocity_consistency_rad_s
        self._l1 = 2.0 * omega
        self._l2 = omega * omega
        self.resets: list[EstimateReset] = []
        self.offset = [0.0, 0.0, 0.0]
        """the sum of every reset's step: subtracted from the reported position"""
        self.velocity_correction = [0.0, 0.0, 0.0]
        """``b̂``: added to the reported velocity"""
        self.max_velocity_correction = 0.0
        """the largest ``|b̂|`` so far (all three axes), m/s (for the report)"""
        self._last: tuple[int, Values] | None = None
        """the previous sample's time and *corrected* values"""
        self._p_hat = [0.0, 0.0, 0.0]
        self._var_xy = 0.0
        self._var_z = 0.0
        self._learned_s = 0.0
        """seconds of innovations seen: none is a reset before ``innovation_tau_s``"""
        self._counter_reset = False
        self._last_innovation: tuple[int, list[float]] | None = None
        """the last sample's innovation, while it was not taken as a reset"""

    def restart(self) -> None:
        """Forget the history (an autopilot reboot: a new time base), keep the offsets."""
        self._last = None

    def expect_reset(self) -> None:
        """The autopilot reported a reset (``ODOMETRY.reset_counter`` changed).

        ODOMETRY and LOCAL_POSITION_NED are separate streams, so the jump may already have
        come: if the last sample's innovation stood out from the noise (beyond 3 σ) and was
        not taken, it is taken now, for every later sample. Otherwise the next sample's
        innovation is the step, however far inside the gate, if it stands out from the
        noise: PX4's counter also counts attitude and velocity resets (EKF2
        PublishOdometry sums the quaternion, velocity and position reset counts), which
        move no position; across a telemetry gap it is taken as it is.
        """
        last = self._last_innovation
        self._last_innovation = None
        if last is not None:
            time_boot_ms, d = last
            if self._out_of_noise(d):
                self._take_reset(time_boot_ms, d, None, "counter")
                return
        self._counter_reset = True

    def _out_of_noise(self, d: list[float]) -> bool:
        """Whether an innovation stands out from the learnt noise (beyond 3 σ)."""
        horizontal, vertical = d[0] * d[0] + d[1] * d[1], d[2] * d[2]
        return horizontal > 9.0 * 2.0 * self._var_xy or vertical > 9.0 * self._var_z

    def condition(self, time_boot_ms: int, values: Values) -> Values:
        """The sample with every reset taken out and the velocity made consistent."""
        off = self.offset
        p = [values[0] - off[0], values[1] - off[1], values[2] - off[2]]
        v = (values[3], values[4], values[5])
        last = self._last
        dt = math.inf if last is None else (time_boot_ms - last[0]) / 1000.0
        if last is not None and dt > self.settings.max_gap_s and self._counter_reset:
            # A reset the autopilot announced is taken even across a gap; none is inferred.
            self._counter_reset = False
            prev = last[1]
            d = [p[i] - (prev[i] + 0.5 * (prev[3 + i] + v[i]) * dt) for i in range(3)]
            self._take_reset(time_boot_ms, d, p, "counter")
        if last is None or not 0.0 < dt <= self.settings.max_gap_s:
            self._p_hat = list(p)  # (a pending counter reset waits for the next sample)
            self._last_innovation = None
        else:
            self._detect_reset(time_boot_ms, p, v, last[1], dt)
            self._observe(p, v, dt)
        b = self.velocity_correction
        out: Values = (p[0], p[1], p[2], v[0] + b[0], v[1] + b[1], v[2] + b[2])
        self._last = (time_boot_ms, (p[0], p[1], p[2], v[0], v[1], v[2]))
        return out

    def _detect_reset(
        self, time_boot_ms: int, p: list[float], v: tuple[float, float, float],
        prev: Values, dt: float,
    ) -> None:  # fmt: skip
        """Innovation against the prediction; a step beyond the gate is a reset."""
        # Predicted from the observer's smoothed p̂ rather than the previous raw sample: the
        # innovation then carries one sample's noise, not the difference of two (σ 0.052
        # against 0.071 m for 0.05 m of position noise), and the gate can be tighter.
        b, p_hat = self.velocity_correction, self._p_hat
        d = [p[i] - (p_hat[i] + (0.5 * (prev[3 + i] + v[i]) + b[i]) * dt) for i in range(3)]
        s = self.settings
        counter = self._counter_reset and self._out_of_noise(d)
        self._counter_reset = False
        step = [0.0, 0.0, 0.0]
        d_xy2 = d[0] * d[0] + d[1] * d[1]
        d_z2 = d[2] * d[2]
        gate_xy2 = max(s.reset_min_step_m**2, s.reset_gate_sigmas**2 * self._var_xy)
        gate_z2 = max(s.reset_min_step_m**2, s.reset_gate_sigmas**2 * self._var_z)
        learning = self._learned_s < s.innovation_tau_s
        # σ_d is learnt from every innovation, each clipped at the gate (winsorised):
        # noise beyond the gate still widens it, a reset counts once as the gate.
        beta = min(1.0, dt / s.innovation_tau_s)
        self._var_xy += beta * (0.5 * (d_xy2 if learning else min(d_xy2, gate_xy2)) - self._var_xy)
        self._var_z += beta * ((d_z2 if learning else min(d_z2, gate_z2)) - self._var_z)
        self._learned_s += dt
        self._last_innovation = (time_boot_ms, d)
        if learning and not counter:
            return  # the first innovation_tau_s (on the ground) only learn what noise is
        if counter or d_xy2 > gate_xy2:
            step[0], step[1] = d[0], d[1]
        if counter or d_z2 > gate_z2:
            step[2] = d[2]
        if step == [0.0, 0.0, 0.0]:
            return
        self._last_innovation = None
        self._take_reset(time_boot_ms, step, p, "counter" if counter else "step")

    def _take_reset(
        self, time_boot_ms: int, step: list[float], p: list[float] | None, source: str
    ) -> None:
        """Subtract ``step`` from this sample's position ``p`` (None: it was already flown)
        and from every later one; the observer's p̂ follows the corrected position, so it
        does not jump."""
        for i in range(3):
            self.offset[i] += step[i]
            if p is not None:
                p[i] -= step[i]
        last = self._last
        if p is None and last is not None:  # the next innovation is against it, corrected
            t, v = last
            self._last = (t, (v[0] - step[0], v[1] - step[1], v[2] - step[2], v[3], v[4], v[5]))
        self.resets.append(EstimateReset(time_boot_ms, (step[0], step[1], step[2]), source))

    def _observe(self, p: list[float], v: tuple[float, float, float], dt: float) -> None:
        """One step of the consistency observer (semi-implicit Euler: stable for
        ``ω Δt`` well below 1, as any loop rate gives)."""
        if self._l2 == 0.0:
            self._p_hat = list(p)  # no observer: the prediction starts from the sample
            return
        b, p_hat = self.velocity_correction, self._p_hat
        for i in range(3):
            p_hat[i] += (v[i] + b[i]) * dt
            e = p[i] - p_hat[i]
            p_hat[i] += self._l1 * dt * e
            b[i] += self._l2 * dt * e
        size = math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
        if size > self.max_velocity_correction:
            self.max_velocity_correction = size

    def counts(self) -> dict[str, object]:
        """For the report: the resets and how far the velocity had to be corrected."""
        return {
            "resets": len(self.resets),
            "reset_events": [r.as_dict() for r in self.resets],
            "max_velocity_correction_m_s": round(self.max_velocity_correction, 4),
        }
