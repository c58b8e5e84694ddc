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

``Plant._run`` runs these stages fused into one loop (issue 3: the lockstep mock must
run >= 100x real time); the stage modules stay the reference forms, and
tests/sim/test_physics_fused.py checks the fused loop against them bit for bit.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from mavdq.sim.physics.allocation import (
    NO_SATURATION,
    Allocator,
    Motors4,
    effectiveness,
    normalised_mix,
)
from mavdq.sim.physics.attitude_control import AttitudeController
from mavdq.sim.physics.disturbances import Disturbances
from mavdq.sim.physics.motors import MotorLag, RotorForces
from mavdq.sim.physics.params import MockConfig
from mavdq.sim.physics.rate_control import I_FACTOR_RATE, RateController
from mavdq.sim.physics.rigid_body import BodyParams, BodyState, G, level_state
from mavdq.sim.physics.rotations import Quat, Vec3, quat_to_euler
from mavdq.sim.physics.sensors import Kinematics, SensorModel
from mavdq.sim.physics.state import PlantState

_RATE, _ATTITUDE, _TORQUE = 0, 1, 2
_ZERO4: Motors4 = (0.0, 0.0, 0.0, 0.0)
_TIME_EPS = 1e-9  # s: a setpoint due within this is due now
_STEP_EPS = 1e-6  # physics steps: float slack when a caller computes t = t0 + n·dt


def _finite(name: str, values: tuple[float, ...]) -> None:
    if math.isfinite(sum(values)):  # inf and NaN propagate: a finite sum has finite terms
        return
    if not all(math.isfinite(v) for v in values):  # (or the finite terms overflowed)
        raise ValueError(f"{name}: expected finite numbers, got {values!r}")


def _clamp01(v: float) -> float:
    return 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)


