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

Both work on each sample's own ``time_boot_ms``. Plain typed Python on the standard library
alone (no asyncio, no MAVLink), compiled with mypyc where the install can (setup.py;
:mod:`mavdq.compiled` chooses, :mod:`.estimate` picks the class): it runs on every
LOCAL_POSITION_NED before the ATTITUDE that follows it can be read
(benchmarks/bench_wire_latency.py). Compiled or not, the same IEEE operations in the same
order: the choice changes speed, never a result.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Protocol

Values = tuple[float, float, float, float, float, float]
"""LOCAL_POSITION_NED's x, y, z (m) and vx, vy, vz (m/s)"""

COUNTER_LOOKBACK_S = 0.1
"""how far back a reset counter's change looks for its jump: PX4 streams ODOMETRY at 30 Hz
(mavlink_main.cpp, the onboard link), so the change comes up to one 33 ms period after
the LOCAL_POSITION_NED that jumped, plus the two streams' jitter"""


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


class GuardSettings(Protocol):
    """The config's ``estimate:`` section (``mavdq.config.schema.EstimateSettings``)."""

    @property
    def reset_min_step_m(self) -> float: ...
    @property
    def reset_gate_sigmas(self) -> float: ...
    @property
    def innovation_tau_s(self) -> float: ...
    @property
    def velocity_consistency_rad_s(self) -> float: ...
    @property
    def max_gap_s(self) -> float: ...


@dataclass(slots=True)
class _GuardState:
    """Everything :class:`EstimateConditioner` learns from a sample, to go back to.

    One is made for every position sample PX4 sends (its ODOMETRY counter turns the
    look-back on): scalars, and references to values nothing changes afterwards, so that
    taking one copies nothing (compiled: one object, its floats unboxed).
    """

    off_n: float
    off_e: float
    off_d: float
    b_n: float
    b_e: float
    b_d: float
    p_hat_n: float
    p_hat_e: float
    p_hat_d: float
    max_velocity_correction: float
    last: tuple[int, Values] | None
    var_xy: float
    var_z: float
    learned_s: float
    counter_reset: bool
    last_innovation: tuple[int, list[float]] | None
    resets: int
    """how many resets had been taken"""
    confirmable: int | None
    """the index of the reset inferred from its step that no counter change confirmed yet"""


@dataclass(slots=True)
class _Recent:
    """A sample of the last COUNTER_LOOKBACK_S: what came, the guard's state before it, and
    its innovation while it was not taken as a reset (a counter may yet say it was one)."""

    time_boot_ms: int
    values: Values
    state: _GuardState | None = None
    innovation: list[float] | None = None
    took_reset: bool = False
    after_gap: bool = False
    """the first sample after a telemetry gap: it has no innovation"""


