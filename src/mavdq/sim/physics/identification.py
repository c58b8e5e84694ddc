"""Fit a first-order-plus-delay model to a step response, as one does on SITL logs.

``y(t) = y0 + K·A·(1 − exp(−(t − t_step − d) / τ))`` for ``t > t_step + d``, else ``y0``;
``K``, ``τ``, ``d`` by bounded least squares. This is how the mock's rate-loop
figures (DESIGN §7) are checked rather than asserted, and how a log of a real
vehicle's rate step gives the ``tau`` of an ``input: rate`` config.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class FirstOrderDelayFit:
    gain: float  # K: steady-state output per unit step
    tau_s: float
    delay_s: float
    rms_error: float  # of the fit, in the output's units


def _model(params: FloatArray, t: FloatArray, y0: float, amplitude: float) -> FloatArray:
    gain, tau, delay = params
    s = np.clip(t - delay, 0.0, None)
    y: FloatArray = y0 + gain * amplitude * (1.0 - np.exp(-s / tau))
    return y


def fit_first_order_plus_delay(
    t: Sequence[float], y: Sequence[float], step_time: float, amplitude: float
) -> FirstOrderDelayFit:
    """Fit samples ``(t, y)`` of the response to a step of ``amplitude`` at ``step_time``."""
    tt = np.asarray(t, dtype=np.float64) - step_time
    yy = np.asarray(y, dtype=np.float64)
    if tt.shape != yy.shape or tt.size < 5:
        raise ValueError("need matching t and y with at least 5 samples")
    if amplitude == 0.0:
        raise ValueError("step amplitude must be non-zero")
    before = yy[tt <= 0.0]
    y0 = float(before.mean()) if before.size else float(yy[0])
    span = float(tt.max())
    if span <= 0.0:
        raise ValueError("no samples after the step")
    after = tt > 0.0
    x0 = np.array([1.0, 0.1 * span, 0.05 * span])

    def residuals(p: FloatArray) -> FloatArray:
        return _model(p, tt[after], y0, amplitude) - yy[after]

    result = least_squares(
        residuals,
        x0,
        bounds=([0.0, 1e-4, 0.0], [10.0, span, span]),
        x_scale=np.array([1.0, 0.1 * span, 0.1 * span]),
    )
    gain, tau, delay = (float(v) for v in result.x)
    rms = float(np.sqrt(np.mean(result.fun**2)))
    return FirstOrderDelayFit(gain=gain, tau_s=tau, delay_s=delay, rms_error=rms)
