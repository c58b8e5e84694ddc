"""Least-squares fits of the rate-level channel models of DESIGN §2, as pure functions.

Rate channels (x, y: the channel angle's rate ``θ_ch'``; yaw: ``ψ'``)::

    ω' = (u(t - d) + β - ω) / τ          (θ_ch'' = -θ_ch'/τ + u(t - d)/τ, β a rate bias)

fitted as an *output error*: ω is simulated from the commanded rate ``u`` alone,
discretised exactly for a zero-order-hold input and a delay of whole samples plus a
fraction of one, so noise on the measured ω does not bias τ (a one-step regression of
ω[k+1] on a noisy ω[k] would). The delay is first picked on a grid of whole samples (the
best fit wins), then refined to a fraction of a sample together with τ and β.

Height and translation are linear in their parameters, fitted on the derivative of a
low-passed velocity against the same low-pass of the regressors (a linear filter commutes
with a linear model, so both sides see the same dynamics)::

    ξ_z'' = b_z (T(t - d) - T_hover) + a1z ξ_z'   (T the normalised thrust times cos φ cos θ)
    ξ''   = b1 θ_ch(t - d) + a1 ξ' + c            (heading frame; b1 ≈ g)

Every fit is made on the first 70 % of the samples; its variance accounted for (VAF) is
measured on the last 30 %, which the fit never saw. The 95 % intervals come from the
least-squares covariance, widened by the residuals' lag-one autocorrelation (residuals
of neighbouring samples are not independent, and the plain covariance would be too
optimistic). A channel whose input never moved, or whose held-out VAF is below the
threshold, is refused with a one-line reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

FIT_SHARE = 0.7
"""share of the samples the fit sees; the VAF is measured on the rest"""
Z95 = 1.959963984540054
"""two-sided 95 % quantile of the normal distribution"""
MIN_VAF_PERCENT = 60.0
"""below this held-out VAF a fit is refused: the model does not explain the data"""
MIN_SAMPLES = 200
"""fewer samples than this (2 s at 100 Hz) is too little to fit on"""


@dataclass(frozen=True)
class Parameter:
    """One fitted number with its 95 % confidence interval."""

    name: str
    value: float
    low: float
    high: float
    unit: str = ""

    def text(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"{self.name} = {self.value:.4g}{unit} (95 % CI {self.low:.4g} .. {self.high:.4g})"


@dataclass(frozen=True)
class ChannelFit:
    """A channel's fit: parameters, delay, held-out VAF; ``refusal`` says why it is unusable."""

    channel: str
    form: str
    parameters: tuple[Parameter, ...]
    delay_s: float
    dt: float
    vaf_percent: float
    """variance accounted for on the held-out last 30 %"""
    vaf_fit_percent: float
    """the same on the 70 % the fit saw"""
    samples: int
    notes: tuple[str, ...] = ()
    refusal: str | None = None
    delay_ci_s: tuple[float, float] = (math.nan, math.nan)

    @property
    def accepted(self) -> bool:
        return self.refusal is None

    @property
    def delay_samples(self) -> int:
        return round(self.delay_s / self.dt)

    def param(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def summary(self) -> str:
        """One line for the console and the config's comments."""
        if self.refusal is not None:
            return f"{self.channel}: refused: {self.refusal}"
        params = "; ".join(p.text() for p in self.parameters)
        lo, hi = self.delay_ci_s
        delay = f"delay {1000 * self.delay_s:.1f} ms"
        if math.isfinite(lo):
            delay += f" (95 % CI {1000 * lo:.1f} .. {1000 * hi:.1f})"
        notes = "".join(f"; {n}" for n in self.notes)
        return (
            f"{self.channel}: {params}; {delay}; VAF {self.vaf_percent:.1f} % held-out "
            f"({self.vaf_fit_percent:.1f} % fit), {self.samples} samples{notes}"
        )


@dataclass(frozen=True)
class FitOptions:
    """Thresholds and search ranges of the fits."""

    min_vaf_percent: float = MIN_VAF_PERCENT
    max_delay_s: float = 0.30
    """the delay grid runs from 0 to this (yaw's measured 0.14 s fits well inside)"""
    lowpass_hz: float = 4.0
    """cut-off of the zero-phase low-pass before velocities are differentiated"""
    min_rate_input: float = 0.02
    """rad/s peak to peak: a commanded rate that moved less never excited the channel"""
    min_thrust_input: float = 0.01
    """peak to peak normalised thrust"""
    min_angle_input: float = 0.005
    """rad peak to peak of the channel angle, for b1"""


# --- helpers ---------------------------------------------------------------------------


def vaf_percent(measured: Array, predicted: Array) -> float:
    """``100 (1 - var(y - ŷ) / var(y))``: 100 % explains everything, 0 % no better than
    the mean."""
    var = float(np.var(measured))
    if var <= 0.0 or measured.size < 2:
        return -math.inf
    return 100.0 * (1.0 - float(np.var(measured - predicted)) / var)


def _shift(v: Array, m: int) -> Array:
    """``v[k - m]``, the first value held for ``k < m``."""
    if m <= 0:
        return v.copy()
    return np.concatenate([np.full(m, v[0]), v[:-m]])


def _inflation(residuals: Array) -> float:
    """``(1 + ρ)/(1 - ρ)``, ρ the residuals' lag-one autocorrelation (0 .. 0.98): the
    variance factor of a mean of AR(1) residuals over independent ones."""
    r = residuals - residuals.mean()
    denom = float(r @ r)
    if denom <= 0.0 or r.size < 3:
        return 1.0
    rho = min(max(float(r[1:] @ r[:-1]) / denom, 0.0), 0.98)
    return (1.0 + rho) / (1.0 - rho)


def _fill(values: Array, valid: NDArray[np.bool_]) -> Array:
    """Invalid samples replaced by linear interpolation between valid ones."""
    if valid.all():
        return values.astype(float)
    idx = np.arange(values.size)
    return np.interp(idx, idx[valid], values[valid])


def _lowpass(values: Array, dt: float, cutoff_hz: float) -> Array:
    from scipy.signal import butter, filtfilt

    nyquist = 0.5 / dt
    b, a = butter(2, min(cutoff_hz / nyquist, 0.95))
    return np.asarray(filtfilt(b, a, values), dtype=float)


def _split(n: int) -> int:
    return int(FIT_SHARE * n)


def _input_refusal(u: Array, valid: NDArray[np.bool_], minimum: float, what: str) -> str | None:
    if u.size < MIN_SAMPLES or int(valid.sum()) < MIN_SAMPLES:
        return f"{int(valid.sum())} usable samples, at least {MIN_SAMPLES} needed"
    if not np.all(np.isfinite(u[valid])):
        return f"{what} has non-finite values"
    span = float(np.ptp(u[valid]))
    if span < minimum:
        return f"{what} never moved ({span:.3g} peak to peak, at least {minimum:g} needed)"
    return None


def _refused(channel: str, form: str, dt: float, n: int, reason: str) -> ChannelFit:
    return ChannelFit(channel, form, (), math.nan, dt, math.nan, math.nan, n, refusal=reason)


# --- rate channels ---------------------------------------------------------------------


def simulate_lag(u: Array, tau: float, delay_samples: float, dt: float, w0: float) -> Array:
    """ω of ``ω' = (u(t - d) - ω)/τ`` from ``ω(0) = w0``, exact for a zero-order-hold
    ``u`` and any ``d = (m + φ) dt``: over one period the lag sees ``u[k-m-1]`` for
    ``φ dt`` and then ``u[k-m]``."""
    from scipy.signal import lfilter

    m = math.floor(delay_samples)
    phi = delay_samples - m
    a = math.exp(-dt / tau)
    late = math.exp(-(1.0 - phi) * dt / tau)
    beta_now = 1.0 - late
    beta_before = late * (1.0 - math.exp(-phi * dt / tau))
    x = beta_now * _shift(u, m) + beta_before * _shift(u, m + 1)
    s = lfilter([1.0], [1.0, -a], x, zi=[a * w0])[0]
    return np.concatenate([[w0], s[:-1]])


def fit_rate_channel(
    channel: str,
    u: Array,
    omega: Array,
    dt: float,
    *,
    valid: NDArray[np.bool_] | None = None,
    options: FitOptions | None = None,
    detect_limit: bool = False,
) -> ChannelFit:
    """``ω' = (u(t - d) + β - ω)/τ`` by output error: τ, β, d with intervals, held-out VAF;
    ``detect_limit``: also fit an acceleration-limited loop and say so when it explains the
    data clearly better (yaw, DESIGN §7; τ stays the first-order equivalent)."""
    from scipy.optimize import least_squares

    opts = options or FitOptions()
    form = f"{channel}: rate' = (u(t - d) + beta - rate) / tau"
    u = np.asarray(u, dtype=float)
    omega = np.asarray(omega, dtype=float)
    ok = np.ones(u.size, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    ok = ok & np.isfinite(omega)
    refusal = _input_refusal(u, ok, opts.min_rate_input, "the commanded rate")
    if refusal is not None:
        return _refused(channel, form, dt, u.size, refusal)
    omega = _fill(omega, ok)
    n = u.size
    n_fit = _split(n)
    max_m = max(1, round(opts.max_delay_s / dt))
    fit_mask = ok.copy()
    fit_mask[n_fit:] = False
    fit_mask[: max_m + 1] = False
    w0 = float(omega[0])

    def residuals(theta: Array, delay: float) -> Array:
        sim = simulate_lag(u + theta[1], math.exp(theta[0]), delay, dt, w0)
        return np.asarray((sim - omega)[fit_mask], dtype=float)

    best: tuple[float, int, Array] | None = None
    for m in range(max_m + 1):
        cost, theta_m = _whole_sample_fit(u, omega, fit_mask, m, dt, w0)
        if best is None or cost < best[0]:
            best = (cost, m, theta_m)
    assert best is not None
    _, m_best, theta = best

    def residuals_d(full: Array) -> Array:
        return residuals(full[:2], float(full[2]))

    lo_d, hi_d = max(0.0, m_best - 1.0), m_best + 1.0
    start = np.array([theta[0], theta[1], float(m_best)])
    start[2] = min(max(start[2], lo_d + 1e-6), hi_d - 1e-6)
    res = least_squares(
        residuals_d,
        start,
        bounds=([-10.0, -10.0, lo_d], [3.0, 10.0, hi_d]),
        diff_step=[1e-4, 1e-4, 1e-3],
    )
    log_tau, beta, d = (float(v) for v in res.x)
    tau = math.exp(log_tau)
    r = res.fun
    dof = max(1, r.size - 3)
    sigma2 = float(r @ r) / dof * _inflation(r)
    cov = _covariance(np.asarray(res.jac, dtype=float), sigma2)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0)) if cov is not None else np.full(3, math.inf)
    sim = simulate_lag(u + beta, tau, d, dt, w0)
    held = ok.copy()
    held[:n_fit] = False
    vaf = vaf_percent(omega[held], sim[held])
    vaf_fit = vaf_percent(omega[fit_mask], sim[fit_mask])
    notes = []
    limited = acceleration_limit(u, omega, dt, fit_mask, (tau, beta, d)) if detect_limit else None
    if limited is not None:
        notes.append(
            f"acceleration-limited: the rate's slope saturates at ≈ {limited[0]:.3g} rad/s² "
            f"(behind a lag of {limited[1]:.3g} s) in big steps; tau is the equivalent "
            "first-order fit, and bigger steps fit slower"
        )
    params = (
        Parameter(
            "tau", tau, math.exp(log_tau - Z95 * sd[0]), math.exp(log_tau + Z95 * sd[0]), "s"
        ),
        Parameter("beta", beta, beta - Z95 * sd[1], beta + Z95 * sd[1], "rad/s"),
    )
    d_ci = (max(0.0, (d - Z95 * sd[2]) * dt), (d + Z95 * sd[2]) * dt)
    fit = ChannelFit(channel, form, params, d * dt, dt, vaf, vaf_fit, n, tuple(notes), None, d_ci)
    return _vaf_checked(fit, opts)


