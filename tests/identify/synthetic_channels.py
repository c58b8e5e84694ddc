"""Synthetic flight data from known channel models, for the identification tests.

The truth is simulated on a 1 ms grid (10 steps per 100 Hz sample) with the delay in
whole milliseconds, so the fit's exact discretisation is not the generator's own: the
test is not an inverse crime.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
DT = 0.01
SUB = 10


def excitation(n: int, amplitude: float, seed: int, dt: float = DT) -> Array:
    """Doublets of random length and sign, with a small multisine on top: zero-order hold."""
    rng = np.random.default_rng(seed)
    u = np.zeros(n)
    k = int(0.5 / dt)
    while k < n:
        width = int(rng.uniform(0.2, 0.6) / dt)
        sign = rng.choice([-1.0, 1.0])
        level = amplitude * rng.uniform(0.5, 1.0) * sign
        u[k : k + width] = level
        u[k + width : k + 2 * width] = -level
        k += 2 * width + int(rng.uniform(0.3, 0.8) / dt)
    t = np.arange(n) * dt
    for f, phase in zip((0.7, 1.9, 3.7), rng.uniform(0, 2 * np.pi, 3), strict=True):
        u += 0.15 * amplitude * np.sin(2 * np.pi * f * t + phase)
    return u


def rate_response(
    u: Array,
    tau: float,
    delay_s: float,
    *,
    noise: float,
    seed: int,
    accel_limit: float | None = None,
) -> Array:
    """ω of ``ω' = (u(t - d) - ω)/τ`` (slope clipped at ``accel_limit``), sampled with
    noise."""
    fine_dt = DT / SUB
    fine_u = np.repeat(u, SUB)
    lag = round(delay_s / fine_dt)
    delayed = np.concatenate([np.zeros(lag), fine_u[: fine_u.size - lag]])
    w = np.zeros(fine_u.size)
    a = np.exp(-fine_dt / tau)
    for k in range(1, fine_u.size):
        if accel_limit is None:
            w[k] = a * w[k - 1] + (1 - a) * delayed[k - 1]
        else:
            slope = np.clip((delayed[k - 1] - w[k - 1]) / tau, -accel_limit, accel_limit)
            w[k] = w[k - 1] + fine_dt * slope
    rng = np.random.default_rng(seed + 1)
    return w[::SUB] + rng.normal(0.0, noise, u.size)


def height_response(
    thrust: Array, b_z: float, hover: float, delay_s: float, *, noise: float, seed: int
) -> Array:
    """Climb rate of ``ξ_z'' = b_z (T(t - d) - T_hover) - 0.05 ξ_z'``, sampled with noise."""
    fine_dt = DT / SUB
    fine_t = np.repeat(thrust, SUB)
    lag = round(delay_s / fine_dt)
    delayed = np.concatenate([np.full(lag, hover), fine_t[: fine_t.size - lag]])
    v = np.zeros(fine_t.size)
    for k in range(1, fine_t.size):
        v[k] = v[k - 1] + fine_dt * (b_z * (delayed[k - 1] - hover) - 0.05 * v[k - 1])
    rng = np.random.default_rng(seed + 2)
    return v[::SUB] + rng.normal(0.0, noise, thrust.size)


def translation_response(angle: Array, b1: float, drag: float, *, noise: float, seed: int) -> Array:
    """Heading-frame speed of ``ξ'' = b1 θ_ch - drag ξ'``, sampled with noise."""
    fine_dt = DT / SUB
    fine_a = np.repeat(angle, SUB)
    v = np.zeros(fine_a.size)
    for k in range(1, fine_a.size):
        v[k] = v[k - 1] + fine_dt * (b1 * fine_a[k - 1] - drag * v[k - 1])
    rng = np.random.default_rng(seed + 3)
    return v[::SUB] + rng.normal(0.0, noise, angle.size)
