"""The plant's stepping kernel: ``n`` physics steps with every stage fused into one loop.

:class:`~mavdq.sim.physics.plant.Plant` runs its pipeline (rate loop, allocator, motor
lag, rotor forces, disturbances, rigid body: the plant module's docstring) here, with
every coefficient and state variable in a local, because a call per stage and a tuple
per step cost more than the arithmetic (benchmarks/bench_sim.py: the lockstep mock runs
>= 100x real time). The stages are the reference implementations' (``RateController.update``,
``Allocator.allocate``, ``MotorLag.step``, ``RotorForces.wrench``, ``step_body``)
inlined with the same operations in the same order, so the trajectory is bit for bit
theirs (tests/sim/test_physics_fused.py steps both and compares).

This module is plain, fully typed Python that imports nothing but ``math``, so mypyc
can compile it to C when the package is installed (setup.py); the floats then live in
C doubles, and a long run of steps costs ~0.12 µs a step instead of ~3.6 µs (a call
of a few steps, as the lockstep mock makes, is dominated by reading and writing the
plant's attributes). Compiled or interpreted, it does the same IEEE operations in the
same order (tests/sim/test_physics_fused.py checks both against the stage modules,
bit for bit); :mod:`.kernel_select` picks which one runs.
"""

from __future__ import annotations

import math
from typing import Any

RATE_MODE, ATTITUDE_MODE, TORQUE_MODE = 0, 1, 2
"""What the active setpoint is (the plant's queue entries carry one of these)."""
TIME_EPS = 1e-9  # s: a setpoint due within this is due now


def clamp01(v: float) -> float:
    return 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)


def run_steps(
    plant: Any,
    consts: tuple[float, ...],
    decimation: int,
    dist_active: bool,
    no_saturation: object,
    n: int,
) -> None:
    """Advance ``plant`` by ``n`` physics steps, reading and writing its stepping state.

    ``consts`` are ``Plant._stepper_constants()`` (floats only, in unpacking order);
    ``decimation`` physics steps per rate-loop tick; ``dist_active`` whether the
    disturbance generator runs; ``no_saturation`` the allocator's "nothing saturated"
    marker (compared by identity, as the allocator returns it).
    """
    # Values from untyped containers are declared, so that mypyc keeps them as C
    # doubles (an int is converted, as Python's arithmetic would convert it).
    roll: float
    pitch: float
    yaw: float
    thrust: float
    s0: float
    s1: float
    s2: float
    fn: float
    fe: float
    fd: float
    wn: float
    we: float
    wd: float
    sat: Any
    (
        dt, rdt, a_g, a_d,
        kp0, kp1, kp2, ki0, ki1, ki2, kd0, kd1, kd2, kf0, kf1, kf2,
        rl0, rl1, rl2, as0, as1, as2, il0, il1, il2,
        x00, x01, x02, x03, x10, x11, x12, x13, x20, x21, x22, x23, x30, x31, x32, x33,
        up, dn,
        ft0, ft1, ft2, ft3, fr0, fr1, fr2, fr3, fp0, fp1, fp2, fp3, fy0, fy1, fy2, fy3,
        ixx, iyy, izz, izz_iyy, ixx_izz, iyy_ixx, drx, dry, drz, inv_m, h, hdt2,
        gravity, i_factor,
    ) = consts  # fmt: skip
    k0: int = plant._k
    queue = plant._queue
    armed: bool = plant._armed
    boost_on: bool = plant._boost_enabled
    mode: int = plant._mode
    sp = plant._active
    body: tuple[float, ...] = plant._body
    pn, pe, pd, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz = body
    landed: bool = plant._landed
    motors: tuple[float, ...] = plant._motors
    m0, m1, m2, m3 = motors
    cmd: tuple[float, ...] = plant._cmd
    c0, c1, c2, c3 = cmd
    an = ae = ad = 0.0
    rc = plant._rate_ctrl  # its state (prev_gyro == gyro after every update)
    rate_state: tuple[list[float], ...] = (rc._gyro, rc._accel, rc._shaped, rc._int)
    (g0, g1, g2), (d0, d1, d2), (h0, h1, h2), (i0, i1, i2) = rate_state
    sat = rc._sat
    alloc = plant._alloc
    dist = plant._dist
    fn = fe = fd = wn = we = wd = 0.0
    torque_mode, attitude_mode = TORQUE_MODE, ATTITUDE_MODE

    for k in range(k0, k0 + n):
        # 1. inner loop (Plant docstring, step 1)
        if k % decimation == 0:
            if queue:
                t_due = k * dt + TIME_EPS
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
                        s0, s1, s2 = plant._att_ctrl.rate_setpoint((qw, qx, qy, qz), q_sp, ff)
                    else:
                        s0, s1, s2, thrust = sp
                    if boost_on:  # Plant._angle_boosted
                        b = plant._boost
                        cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)
                        inverted = min(1.0, max(0.0, b.inverted_gain * cos_tilt))
                        boost = 1.0 / min(1.0, max(b.min_cos_tilt, cos_tilt))
                        thrust = clamp01(thrust * inverted * boost)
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
                        if sat is not no_saturation:  # do not push into a saturated direction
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
                    sat = no_saturation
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
        ad = (r31 * dbx + r32 * dby + r33 * dbz + fd) * inv_m + gravity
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
            a = math.sqrt(ang2)
            c = math.cos(a)
            kq = math.sin(a) / a
        hx, hy, hz = hx * kq, hy * kq, hz * kq
        nw = qw * c - qx * hx - qy * hy - qz * hz
        nx = qw * hx + qx * c + qy * hz - qz * hy
        ny = qw * hy - qx * hz + qy * c + qz * hx
        nz = qw * hz + qx * hy - qy * hx + qz * c
        inv_n = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        qw, qx, qy, qz = nw * inv_n, nx * inv_n, ny * inv_n, nz * inv_n
        pn = pn + vn * dt + an * hdt2
        pe = pe + ve * dt + ae * hdt2
        pd = pd + vd * dt + ad * hdt2
        if pd >= 0.0:  # touchdown: stop, level, keep the heading (level_state)
            heading = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            qw, qx, qy, qz = math.cos(0.5 * heading), 0.0, 0.0, math.sin(0.5 * heading)
            pd = vn = ve = vd = wx = wy = wz = 0.0
            landed = True
            continue
        vn = vn + an * dt
        ve = ve + ae * dt
        vd = vd + ad * dt

    k = plant._k = k0 + n
    plant.t = k * dt
    plant._mode = mode
    plant._active = sp
    plant._body = (pn, pe, pd, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz)
    plant._landed = landed
    plant._motors = (m0, m1, m2, m3)
    plant._cmd = (c0, c1, c2, c3)
    plant._accel = (an, ae, ad)
    rc._gyro = [g0, g1, g2]
    rc._prev_gyro = [g0, g1, g2]
    rc._accel = [d0, d1, d2]
    rc._shaped = [h0, h1, h2]
    rc._int = [i0, i1, i2]
    rc._sat = sat