LOG_TAU_GRID = np.linspace(math.log(0.005), math.log(5.0), 16)
"""where the search over τ at a whole-sample delay starts (5 ms .. 5 s, log-spaced)"""


def _whole_sample_fit(
    u: Array, omega: Array, mask: NDArray[np.bool_], m: int, dt: float, w0: float
) -> tuple[float, Array]:
    """Half the squared residual of the best ``(log τ, β)`` at a delay of ``m`` samples.

    β enters linearly: ``simulate_lag(u + β) = simulate_lag(u) + β (1 − aᵏ)``,
    ``a = exp(−dt/τ)`` (the lag's response to a held constant, from rest). So β is
    solved for at each τ, and only τ is searched: on a log grid, then by Brent's method
    inside the best grid point's bracket. The grid guards against a local minimum; the
    fraction of a sample and the intervals come from the joint refinement after it.
    """
    from scipy.optimize import minimize_scalar
    from scipy.signal import lfilter

    target = omega[mask]
    powers = np.arange(u.size, dtype=float)[mask]
    held = _shift(u, m)[:-1]  # what the lag sees over each period (simulate_lag, φ = 0)

    def projected(log_tau: float) -> tuple[float, float]:
        a = math.exp(-dt / math.exp(log_tau))
        s = lfilter([1.0], [1.0, -a], (1.0 - a) * held, zi=[a * w0])[0]
        r0 = np.concatenate([[w0], s])[mask] - target
        g = 1.0 - a**powers
        gg = float(g @ g)
        beta = -float(g @ r0) / gg if gg > 0.0 else 0.0
        r = r0 + beta * g
        return 0.5 * float(r @ r), beta

    costs = [projected(float(x))[0] for x in LOG_TAU_GRID]
    k = int(np.argmin(costs))
    low = float(LOG_TAU_GRID[max(k - 1, 0)])
    high = float(LOG_TAU_GRID[min(k + 1, LOG_TAU_GRID.size - 1)])
    found = minimize_scalar(
        lambda x: projected(x)[0], bounds=(low, high), method="bounded", options={"xatol": 1e-6}
    )
    log_tau = float(found.x)
    cost, beta = projected(log_tau)
    if costs[k] < cost:  # (Brent never returns worse than where it started; be sure)
        log_tau = float(LOG_TAU_GRID[k])
        cost, beta = projected(log_tau)
    return cost, np.array([log_tau, beta])


