"""The mock autopilot's plant: airframe + inner loops + disturbances, stepped in lockstep.

Per physics step (500 Hz by default), in this order:

1. every ``physics_rate_hz / inner_loop.rate_hz`` steps, the inner loop runs on
   the state at the start of the step: setpoints whose transport delay has
   elapsed become active; the attitude controller (attitude mode) and the rate
   controller (rate and attitude modes) make a normalised torque, or the torque
   input is mapped to it (torque mode); the allocator makes motor commands and
   reports saturation back to the rate controller;
2. the motors lag towards their commands; the rotors give thrust and torque;
3. disturbances add force (NED) and wind velocity; the rigid body steps.

Every setpoint is held until replaced, like a real rate loop; failsafes on stale
setpoints belong to the MAVLink face. Same config + same seed + same calls ->
the same trajectory, with disturbances off or on.

``Plant._run`` runs these stages fused into one loop, in :mod:`.kernel` (the
lockstep mock must run >= 100x real time, benchmarks/bench_sim.py; compiled by mypyc
when installed, see :mod:`.kernel_select`); the stage modules stay the reference forms, and
tests/sim/test_physics_fused.py checks the fused loop against them bit for bit.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np

from mavdq.rotations import Quat, Vec3, quat_to_euler
from mavdq.sim.physics.allocation import (
    NO_SATURATION,
    Allocator,
    Motors4,
    effectiveness,
    normalised_mix,
)
from mavdq.sim.physics.attitude_control import AttitudeController
from mavdq.sim.physics.disturbances import Disturbances
from mavdq.sim.physics.estimator import EstimatorErrors
from mavdq.sim.physics.kernel_select import (
    ATTITUDE_MODE,
    RATE_MODE,
    TORQUE_MODE,
    clamp01,
    run_steps,
)
from mavdq.sim.physics.motors import MotorLag, RotorForces
from mavdq.sim.physics.params import MockConfig
from mavdq.sim.physics.rate_control import I_FACTOR_RATE, RateController
from mavdq.sim.physics.rigid_body import BodyParams, BodyState, G, level_state
from mavdq.sim.physics.sensors import Kinematics, SensorModel
from mavdq.sim.physics.state import PlantState

_ZERO4: Motors4 = (0.0, 0.0, 0.0, 0.0)
_Payload = tuple[float, ...] | tuple[Quat, float, Vec3]
"""A queued setpoint: rates and thrust, attitude (q, thrust, feed-forward rates) or torque."""
_STEP_EPS = 1e-6  # physics steps: float slack when a caller computes t = t0 + n·dt


def _finite(name: str, values: tuple[float, ...]) -> None:
    if math.isfinite(sum(values)):  # inf and NaN propagate: a finite sum has finite terms
        return
    if not all(math.isfinite(v) for v in values):  # (or the finite terms overflowed)
        raise ValueError(f"{name}: expected finite numbers, got {values!r}")


class Plant:
    """A quadrotor and its autopilot's inner loops, stepped on a virtual clock.

    ``seed`` feeds three independent streams (disturbances, sensors, and
    :attr:`telemetry_rng` for the MAVLink face), so reading the state more or
    less often never changes the trajectory.
    """

    def __init__(
        self, cfg: MockConfig, seed: int = 0, kernel: Callable[..., None] | None = None
    ) -> None:
        """``kernel``: the stepping kernel's ``run_steps`` (default: kernel_select's choice)."""
        self.config = cfg
        self._kernel = run_steps if kernel is None else kernel
        pc = cfg.plant
        sc = cfg.scenario
        af = pc.airframe
        self.physics_dt = pc.physics_dt
        self._decimation = pc.rate_loop_decimation
        self.rate_loop_dt = self.physics_dt * self._decimation
        # spawn(4)'s first three children are spawn(3)'s: the estimator's stream was added
        # without changing any other stream of a seed.
        dist_seq, sensor_seq, telemetry_seq, estimator_seq = np.random.SeedSequence(seed).spawn(4)
        self.telemetry_rng = np.random.default_rng(telemetry_seq)
        """Random stream reserved for the MAVLink face (telemetry gaps), seeded with the plant."""

        me = sc.model_error
        ixx, iyy, izz = (i * f for i, f in zip(af.inertia_kg_m2, me.inertia_factor, strict=True))
        dx, dy, dz = af.linear_drag_n_per_m_s
        self._body_params = BodyParams(af.mass_kg * me.mass_factor, ixx, iyy, izz, dx, dy, dz)
        self._forces = RotorForces.build(af, sc.motor_efficiency, sc.cg_offset_m)
        self._lag = MotorLag.for_step(pc.motors, self.physics_dt)
        self._alloc = Allocator.for_airframe(af, pc.allocation.yaw_margin)
        self._rate_ctrl = RateController(pc.rate_control, self.rate_loop_dt)
        self._att_ctrl = AttitudeController(pc.attitude_control)
        self._boost = pc.angle_boost
        self._boost_enabled = bool(pc.angle_boost.enabled)
        self._dist = Disturbances(sc, self.physics_dt, np.random.default_rng(dist_seq))
        self._sensors = SensorModel(sc.sensors, np.random.default_rng(sensor_seq))
        self.estimator = (
            None
            if sc.estimator is None
            else EstimatorErrors(sc.estimator, np.random.default_rng(estimator_seq))
        )
        """The navigation estimate's own errors (scenario ``estimator``), or None."""
        self._sp_delay = pc.inner_loop.setpoint_delay_s
        self._torque_delay = pc.inner_loop.torque_input_delay_s
        # (τx, τy, τz, T) -> normalised (roll, pitch, yaw, collective), nominal airframe:
        # the inverse of what the allocator's controls deliver at full thrust per motor.
        delivered = af.max_thrust_per_motor_n * effectiveness(af) @ normalised_mix(af)
        inv = np.linalg.inv(delivered)
        self._wrench_to_controls = tuple(tuple(float(v) for v in row) for row in inv)
        wind_down = sc.wind.force_ned_n[2]
        self.hover_thrust = (self._body_params.mass * G + wind_down) / sum(self._forces.thrust)
        """True normalised collective that balances weight (+ steady vertical wind force).

        Exact when motor losses are symmetric; the rate loop trims asymmetric ones.
        """
        self.reported_hover_thrust = pc.reported_hover_thrust
        """What the autopilot's parameter claims (``MPC_THR_HOVER`` / ``MOT_THST_HOVER``)."""

        self._k = 0
        self.t = 0.0
        """Simulated seconds: the count of physics steps times ``physics_dt`` (read only).

        A plain attribute, kept equal to ``k * physics_dt`` by the stepper, because the
        MAVLink face reads the clock dozens of times per telemetry tick.
        """
        self._armed = False
        self._consts = self._stepper_constants()
        self.reset()

    # --- clock -------------------------------------------------------------------

    def step(self, dt: float) -> None:
        """Advance by ``dt`` seconds (whole physics steps)."""
        self.advance_to(self.t + dt)

    def advance_to(self, t: float) -> None:
        """Run whole physics steps until the next one would pass ``t``."""
        n = math.floor((t - self.t) / self.physics_dt + _STEP_EPS)
        if n > 0:
            self._run(n)

    def run_steps(self, n: int) -> None:
        """Run ``n`` whole physics steps (none when ``n <= 0``)."""
        if n > 0:
            self._run(n)

    # --- inputs ------------------------------------------------------------------

    def set_armed(self, armed: bool) -> None:
        """Disarmed: motor commands are zero and the rate loop forgets its integrals."""
        if armed != self._armed:
            self._rate_ctrl.reset(self._rates())
        self._armed = bool(armed)  # (the compiled kernel takes exactly a bool)
        if armed:
            self._first_armed()

    def _first_armed(self) -> None:
        """Scenario events timed from the first arming are placed now (later ones: no-op)."""
        self._dist.armed_at(self.t)
        if self.estimator is not None:
            self.estimator.armed_at(self.t)

    @property
    def armed(self) -> bool:
        return self._armed

    def set_angle_boost(self, enabled: bool) -> None:
        """ArduPilot's thrust / cos(tilt) on rate and attitude inputs (off for PX4)."""
        self._boost_enabled = bool(enabled)

    def set_rate_setpoint(self, rates_frd: Vec3, thrust: float) -> None:
        """Body rates (rad/s, FRD) and normalised collective thrust (clamped to 0..1)."""
        p, q, r = rates_frd
        if not math.isfinite(p + q + r + thrust):  # _finite's test, inlined: 100 Hz+
            _finite("rates", (p, q, r, thrust))
        self._queue.append((self.t + self._sp_delay, RATE_MODE, (p, q, r, clamp01(thrust))))

    def set_attitude_setpoint(
        self, quaternion: Quat, thrust: float, body_rates_ff: Vec3 = (0.0, 0.0, 0.0)
    ) -> None:
        """Attitude (w, x, y, z; body FRD -> NED), thrust 0..1, feed-forward body rates."""
        _finite("attitude", (*quaternion, thrust, *body_rates_ff))
        w, x, y, z = quaternion
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if norm < 1e-6:
            raise ValueError("attitude: zero quaternion")
        q_sp = (w / norm, x / norm, y / norm, z / norm)
        ff = (body_rates_ff[0], body_rates_ff[1], body_rates_ff[2])
        self._enqueue(self._sp_delay, ATTITUDE_MODE, (q_sp, clamp01(thrust), ff))

    def set_torque_input(self, torque_frd_nm: Vec3, thrust_n: float) -> None:
        """Body torque (N·m, FRD) and total thrust (N): mixing, saturation and motor lag only."""
        _finite("torque", (*torque_frd_nm, thrust_n))
        w = self._wrench_to_controls
        v = (*torque_frd_nm, thrust_n)
        controls = tuple(sum(row[j] * v[j] for j in range(4)) for row in w)
        self._enqueue(self._torque_delay, TORQUE_MODE, controls)

    def _enqueue(self, delay: float, mode: int, payload: _Payload) -> None:
        self._queue.append((self.t + delay, mode, payload))

    # --- state -------------------------------------------------------------------

    def reset(
        self,
        position_ned: Vec3 = (0.0, 0.0, 0.0),
        yaw: float = 0.0,
        airborne: bool = False,
        thrust_for_hover: bool = False,
    ) -> None:
        """Put the vehicle at rest (clock keeps running).

        ``airborne=False`` puts it on the ground below ``position_ned``;
        ``thrust_for_hover=True`` (airborne only) arms it and starts it hovering:
        motors at the true hover thrust and a held zero-rate setpoint.
        """
        n, e, d = position_ned
        if thrust_for_hover and not airborne:
            raise ValueError("reset: thrust_for_hover needs airborne=True")
        self._body: BodyState = level_state(n, e, d if airborne else 0.0, yaw)
        self._landed = not airborne
        self._accel: Vec3 = (0.0, 0.0, 0.0)
        self._queue: deque[tuple[float, int, _Payload]] = deque()
        self._rate_ctrl.reset()
        hover = self.hover_thrust if thrust_for_hover else 0.0
        self._mode = RATE_MODE
        self._active: _Payload = (0.0, 0.0, 0.0, hover)
        if thrust_for_hover:
            self._armed = True
            self._first_armed()
            self._cmd, _ = self._alloc.allocate(0.0, 0.0, 0.0, hover)
        else:
            self._cmd = _ZERO4
        self._motors: Motors4 = self._cmd

    def _rates(self) -> Vec3:
        s = self._body
        return (s[10], s[11], s[12])

    def true_state(self) -> PlantState:
        pn, pe, pd, vn, ve, vd, w, x, y, z, p, q, r = self._body
        a0, a1, a2 = a = self._accel
        # quat_to_euler(q), unrolled
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        sp = 2.0 * (w * y - z * x)
        pitch = math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp))
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return PlantState(
            self.t,
            (pn, pe, pd),
            (vn, ve, vd),
            (w, x, y, z),
            (p, q, r),
            (roll, pitch, yaw),
            a,
            self._specific_force(a0, a1, a2),
            self._cmd,
            self._motors,
            self._landed,
            self._armed,
        )

    def _specific_force(self, a0: float, a1: float, a2: float) -> Vec3:
        """``quat_rotate_inverse(q, a - g)``: what an accelerometer reads, body FRD."""
        s = self._body
        w = s[6]
        cx, cy, cz = -s[7], -s[8], -s[9]  # quat_rotate by the conjugate, unrolled
        fz = a2 - G
        tx = 2.0 * (cy * fz - cz * a1)
        ty = 2.0 * (cz * a0 - cx * fz)
        tz = 2.0 * (cx * a1 - cy * a0)
        return (
            a0 + w * tx + (cy * tz - cz * ty),
            a1 + w * ty + (cz * tx - cx * tz),
            fz + w * tz + (cx * ty - cy * tx),
        )

    def measured_state(self) -> PlantState:
        """The true state through the scenario's sensor noise and bias (and the
        estimator's errors, when the scenario has them)."""
        sensors = self._sensors
        if sensors.silent:
            state = self.true_state()
        else:
            a0, a1, a2 = a = self._accel
            state = sensors.measure_body(
                self.t,
                self._body,
                a,
                self._specific_force(a0, a1, a2),
                self._cmd,
                self._motors,
                self._landed,
                self._armed,
            )
        if self.estimator is None:
            return state
        (dn, de, dd), (dvn, dve, dvd) = self.estimator.at(self.t)
        (n, e, d), (vn, ve, vd) = state.position_ned, state.velocity_ned
        return state._replace(
            position_ned=(n + dn, e + de, d + dd),
            velocity_ned=(vn + dvn, ve + dve, vd + dvd),
        )

    def measured_kinematics(self) -> Kinematics:
        """``measured_state()``'s position, velocity, quaternion, rates and Euler angles only.

        The MAVLink face's per-tick read: one noise draw, as ``measured_state`` makes,
        without building the accelerations and motor outputs telemetry never shows.
        """
        s = self._body
        sensors = self._sensors
        if not sensors.silent:
            measured = sensors.measure_kinematics(s)
        else:
            q = (s[6], s[7], s[8], s[9])
            measured = (
                (s[0], s[1], s[2]), (s[3], s[4], s[5]), q, (s[10], s[11], s[12]), quat_to_euler(q)
            )  # fmt: skip
        if self.estimator is None:
            return measured
        (dn, de, dd), (dvn, dve, dvd) = self.estimator.at(self.t)
        (n, e, d), (vn, ve, vd), q, rates, euler = measured
        return ((n + dn, e + de, d + dd), (vn + dvn, ve + dve, vd + dvd), q, rates, euler)

    @property
    def landed(self) -> bool:
        """On the ground (the contact model's flag; no sensor noise on it)."""
        return self._landed

    @property
    def turbulence_velocity_ned(self) -> Vec3:
        """The scenario's turbulent wind (m/s, NED) at the last step; zero without turbulence."""
        return self._dist.turbulence_velocity_ned

    @property
    def rate_control_integral(self) -> Vec3:
        """The rate loop's integrator (normalised torque), for logs and tests."""
        return self._rate_ctrl.integral

    # --- stepping ----------------------------------------------------------------

    def _stepper_constants(self) -> tuple[float, ...]:
        """Every coefficient the kernel needs, flat, in its unpacking order (fixed at build)."""
        rc = self._rate_ctrl
        bp = self._body_params
        f = self._forces
        dt = self.physics_dt
        return (
            dt, rc._dt, rc._a_g, rc._a_d,
            *rc._p, *rc._i, *rc._d, *rc._ff,
            *rc._rate_limit, *rc._accel_limit, *rc._int_lim,
            *(v for row in self._alloc.mix for v in row),
            self._lag.alpha_up, self._lag.alpha_down,
            *f.thrust, *f.roll, *f.pitch, *f.yaw,
            bp.ixx, bp.iyy, bp.izz, bp.izz - bp.iyy, bp.ixx - bp.izz, bp.iyy - bp.ixx,
            bp.drag_x, bp.drag_y, bp.drag_z, 1.0 / bp.mass, 0.5 * dt, 0.5 * dt * dt,
            G, I_FACTOR_RATE,
        )  # fmt: skip

    def _run(self, n: int) -> None:
        """``n`` physics steps: the pipeline of the top docstring, in the stepping kernel."""
        self._kernel(self, self._consts, self._decimation, self._dist.active, NO_SATURATION, n)