class EstimateConditioner:
    """Turns each LOCAL_POSITION_NED sample into the one the controller flies on."""

    def __init__(self, settings: GuardSettings) -> None:
        # Copied out as floats: a compiled guard reads its own attributes natively, where
        # every read of the config object would be a Python attribute lookup.
        self._min_step2 = settings.reset_min_step_m**2
        self._gate_sigmas2 = settings.reset_gate_sigmas**2
        self._tau_s = settings.innovation_tau_s
        self._max_gap_s = settings.max_gap_s
        omega = settings.velocity_consistency_rad_s
        self._l1 = 2.0 * omega
        self._l2 = omega * omega
        self.resets: list[EstimateReset] = []
        # The NED axes as scalars, not lists: floats a compiled guard keeps unboxed, and a
        # snapshot (_GuardState) takes without a copy.
        self._off_n = self._off_e = self._off_d = 0.0
        """the sum of every reset's step: subtracted from the reported position"""
        self._b_n = self._b_e = self._b_d = 0.0
        """``b̂``: added to the reported velocity"""
        self.max_velocity_correction = 0.0
        """the largest ``|b̂|`` so far (all three axes), m/s (for the report)"""
        self._last: tuple[int, Values] | None = None
        """the previous sample's time and *corrected* values"""
        self._p_hat_n = self._p_hat_e = self._p_hat_d = 0.0
        """``p̂``: the observer's position"""
        self._var_xy = 0.0
        self._var_z = 0.0
        self._learned_s = 0.0
        """seconds of innovations seen: none is a reset before ``innovation_tau_s``"""
        self._counter_reset = False
        self._last_innovation: tuple[int, list[float]] | None = None
        """the last sample's innovation, while it was not taken as a reset"""
        self._recent: deque[_Recent] = deque()
        """the samples of the last COUNTER_LOOKBACK_S, each with the state before it"""
        self._confirmable: int | None = None
        """the index in ``resets`` of the one inferred from its step that no counter change
        has confirmed yet"""
        self._looking_back = False
        """the recent samples are kept (:meth:`counter_seen`): only an autopilot that sends
        a reset counter can ask the guard to go back"""

    @property
    def offset(self) -> tuple[float, float, float]:
        """The sum of every reset's step, NED metres: subtracted from the reported
        position."""
        return (self._off_n, self._off_e, self._off_d)

    @property
    def velocity_correction(self) -> tuple[float, float, float]:
        """``b̂``, NED m/s: added to the reported velocity."""
        return (self._b_n, self._b_e, self._b_d)

    def restart(self) -> None:
        """Forget the history (an autopilot reboot: a new time base, and a new estimator
        whose counter starts again), keep the offsets."""
        self._last = None
        self._recent.clear()
        self._counter_reset = False
        self._last_innovation = None
        self._confirmable = None

    def counter_seen(self) -> None:
        """The autopilot sends a reset counter (PX4's ODOMETRY): keep the recent samples
        from now on, for :meth:`expect_reset` to go back to. Without one (ArduPilot) that
        bookkeeping would cost more than the guard itself, for nothing."""
        self._looking_back = True

    def _state(self) -> _GuardState:
        return _GuardState(
            self._off_n, self._off_e, self._off_d, self._b_n, self._b_e, self._b_d,
            self._p_hat_n, self._p_hat_e, self._p_hat_d, self.max_velocity_correction,
            self._last, self._var_xy, self._var_z, self._learned_s, self._counter_reset,
            self._last_innovation, len(self.resets), self._confirmable,
        )  # fmt: skip

    def _restore(self, state: _GuardState) -> None:
        self._off_n, self._off_e, self._off_d = state.off_n, state.off_e, state.off_d
        self._b_n, self._b_e, self._b_d = state.b_n, state.b_e, state.b_d
        self._p_hat_n, self._p_hat_e, self._p_hat_d = state.p_hat_n, state.p_hat_e, state.p_hat_d
        self.max_velocity_correction = state.max_velocity_correction
        self._last = state.last
        self._var_xy, self._var_z, self._learned_s = state.var_xy, state.var_z, state.learned_s
        self._counter_reset = state.counter_reset
        self._last_innovation = state.last_innovation
        self._confirmable = state.confirmable
        del self.resets[state.resets :]

    def expect_reset(self) -> None:
        """The autopilot reported a reset (``ODOMETRY.reset_counter`` changed).

        ODOMETRY and LOCAL_POSITION_NED are separate streams, so the jump may already have
        come. A reset inferred from its step within ``max_gap_s`` before, which no change
        has confirmed yet, was this one: the change confirms it (once), and nothing more
        is taken. Else the guard looks back over the last :data:`COUNTER_LOOKBACK_S`, after
        the last reset it took (:meth:`_jump_in_recent`), goes back to the sample where the
        jump came and takes it there, so the velocity observer never saw the jump as
        motion. Otherwise the next sample's innovation is the step, however far inside the
        gate, if it stands out from the noise: PX4's counter also counts attitude and
        velocity resets (EKF2 PublishOdometry sums the quaternion, velocity and position
        reset counts), which move no position; across a telemetry gap it is taken as it is.
        """
        latest = self._last
        confirmable = self._confirmable
        if latest is not None and confirmable is not None:
            since_ms = latest[0] - self.resets[confirmable].time_boot_ms
            if 0 <= since_ms <= 1000.0 * self._max_gap_s:
                self._confirmable = None  # (it confirms one reset, once)
                return
        start = self._jump_in_recent()
        if start is None:
            self._counter_reset = True
            return
        replay = list(self._recent)[start:]
        state = replay[0].state
        assert state is not None  # (every recent sample has been run)
        self._restore(state)
        self._counter_reset = True
        for sample in replay:
            self._run(sample)

    def _jump_in_recent(self) -> int | None:
        """Where in the recent samples the announced reset came, or None (not yet).

        Only samples after the last reset already taken count (a second change is another
        reset). Among them, the innovation that stood out most (by its distance in σ); or,
        when none did, the first sample after a telemetry gap, where the gap branch of
        :meth:`_condition` takes a pending reset as it is.
        """
        best: tuple[float, int] | None = None
        gap: int | None = None
        for k, sample in enumerate(self._recent):
            if sample.took_reset:
                best, gap = None, None
                continue
            if sample.after_gap:
                best, gap = None, k
                continue
            d, before = sample.innovation, sample.state
            if d is None or before is None:
                continue
            # against the noise learnt before it, as _detect_reset judges (the jump's own
            # innovation, and the ones after it, widen the estimate of the noise)
            if self._out_of_noise(d, before.var_xy, before.var_z) is None:
                continue
            var_xy, var_z = max(before.var_xy, 1e-12), max(before.var_z, 1e-12)
            size = max((d[0] * d[0] + d[1] * d[1]) / (2.0 * var_xy), d[2] * d[2] / var_z)
            if best is None or size > best[0]:
                best = (size, k)
        return gap if best is None else best[1]

    def _out_of_noise(self, d: list[float], var_xy: float, var_z: float) -> list[float] | None:
        """The part of an innovation that stands out from the learnt noise (beyond 3 σ):
        the horizontal pair, the vertical, or both; None when neither does. A reset the
        counter announces moves what stands out, and leaves the noise of the other part."""
        horizontal = d[0] * d[0] + d[1] * d[1] > 9.0 * 2.0 * var_xy
        vertical = d[2] * d[2] > 9.0 * var_z
        if not (horizontal or vertical):
            return None
        return [d[0] if horizontal else 0.0, d[1] if horizontal else 0.0, d[2] if vertical else 0.0]

    def condition(self, time_boot_ms: int, values: Values) -> Values:
        """The sample with every reset taken out and the velocity made consistent."""
        if not self._looking_back:
            return self._condition(time_boot_ms, values)
        recent = self._recent
        sample = _Recent(time_boot_ms, values)
        recent.append(sample)
        while recent[0].time_boot_ms < time_boot_ms - 1000.0 * COUNTER_LOOKBACK_S:
            recent.popleft()
        return self._run(sample)

    def _run(self, sample: _Recent) -> Values:
        """Condition ``sample``, keeping the state before it and its innovation (so that a
        counter's change can go back to it, and a second one finds what the first took)."""
        sample.state = state = self._state()
        last = self._last
        dt_s = math.inf if last is None else (sample.time_boot_ms - last[0]) / 1000.0
        sample.after_gap = not 0.0 < dt_s <= self._max_gap_s and last is not None
        out = self._condition(sample.time_boot_ms, sample.values)
        innovation = self._last_innovation
        sample.innovation = None if innovation is None else innovation[1]
        sample.took_reset = len(self.resets) > state.resets
        return out

    def _condition(self, time_boot_ms: int, values: Values) -> Values:
        p = [values[0] - self._off_n, values[1] - self._off_e, values[2] - self._off_d]
        v = (values[3], values[4], values[5])
        last = self._last
        dt = math.inf if last is None else (time_boot_ms - last[0]) / 1000.0
        if last is not None and dt > self._max_gap_s and self._counter_reset:
            # A reset the autopilot announced is taken even across a gap; none is inferred.
            self._counter_reset = False
            prev = last[1]
            d = [p[i] - (prev[i] + 0.5 * (prev[3 + i] + v[i]) * dt) for i in range(3)]
            self._take_reset(time_boot_ms, d, p, "counter")
        if last is None or not 0.0 < dt <= self._max_gap_s:
            # (a pending counter reset waits for the next sample)
            self._p_hat_n, self._p_hat_e, self._p_hat_d = p[0], p[1], p[2]
            self._last_innovation = None
        else:
            self._detect_reset(time_boot_ms, p, v, last[1], dt)
            self._observe(p, v, dt)
        out: Values = (p[0], p[1], p[2], v[0] + self._b_n, v[1] + self._b_e, v[2] + self._b_d)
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
        d = [
            p[0] - (self._p_hat_n + (0.5 * (prev[3] + v[0]) + self._b_n) * dt),
            p[1] - (self._p_hat_e + (0.5 * (prev[4] + v[1]) + self._b_e) * dt),
            p[2] - (self._p_hat_d + (0.5 * (prev[5] + v[2]) + self._b_d) * dt),
        ]
        counter = self._out_of_noise(d, self._var_xy, self._var_z) if self._counter_reset else None
        self._counter_reset = False
        step = [0.0, 0.0, 0.0]
        d_xy2 = d[0] * d[0] + d[1] * d[1]
        d_z2 = d[2] * d[2]
        gate_xy2 = max(self._min_step2, self._gate_sigmas2 * self._var_xy)
        gate_z2 = max(self._min_step2, self._gate_sigmas2 * self._var_z)
        learning = self._learned_s < self._tau_s
        # σ_d is learnt from every innovation, each clipped at the gate (winsorised):
        # noise beyond the gate still widens it, a reset counts once as the gate.
        beta = min(1.0, dt / self._tau_s)
        self._var_xy += beta * (0.5 * (d_xy2 if learning else min(d_xy2, gate_xy2)) - self._var_xy)
        self._var_z += beta * ((d_z2 if learning else min(d_z2, gate_z2)) - self._var_z)
        self._learned_s += dt
        self._last_innovation = (time_boot_ms, d)
        if learning and counter is None:
            return  # the first innovation_tau_s (on the ground) only learn what noise is
        if counter is not None:
            step = counter
        if d_xy2 > gate_xy2:
            step[0], step[1] = d[0], d[1]
        if d_z2 > gate_z2:
            step[2] = d[2]
        if step == [0.0, 0.0, 0.0]:
            return
        self._last_innovation = None
        self._take_reset(time_boot_ms, step, p, "step" if counter is None else "counter")

    def _take_reset(
        self, time_boot_ms: int, step: list[float], p: list[float], source: str
    ) -> None:
        """Subtract ``step`` from this sample's position ``p`` and from every later one; the
        observer's p̂ follows the corrected position, so it does not jump."""
        self._off_n += step[0]
        self._off_e += step[1]
        self._off_d += step[2]
        for i in range(3):
            p[i] -= step[i]
        self._confirmable = len(self.resets) if source == "step" else None
        self.resets.append(EstimateReset(time_boot_ms, (step[0], step[1], step[2]), source))

    def _observe(self, p: list[float], v: tuple[float, float, float], dt: float) -> None:
        """One step of the consistency observer (semi-implicit Euler: stable for
        ``ω Δt`` well below 1, as any loop rate gives)."""
        if self._l2 == 0.0:
            # no observer: the prediction starts from the sample
            self._p_hat_n, self._p_hat_e, self._p_hat_d = p[0], p[1], p[2]
            return
        l1_dt, l2_dt = self._l1 * dt, self._l2 * dt
        # each axis: p̂ += (v + b̂) Δt; e = p − p̂; p̂ += l1 Δt e; b̂ += l2 Δt e
        p_hat = self._p_hat_n + (v[0] + self._b_n) * dt
        e = p[0] - p_hat
        self._p_hat_n = p_hat + l1_dt * e
        self._b_n += l2_dt * e
        p_hat = self._p_hat_e + (v[1] + self._b_e) * dt
        e = p[1] - p_hat
        self._p_hat_e = p_hat + l1_dt * e
        self._b_e += l2_dt * e
        p_hat = self._p_hat_d + (v[2] + self._b_d) * dt
        e = p[2] - p_hat
        self._p_hat_d = p_hat + l1_dt * e
        self._b_d += l2_dt * e
        b_n, b_e, b_d = self._b_n, self._b_e, self._b_d
        size = math.sqrt(b_n * b_n + b_e * b_e + b_d * b_d)
        if size > self.max_velocity_correction:
            self.max_velocity_correction = size

    def counts(self) -> dict[str, object]:
        """For the report: the resets and how far the velocity had to be corrected."""
        return {
            "resets": len(self.resets),
            "reset_events": [r.as_dict() for r in self.resets],
            "max_velocity_correction_m_s": round(self.max_velocity_correction, 4),
        }