def _covariance(jac: Array, sigma2: float) -> Array | None:
    try:
        covariance: Array = np.asarray(np.linalg.inv(jac.T @ jac), dtype=float) * sigma2
        return covariance
    except np.linalg.LinAlgError:
        return None


def _vaf_checked(fit: ChannelFit, opts: FitOptions) -> ChannelFit:
    if not fit.vaf_percent >= opts.min_vaf_percent:
        return replace(
            fit,
            refusal=f"held-out VAF {fit.vaf_percent:.1f} % is below {opts.min_vaf_percent:g} % "
            "(too little excitation, or the model does not fit)",
        )
    return fit


def simulate_limited(
    u: Array, tau: float, limit: float, delay_samples: int, dt: float, w0: float
) -> Array:
    """ω of ``ω' = clip((u(t - d) - ω)/τ, ±limit)``: a rate loop whose setpoint is
    acceleration-shaped (ArduPilot's ATC_ACCEL_Y_MAX; the mock's yaw), sampled exactly
    where the clip is inactive (Euler steps where it is active)."""
    a = math.exp(-dt / tau)
    x = _shift(u, delay_samples).tolist()
    out = [w0] * len(x)
    w = w0
    step = limit * dt
    for k in range(len(x) - 1):
        target = a * w + (1.0 - a) * x[k]
        change = target - w
        if change > step:
            change = step
        elif change < -step:
            change = -step
        w += change
        out[k + 1] = w
    return np.array(out)