class Plant:
    """A quadrotor and its autopilot's inner loops, stepped on a virtual clock.

    ``seed`` feeds three independent streams (disturbances, sensors, and
    :attr:`telemetry_rng` for the MAVLink face), so reading the state more or
    less often never changes the trajectory.
    """

    def __init__(self, cfg: MockConfig, seed: int = 0) -> None:
        self.config = cfg
        pc = cfg.plant
        sc = cfg.scenario
        af = pc.airframe
        self.physics_dt = pc.physics_dt
        self._decimation = pc.rate_loop_decimation
        self.rate_loop_dt = self.physics_dt * self._decimation
        dist_seq, sensor_seq, telemetry_seq = np.random.SeedSequence(seed).spawn(3)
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
        self._boost_enabled = pc.angle_boost.enabled
        self._dist = Disturbances(sc, self.physics_dt, np.random.default_rng(dist_seq))
        self._sensors = SensorModel(sc.sensors, np.random.default_rng(sensor_seq))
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
        self._armed = armed

    @property
    def armed(self) -> bool:
        return self._armed

    def set_angle_boost(self, enabled: bool) -> None:
        """ArduPilot's thrust / cos(tilt) on rate and attitude inputs (off for PX4)."""
        self._boost_enabled = enabled

    def set_rate_setpoint(self, rates_frd: Vec3, thrust: float) -> None:
        """Body rates (rad/s, FRD) and normalised collective thrust (clamped to 0..1)."""
        p, q, r = rates_frd
        _finite("rates", (p, q, r, thrust))
        self._enqueue(self._sp_delay, _RATE, (p, q, r, _clamp01(thrust)))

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
        self._enqueue(self._sp_delay, _ATTITUDE, (q_sp, _clamp01(thrust), ff))

    def set_torque_input(self, torque_frd_nm: Vec3, thrust_n: float) -> None:
        """Body torque (N·m, FRD) and total thrust (N): mixing, saturation and motor lag only."""
        _finite("torque", (*torque_frd_nm, thrust_n))
        w = self._wrench_to_controls
        v = (*torque_frd_nm, thrust_n)
        controls = tuple(sum(row[j] * v[j] for j in range(4)) for row in w)
        self._enqueue(self._torque_delay, _TORQUE, controls)

    def _enqueue(self, delay: float, mode: int, payload: tuple) -> None:  # type: ignore[type-arg]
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
        self._queue: deque[tuple[float, int, tuple]] = deque()  # type: ignore[type-arg]
        self._rate_ctrl.reset()
        hover = self.hover_thrust if thrust_for_hover else 0.0
        self._mode = _RATE
        self._active: tuple = (0.0, 0.0, 0.0, hover)  # type: ignore[type-arg]
        if thrust_for_hover:
            self._armed = True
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
        """The true state through the scenario's sensor noise and bias."""
        sensors = self._sensors
        if sensors.silent:
            return self.true_state()
        a0, a1, a2 = a = self._accel
        return sensors.measure_body(
            self.t,
            self._body,
            a,
            self._specific_force(a0, a1, a2),
            self._cmd,
            self._motors,
            self._landed,
            self._armed,
        )

    def measured_kinematics(self) -> Kinematics:
        """``measured_state()``'s position, velocity, quaternion, rates and Euler angles only.

        The MAVLink face's per-tick read: one noise draw, as ``measured_state`` makes,
        without building the accelerations and motor outputs telemetry never shows.
        """
        s = self._body
        sensors = self._sensors
        if not sensors.silent:
            return sensors.measure_kinematics(s)
        q = (s[6], s[7], s[8], s[9])
        return ((s[0], s[1], s[2]), (s[3], s[4], s[5]), q, (s[10], s[11], s[12]), quat_to_euler(q))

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

    def _stepper_constants(self) -> tuple[float | int | bool, ...]:
        """Every coefficient ``_run`` needs, flat, in its unpacking order (fixed at build)."""
        rc = self._rate_ctrl
        bp = self._body_params
        f = self._forces
        dt = self.physics_dt
        return (
            dt, self._decimation, rc._dt, rc._a_g, rc._a_d,
            *rc._p, *rc._i, *rc._d, *rc._ff,
            *rc._rate_limit, *rc._accel_limit, *rc._int_lim,
            *(v for row in self._alloc.mix for v in row),
            self._lag.alpha_up, self._lag.alpha_down,
            *f.thrust, *f.roll, *f.pitch, *f.yaw,
            bp.ixx, bp.iyy, bp.izz, bp.izz - bp.iyy, bp.ixx - bp.izz, bp.iyy - bp.ixx,
            bp.drag_x, bp.drag_y, bp.drag_z, 1.0 / bp.mass, 0.5 * dt, 0.5 * dt * dt,
            self._dist.active,
        )  # fmt: skip

    def _run(self, n: int) -> None:
        """``n`` physics steps: the module pipeline of the top docstring, fused into one loop.

        One Python frame with every coefficient and state variable in a local, because
        a call per stage and a tuple per step cost more than the arithmetic (issue 3's
        ≥ 100x benchmark). The stages are the reference implementations'
        (:class:`RateController.update`, :meth:`Allocator.allocate`, :meth:`MotorLag.step`,
        :meth:`RotorForces.wrench`, :func:`step_body`) inlined with the same operations
        in the same order, so the trajectory is bit-for-bit theirs
        (tests/sim/test_physics_fused.py steps both and compares).
        """
        (
            dt, decimation, rdt, a_g, a_d,
            kp0, kp1, kp2, ki0, ki1, ki2, kd0, kd1, kd2, kf0, kf1, kf2,
            rl0, rl1, rl2, as0, as1, as2, il0, il1, il2,
            x00, x01, x02, x03, x10, x11, x12, x13, x20, x21, x22, x23, x30, x31, x32, x33,
            up, dn,
            ft0, ft1, ft2, ft3, fr0, fr1, fr2, fr3, fp0, fp1, fp2, fp3, fy0, fy1, fy2, fy3,
            ixx, iyy, izz, izz_iyy, ixx_izz, iyy_ixx, drx, dry, drz, inv_m, h, hdt2,
            dist_active,
        ) = self._consts  # fmt: skip
        k0 = self._k
        queue = self._queue
        armed = self._armed
        boost_on = self._boost_enabled
        mode = self._mode
        sp = self._active
        pn, pe, pd, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz = self._body
        landed = self._landed
        m0, m1, m2, m3 = self._motors
        c0, c1, c2, c3 = self._cmd
        an = ae = ad = 0.0
        rc = self._rate_ctrl  # its state (prev_gyro == gyro after every update)
        g0, g1, g2 = rc._gyro
        d0, d1, d2 = rc._accel
        h0, h1, h2 = rc._shaped
        i0, i1, i2 = rc._int
        sat = rc._sat
        alloc = self._alloc
        dist = self._dist
        fn = fe = fd = wn = we = wd = 0.0
        sqrt, cos, sin, atan2 = math.sqrt, math.cos, math.sin, math.atan2
        i_factor = I_FACTOR_RATE
        no_sat = NO_SATURATION
        torque_mode, attitude_mode = _TORQUE, _ATTITUDE

        for k in range(k0, k0 + n):
            # 1. inner loop (Plant docstring, step 1)
            if k % decimation == 0:
                if queue:
                    t_due = k * dt + _TIME_EPS
                    while queue and queue[0][0] <= t_due:
                        _, mode, sp = queue.popleft()
                if not armed:
                    c0 = c1 = c2 = c3 = 0.0
                else:
                    if mode == torque_mode:
                        roll, pitch, yaw, thrust = sp
                    else:
                        if mode == attitude_mode:
                            q_sp, thrust, ff = sp
                            s0, s1, s2 = self._att_ctrl.rate_setpoint((qw, qx, qy, qz), q_sp, ff)
                        else:
                            s0, s1, s2, thrust = sp
                        if boost_on:  # Plant._angle_boosted
                            b = self._boost
                            cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)
                            inverted = min(1.0, max(0.0, b.inverted_gain * cos_tilt))
                            boost = 1.0 / min(1.0, max(b.min_cos_tilt, cos_tilt))
                            thrust = _clamp01(thrust * inverted * boost)
                        # RateController.update, axis by axis
                        s0 = rl0 if s0 > rl0 else (-rl0 if s0 < -rl0 else s0)
                        if as0 > 0.0:
                            if s0 > h0 + as0:
                                s0 = h0 + as0
                            elif s0 < h0 - as0:
                                s0 = h0 - as0
                        h0 = s0
                        g = g0 + a_g * (wx - g0)
                        d0 += a_d * ((g - g0) / rdt - d0)
                        g0 = g
                        e0 = s0 - g
                        roll = kp0 * e0 + i0 - kd0 * d0 + kf0 * s0

                        s1 = rl1 if s1 > rl1 else (-rl1 if s1 < -rl1 else s1)
                        if as1 > 0.0:
                            if s1 > h1 + as1:
                                s1 = h1 + as1
                            elif s1 < h1 - as1:
                                s1 = h1 - as1
                        h1 = s1
                        g = g1 + a_g * (wy - g1)
                        d1 += a_d * ((g - g1) / rdt - d1)
                        g1 = g
                        e1 = s1 - g
                        pitch = kp1 * e1 + i1 - kd1 * d1 + kf1 * s1

                        s2 = rl2 if s2 > rl2 else (-rl2 if s2 < -rl2 else s2)
                        if as2 > 0.0:
                            if s2 > h2 + as2:
                                s2 = h2 + as2
                            elif s2 < h2 - as2:
                                s2 = h2 - as2
                        h2 = s2
                        g = g2 + a_g * (wz - g2)
                        d2 += a_d * ((g - g2) / rdt - d2)
                        g2 = g
                        e2 = s2 - g
                        yaw = kp2 * e2 + i2 - kd2 * d2 + kf2 * s2

                        if not landed:  # integrators: anti-windup, i_factor, clamp
                            if sat is not no_sat:  # do not push into a saturated direction
                                if (sat[0] and e0 > 0.0) or (sat[3] and e0 < 0.0):
                                    e0 = 0.0
                                if (sat[1] and e1 > 0.0) or (sat[4] and e1 < 0.0):
                                    e1 = 0.0
                                if (sat[2] and e2 > 0.0) or (sat[5] and e2 < 0.0):
                                    e2 = 0.0
                            fi = e0 / i_factor
                            fi = 1.0 - fi * fi
                            if fi < 0.0:
                                fi = 0.0
                            v = i0 + fi * ki0 * e0 * rdt
                            i0 = il0 if v > il0 else (-il0 if v < -il0 else v)
                            fi = e1 / i_factor
                            fi = 1.0 - fi * fi
                            if fi < 0.0:
                                fi = 0.0
                            v = i1 + fi * ki1 * e1 * rdt
                            i1 = il1 if v > il1 else (-il1 if v < -il1 else v)
                            fi = e2 / i_factor
                            fi = 1.0 - fi * fi
                            if fi < 0.0:
                                fi = 0.0
                            v = i2 + fi * ki2 * e2 * rdt
                            i2 = il2 if v > il2 else (-il2 if v < -il2 else v)
                    # Allocator.allocate
                    a0 = x00 * roll + x01 * pitch + x03 * thrust
                    a1 = x10 * roll + x11 * pitch + x13 * thrust
                    a2 = x20 * roll + x21 * pitch + x23 * thrust
                    a3 = x30 * roll + x31 * pitch + x33 * thrust
                    c0 = a0 + x02 * yaw
                    c1 = a1 + x12 * yaw
                    c2 = a2 + x22 * yaw
                    c3 = a3 + x32 * yaw
                    if (
                        0.0 <= a0 <= 1.0 and 0.0 <= a1 <= 1.0 and 0.0 <= a2 <= 1.0
                        and 0.0 <= a3 <= 1.0 and 0.0 <= c0 <= 1.0 and 0.0 <= c1 <= 1.0
                        and 0.0 <= c2 <= 1.0 and 0.0 <= c3 <= 1.0
                    ):  # fmt: skip
                        sat = no_sat
                    else:
                        (c0, c1, c2, c3), sat = alloc.desaturate(a0, a1, a2, a3, roll, pitch, yaw)
            # 2. motors (MotorLag.step) and rotors (RotorForces.wrench)
            m0 = m0 + (up if c0 > m0 else dn) * (c0 - m0)
            m1 = m1 + (up if c1 > m1 else dn) * (c1 - m1)
            m2 = m2 + (up if c2 > m2 else dn) * (c2 - m2)
            m3 = m3 + (up if c3 > m3 else dn) * (c3 - m3)
            thrust_n = ft0 * m0 + ft1 * m1 + ft2 * m2 + ft3 * m3
            tx = fr0 * m0 + fr1 * m1 + fr2 * m2 + fr3 * m3
            ty = fp0 * m0 + fp1 * m1 + fp2 * m2 + fp3 * m3
            tz = fy0 * m0 + fy1 * m1 + fy2 * m2 + fy3 * m3
            # 3. disturbances and the rigid body (step_body)
            if dist_active:
                fn, fe, fd, wn, we, wd = dist.step(k * dt)
            xx, yy, zz = qx * qx, qy * qy, qz * qz
            xy, xz, yz = qx * qy, qx * qz, qy * qz
            wxq, wyq, wzq = qw * qx, qw * qy, qw * qz
            r11, r12, r13 = 1.0 - 2.0 * (yy + zz), 2.0 * (xy - wzq), 2.0 * (xz + wyq)
            r21, r22, r23 = 2.0 * (xy + wzq), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wxq)
            r31, r32, r33 = 2.0 * (xz - wyq), 2.0 * (yz + wxq), 1.0 - 2.0 * (xx + yy)
            bn, be, bd = vn - wn, ve - we, vd - wd
            dbx = -drx * (r11 * bn + r21 * be + r31 * bd)
            dby = -dry * (r12 * bn + r22 * be + r32 * bd)
            dbz = -drz * (r13 * bn + r23 * be + r33 * bd) - thrust_n
            an = (r11 * dbx + r12 * dby + r13 * dbz + fn) * inv_m
            ae = (r21 * dbx + r22 * dby + r23 * dbz + fe) * inv_m
            ad = (r31 * dbx + r32 * dby + r33 * dbz + fd) * inv_m + G
            if landed:
                if ad >= 0.0:  # still pressed onto the ground: the ground holds it
                    pd = vn = ve = vd = wx = wy = wz = an = ae = ad = 0.0
                    continue
                landed = False
            ax = (tx - wy * wz * izz_iyy) / ixx
            ay = (ty - wz * wx * ixx_izz) / iyy
            az = (tz - wx * wy * iyy_ixx) / izz
            mx, my, mz = wx + h * ax, wy + h * ay, wz + h * az
            ax = (tx - my * mz * izz_iyy) / ixx
            ay = (ty - mz * mx * ixx_izz) / iyy
            az = (tz - mx * my * iyy_ixx) / izz
            wx, wy, wz = wx + dt * ax, wy + dt * ay, wz + dt * az
            hx, hy, hz = mx * h, my * h, mz * h
            ang2 = hx * hx + hy * hy + hz * hz
            if ang2 < 1e-12:
                c = 1.0 - 0.5 * ang2
                kq = 1.0 - ang2 / 6.0
            else:
                a = sqrt(ang2)
                c = cos(a)
                kq = sin(a) / a
            hx, hy, hz = hx * kq, hy * kq, hz * kq
            nw = qw * c - qx * hx - qy * hy - qz * hz
            nx = qw * hx + qx * c + qy * hz - qz * hy
            ny = qw * hy - qx * hz + qy * c + qz * hx
            nz = qw * hz + qx * hy - qy * hx + qz * c
            inv_n = 1.0 / sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
            qw, qx, qy, qz = nw * inv_n, nx * inv_n, ny * inv_n, nz * inv_n
            pn = pn + vn * dt + an * hdt2
            pe = pe + ve * dt + ae * hdt2
            pd = pd + vd * dt + ad * hdt2
            if pd >= 0.0:  # touchdown: stop, level, keep the heading (level_state)
                heading = atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
                qw, qx, qy, qz = cos(0.5 * heading), 0.0, 0.0, sin(0.5 * heading)
                pd = vn = ve = vd = wx = wy = wz = 0.0
                landed = True
                continue
            vn = vn + an * dt
            ve = ve + ae * dt
            vd = vd + ad * dt

        k = self._k = k0 + n
        self.t = k * dt
        self._mode = mode
        self._active = sp
        self._body = (pn, pe, pd, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz)
        self._landed = landed
        self._motors = (m0, m1, m2, m3)
        self._cmd = (c0, c1, c2, c3)
        self._accel = (an, ae, ad)
        rc._gyro = [g0, g1, g2]
        rc._prev_gyro = [g0, g1, g2]
        rc._accel = [d0, d1, d2]
        rc._shaped = [h0, h1, h2]
        rc._int = [i0, i1, i2]
        rc._sat = sat
