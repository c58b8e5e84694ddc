"""Shaped steps: the 9th-order "smootherstep" whose first four derivatives vanish at both ends.

A compensator driven by the error sees a raw step as an impulsive disturbance,
and ``e_x3`` needs ``r''``, ``e_x4`` needs ``r'''`` and the rate-level
feed-forward ``r''''``: a step shaped by

    s(τ) = 126τ⁵ - 420τ⁶ + 540τ⁷ - 315τ⁸ + 70τ⁹,   τ = t / T

has continuous derivatives up to the fourth, so every one of them is finite.
Its peak velocity is ``2.46·Δ/T`` (at τ = ½); peak acceleration about
``9.37·Δ/T²``.
"""

from __future__ import annotations

# s(τ) and its derivatives with respect to τ, as coefficient lists (lowest power first).
_S = (0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0)


def _derivative(coeffs: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(k * c for k, c in enumerate(coeffs))[1:]


_DERIVATIVES: tuple[tuple[float, ...], ...] = (_S,)
for _ in range(4):
    _DERIVATIVES = (*_DERIVATIVES, _derivative(_DERIVATIVES[-1]))

STEP_DONE = (1.0, 0.0, 0.0, 0.0, 0.0)
"""``(s, s', s'', s''', s'''')`` once the step is over (and for a raw step)."""

PEAK_VELOCITY_FACTOR = 315.0 / 128.0
"""``max s'(τ)`` (at τ = ½): a shaped move of Δ over T peaks at this · Δ/T."""


def _polyval(coeffs: tuple[float, ...], x: float) -> float:
    value = 0.0
    for c in reversed(coeffs):
        value = value * x + c
    return value


def smooth_step(t: float, duration: float) -> tuple[float, float, float, float, float]:
    """``(s, s', s'', s''', s'''')`` with respect to t, for 0 → 1 over ``duration``.

    Clamped outside ``[0, duration]``: 0 before, 1 after, derivatives 0.
    """
    if duration <= 0.0 or t >= duration:
        return STEP_DONE
    if t <= 0.0:
        return (0.0, 0.0, 0.0, 0.0, 0.0)
    tau = t / duration
    # s is point-symmetric about τ = ½ (s(τ) = 1 - s(1 - τ)). Evaluating the mirrored
    # half near 0 avoids the cancellation of the large coefficients near τ = 1.
    mirrored = tau > 0.5
    x = 1.0 - tau if mirrored else tau
    scale = 1.0 / duration
    out = []
    factor = 1.0
    for order, coeffs in enumerate(_DERIVATIVES):
        value = _polyval(coeffs, x) * factor
        if mirrored:
            value = 1.0 - value if order == 0 else value * (-1.0) ** (order + 1)
        out.append(value)
        factor *= scale
    return (out[0], out[1], out[2], out[3], out[4])