def acceleration_limit(
    u: Array,
    omega: Array,
    dt: float,
    fit_mask: NDArray[np.bool_],
    first_order: tuple[float, float, float],
) -> tuple[float, float] | None:
    """``(limit rad/s², τ)`` of ``ω' = clip((u(t - d) - ω)/τ, ±limit)`` when it explains
    the data clearly better (residuals down by a quarter or more, the clip active on at
    least 2 % of the samples) than the first-order fit ``(τ, β, d)``; else None.

    A limited loop fitted as first order looks slower and later than it is (DESIGN §7:
    yaw fits τ ≈ 0.3 s behind 0.14 s), and bigger steps fit slower still.
    """
    from scipy.optimize import least_squares

    tau1, beta, d1 = first_order
    sim1 = simulate_lag(u + beta, tau1, d1, dt, float(omega[0]))
    ssr1 = float(np.sum((sim1 - omega)[fit_mask] ** 2))
    slope = np.abs(np.gradient(omega, dt))
    best: tuple[float, float, float] | None = None
    m1 = round(d1)
    for m in range(max(0, m1 - 8), m1 + 1, 2):

        def residuals(theta: Array, m: int = m) -> Array:
            sim = simulate_limited(
                u + beta, math.exp(theta[0]), math.exp(theta[1]), m, dt, float(omega[0])
            )
            return (sim - omega)[fit_mask]

        x0 = np.array([math.log(tau1 / 2.0), math.log(float(np.percentile(slope, 99)) + 1e-6)])
        res = least_squares(residuals, x0, diff_step=[1e-3, 1e-3], max_nfev=60)
        ssr = 2.0 * float(res.cost)
        if best is None or ssr < best[0]:
            best = (ssr, math.exp(res.x[0]), math.exp(res.x[1]))
    assert best is not None
    ssr, tau, limit = best
    wanted = np.abs(_shift(u + beta, m1) - omega) / tau
    active = float(np.mean(wanted[fit_mask] > limit))
    if ssr <= 0.75 * ssr1 and active >= 0.02:
        return limit, tau
    return None


# --- linear fits: height, translation --------------------------------------------------


@dataclass(frozen=True)
class _LinearResult:
    theta: Array
    cov: Array
    delay: int
    vaf: float
    vaf_fit: float
    predicted: Array


def _linear_delay_fit(
    y: Array,
    design: Callable[[int], Array],
    valid: NDArray[np.bool_],
    max_delay: int,
) -> _LinearResult:
    """Least squares ``y ≈ X(d) θ`` for every whole-sample delay ``d`` up to ``max_delay``;
    the best fit on the first 70 % wins."""
    n = y.size
    n_fit = _split(n)
    fit_mask = valid.copy()
    fit_mask[n_fit:] = False
    fit_mask[: max_delay + 1] = False
    held = valid.copy()
    held[:n_fit] = False
    best: tuple[float, int, Array, Array] | None = None
    for d in range(max_delay + 1):
        x = design(d)
        theta = np.asarray(np.linalg.lstsq(x[fit_mask], y[fit_mask], rcond=None)[0], dtype=float)
        r = y[fit_mask] - x[fit_mask] @ theta
        ssr = float(r @ r)
        if best is None or ssr < best[0]:
            best = (ssr, d, theta, x)
    assert best is not None
    ssr, d, theta, x = best
    r = y[fit_mask] - x[fit_mask] @ theta
    dof = max(1, int(fit_mask.sum()) - theta.size)
    sigma2 = ssr / dof * _inflation(r)
    xf = x[fit_mask]
    try:
        cov = np.asarray(np.linalg.inv(xf.T @ xf), dtype=float) * sigma2
    except np.linalg.LinAlgError:
        cov = np.full((theta.size, theta.size), math.inf)
    predicted = x @ theta
    return _LinearResult(
        theta,
        cov,
        d,
        vaf_percent(y[held], predicted[held]),
        vaf_percent(y[fit_mask], predicted[fit_mask]),
        predicted,
    )


def _edges_invalid(valid: NDArray[np.bool_], dt: float, seconds: float = 0.5) -> NDArray[np.bool_]:
    """The first and last ``seconds`` off: the zero-phase filter's start-up transients."""
    out = valid.copy()
    k = round(seconds / dt)
    out[:k] = False
    out[-k:] = False
    return out


def _near_invalid(valid: NDArray[np.bool_], dt: float, seconds: float = 0.1) -> NDArray[np.bool_]:
    """Samples within ``seconds`` of an invalid one also off: a derivative across a gap."""
    k = max(1, round(seconds / dt))
    bad = (~valid).astype(float)
    spread = np.convolve(bad, np.ones(2 * k + 1), mode="same") > 0
    return valid & ~spread


def fit_height(
    thrust: Array,
    climb: Array,
    dt: float,
    *,
    valid: NDArray[np.bool_] | None = None,
    options: FitOptions | None = None,
) -> ChannelFit:
    """``ξ_z'' = b_z (T(t - d) - T_hover) + a1z ξ_z'`` from the vertical-up thrust ``T``
    (normalised thrust times ``cos φ cos θ``) and the climb rate ``ξ_z'``; ``T_hover =
    -c / b_z`` of the regression ``ξ_z'' = b_z T + c + a1z ξ_z'``, its interval by the delta
    method."""
    opts = options or FitOptions()
    form = "z: climb'' = b_z (T(t - d) - T_hover) + a1z climb"
    thrust = np.asarray(thrust, dtype=float)
    climb = np.asarray(climb, dtype=float)
    ok = np.ones(thrust.size, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    ok = ok & np.isfinite(climb) & np.isfinite(thrust)
    refusal = _input_refusal(thrust, ok, opts.min_thrust_input, "the thrust command")
    if refusal is not None:
        return _refused("z", form, dt, thrust.size, refusal)
    t_f = _lowpass(_fill(thrust, ok), dt, opts.lowpass_hz)
    v_f = _lowpass(_fill(climb, ok), dt, opts.lowpass_hz)
    accel = np.gradient(v_f, dt)
    use = _edges_invalid(_near_invalid(ok, dt), dt)
    ones = np.ones_like(t_f)
    max_d = round(min(opts.max_delay_s, 0.2) / dt)
    # T is held between ticks (zero-order hold), and the central-difference acceleration
    # at a tick averages the period either side: a delay of d samples pairs it with the
    # mean of T[k-d] and T[k-d-1].
    fit = _linear_delay_fit(
        accel,
        lambda d: np.column_stack([0.5 * (_shift(t_f, d) + _shift(t_f, d + 1)), ones, v_f]),
        use,
        max_d,
    )
    b, c, a1 = (float(v) for v in fit.theta)
    sd = np.sqrt(np.maximum(np.diag(fit.cov), 0.0))
    hover = -c / b
    grad = np.array([c / b**2, -1.0 / b])
    sd_hover = math.sqrt(max(float(grad @ fit.cov[:2, :2] @ grad), 0.0))
    params = (
        Parameter("b_z", b, b - Z95 * sd[0], b + Z95 * sd[0], "m/s²"),
        Parameter("hover_thrust", hover, hover - Z95 * sd_hover, hover + Z95 * sd_hover),
        Parameter("a1z", a1, a1 - Z95 * sd[2], a1 + Z95 * sd[2], "1/s"),
    )
    notes = (f"g / hover_thrust = {9.80665 / hover:.4g} m/s² against the fitted b_z",)
    result = ChannelFit(
        "z", form, params, fit.delay * dt, dt, fit.vaf, fit.vaf_fit, thrust.size, notes
    )
    return _vaf_checked(result, opts)


def fit_translation(
    channel: str,
    angle: Array,
    speed: Array,
    dt: float,
    *,
    valid: NDArray[np.bool_] | None = None,
    options: FitOptions | None = None,
) -> ChannelFit:
    """``ξ'' = b1 θ_ch(t - d) + a1 ξ' + c`` in the heading frame: ``angle`` the channel
    angle (``-pitch`` for x, ``roll`` for y), ``speed`` the heading-frame velocity; ``c``
    takes an attitude trim or a steady force (DESIGN §7)."""
    opts = options or FitOptions()
    name = f"{channel}-b1"
    form = f"{channel}: speed' = b1 angle(t - d) + a1 speed + c"
    angle = np.asarray(angle, dtype=float)
    speed = np.asarray(speed, dtype=float)
    ok = np.ones(angle.size, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    ok = ok & np.isfinite(angle) & np.isfinite(speed)
    refusal = _input_refusal(angle, ok, opts.min_angle_input, "the channel angle")
    if refusal is not None:
        return _refused(name, form, dt, angle.size, refusal)
    a_f = _lowpass(_fill(angle, ok), dt, opts.lowpass_hz)
    v_f = _lowpass(_fill(speed, ok), dt, opts.lowpass_hz)
    accel = np.gradient(v_f, dt)
    use = _edges_invalid(_near_invalid(ok, dt), dt)
    ones = np.ones_like(a_f)
    max_d = round(min(opts.max_delay_s, 0.1) / dt)
    fit = _linear_delay_fit(
        accel, lambda d: np.column_stack([_shift(a_f, d), v_f, ones]), use, max_d
    )
    b1, a1, c = (float(v) for v in fit.theta)
    sd = np.sqrt(np.maximum(np.diag(fit.cov), 0.0))
    params = (
        Parameter("b1", b1, b1 - Z95 * sd[0], b1 + Z95 * sd[0], "m/s²"),
        Parameter("a1", a1, a1 - Z95 * sd[1], a1 + Z95 * sd[1], "1/s"),
        Parameter("c", c, c - Z95 * sd[2], c + Z95 * sd[2], "m/s²"),
    )
    result = ChannelFit(name, form, params, fit.delay * dt, dt, fit.vaf, fit.vaf_fit, angle.size)
    return _vaf_checked(result, opts)
