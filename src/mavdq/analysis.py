"""Section 4 as a product: closed-loop poles, Theorem 1's γ, and the design at the loop rate.

Per channel:

* poles of ``A_iH = A_i - B_i K_i`` (Eq. 7), their damping, Hurwitz or not;
* the 2 % settling time of ``e_1`` from a unit initial error ``e(0) = [1, 0, …]``
  of the nominal loop ``e' = A_iH e``;
* ``γ_i = ‖(sI - A_iH)⁻¹ B_i (1 - F_i(s))‖_1``: the L1 norm of the impulse response
  from Δ_i to e_i, taken as the largest ``∫|h_k(t)| dt`` over the components of
  ``e_i`` (the induced ∞-norm, as Eq. 14 uses it), and ``γ_e1`` for the tracking
  error e_i1 alone. Computed on an exactly
  propagated multi-scale time grid; the stated accuracy is the difference from
  the same samples taken at twice the step, plus a bound on the tail past the horizon;
* the spectral radius of the discretised closed loop at the loop rate: ZOH plant,
  ``u = -K e + u_R`` with the ZOH-discretised compensator, exactly as flown.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from math import factorial

import numpy as np
from scipy.linalg import expm

from mavdq.config.schema import ControllerConfig
from mavdq.control.compensator import CompensatorRealisation, compensator_realisation
from mavdq.control.discretise import zoh
from mavdq.model.channel_model import CHANNELS, ChannelModel, ChannelName, channel_models

SLOW_POLE_RAD_S = 0.2
"""A closed-loop pole slower than this (|Re| below it) is reported as poor."""
LOW_DAMPING = 0.3
GAMMA_RTOL = 1e-4


@dataclass(frozen=True)
class ChannelAnalysis:
    channel: ChannelName
    poles: tuple[complex, ...]
    damping: tuple[float, ...]
    hurwitz: bool
    settling_s: float
    f: float
    gamma: float
    gamma_e1: float
    gamma_accuracy: float
    discrete_spectral_radius: float
    delay_margin_s: float
    warnings: tuple[str, ...] = field(default=())

    def to_json(self) -> dict[str, object]:
        return {
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "damping": [float(z) for z in self.damping],
            "hurwitz": self.hurwitz,
            "gamma": self.gamma,
            "gamma_e1": self.gamma_e1,
            "gamma_accuracy": self.gamma_accuracy,
            "f": self.f,
            "settling_s": self.settling_s,
            "discrete_spectral_radius": self.discrete_spectral_radius,
            "delay_margin_s": self.delay_margin_s,
            "warnings": list(self.warnings),
        }


# ----------------------------------------------------------------- building blocks


def closed_loop_matrix(model: ChannelModel, K: np.ndarray) -> np.ndarray:
    """``A_iH = A_i - B_i K_i`` (Eq. 7)."""
    a_h: np.ndarray = model.A() - model.B() @ np.asarray(K, dtype=float).reshape(1, -1)
    return a_h


def robust_filter_complement(order: int, f: float) -> tuple[np.ndarray, ...]:
    """State space of ``1 - F(s)``, ``F = fⁿ/(s + f)ⁿ`` (Eq. 8)."""
    den = np.poly(np.full(order, -f))
    from scipy.signal import tf2ss  # 1 s to import: not on fly's start-up path

    a, b, c, d = tf2ss([f**order], den)
    return a, b, -c, 1.0 - d


def disturbance_to_error_system(
    model: ChannelModel, K: np.ndarray, f: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of ``(sI - A_H)⁻¹ B (1 - F)`` (Eq. 13 for one channel), output e_i."""
    a_h = closed_loop_matrix(model, K)
    a_f, b_f, c_f, d_f = robust_filter_complement(model.order, f)
    n, m = a_h.shape[0], a_f.shape[0]
    b_i = model.B()
    A = np.zeros((m + n, m + n))
    A[:m, :m] = a_f
    A[m:, :m] = b_i @ c_f
    A[m:, m:] = a_h
    B = np.vstack([b_f, b_i * float(d_f.item())])
    C = np.hstack([np.zeros((n, m)), np.eye(n)])
    return A, B, C


def _time_segments(
    eigenvalues: np.ndarray, points_per_scale: float, decay: float
) -> list[tuple[float, int]]:
    """Multi-scale grid as ``(step, count)`` runs: fine while fast modes live, then coarser.

    At time t the step resolves the fastest mode that has not yet decayed by
    ``e^-decay``, rounded down to ``h_min·2^k`` so few propagators are needed.
    """
    rates = np.abs(eigenvalues)
    deaths = decay / np.maximum(np.abs(eigenvalues.real), 1e-12)
    horizon = deaths.max()
    h_min = 1.0 / (points_per_scale * rates.max())
    segments: list[tuple[float, int]] = []
    t = 0.0
    while t < horizon:
        alive = deaths > t
        h = 1.0 / (points_per_scale * rates[alive].max())
        h = h_min * 2.0 ** np.floor(np.log2(max(h / h_min, 1.0)))
        # Keep this step until the next mode dies (the slowest dies at the horizon).
        until = deaths[alive].min()
        count = max(1, int(np.ceil((until - t) / h)))
        segments.append((float(h), count))
        t += count * h
    return segments


def _free_response(
    A: np.ndarray, x0: np.ndarray, segments: list[tuple[float, int]], block: int = 256
) -> tuple[np.ndarray, np.ndarray]:
    """Exact samples ``x(t_k) = e^{A t_k} x0`` on the grid, propagated a block at a time."""
    times: list[np.ndarray] = [np.zeros(1)]
    states = [x0[None, :]]
    x = x0
    t = 0.0
    for h, count in segments:
        phi = expm(A * h)
        stack = phi[None]  # Φ^1..Φ^k, doubled (one batched product each) until k = block
        while stack.shape[0] < block:
            stack = np.concatenate([stack, stack @ stack[-1]])
        stack = stack[:block]
        remaining = count
        while remaining > 0:
            m = min(block, remaining)
            chunk = stack[:m] @ x
            states.append(chunk)
            times.append(t + h * np.arange(1, m + 1))
            x = chunk[-1]
            t += h * m
            remaining -= m
    return np.concatenate(times), np.concatenate(states)


@dataclass(frozen=True)
class _Impulse:
    """Exact samples of ``x(t) = e^{At} B`` on the multi-scale grid, and the decay rate
    ``σ_slowest`` of the slowest mode (for the tail bound)."""

    times: np.ndarray
    states: np.ndarray
    slowest: float


def _impulse(A: np.ndarray, B: np.ndarray, points_per_scale: float, decay: float) -> _Impulse:
    eigenvalues = np.linalg.eigvals(A)
    times, states = _free_response(A, B[:, 0], _time_segments(eigenvalues, points_per_scale, decay))
    return _Impulse(times, states, float(np.abs(eigenvalues.real).min()))


def _every_other(impulse: _Impulse) -> _Impulse:
    """The same exact samples at twice the step: every other one, and the last (so the
    horizon is the same)."""
    size = impulse.times.size
    kept = np.arange(0, size, 2)
    if kept[-1] != size - 1:
        kept = np.append(kept, size - 1)
    return _Impulse(impulse.times[kept], impulse.states[kept], impulse.slowest)


def _impulse_l1(impulse: _Impulse, C: np.ndarray) -> tuple[np.ndarray, float]:
    """``(∫|h_k| per output k, tail bound)``: trapezoid on the exact samples; the tail past
    the horizon is bounded by ``|h(horizon)| / σ_slowest``."""
    magnitude = np.abs(impulse.states @ C.T)
    per_output = np.trapezoid(magnitude, impulse.times, axis=0)
    tail = float(magnitude[-1].max() / impulse.slowest)
    return per_output, tail


@dataclass(frozen=True)
class Gamma:
    """Theorem 1's gain for one channel."""

    gamma: float
    """``max_k ∫|h_k|`` over every component of e_i: the γ of Eq. 14"""
    gamma_e1: float
    """the same for e_i1 alone, the tracking error"""
    accuracy: float
    """bound on the numerical error of both (step doubling + tail)"""


def gamma_l1(model: ChannelModel, K: np.ndarray, f: float) -> Gamma:
    """Theorem 1's ``γ_i`` (and its e_1 part) with a stated numerical accuracy.

    Only the e_1 part falls for every f: the derivative states (e.g. the angle rate
    e_x4, which Δ drives directly) keep most of a disturbance faster than f, so the
    full γ falls only once f passes the channel's fastest closed-loop pole -- the
    "sufficiently large f" of the theorem.
    """
    A, B, C = disturbance_to_error_system(model, K, f)
    impulse = _impulse(A, B, points_per_scale=400.0, decay=30.0)
    fine, tail = _impulse_l1(impulse, C)
    # The samples are exact, so the trapezoid at twice the step differs from it by the
    # rule's own error alone: no second propagation on a coarser grid is needed.
    coarse, _ = _impulse_l1(_every_other(impulse), C)
    accuracy = float(np.abs(fine - coarse).max()) + tail
    return Gamma(gamma=float(fine.max()), gamma_e1=float(fine[0]), accuracy=accuracy)


def settling_time(a_h: np.ndarray, tolerance: float = 0.02) -> float:
    """Last time ``|e_1|`` leaves ``tolerance`` from ``e(0) = [1, 0, …]`` under ``e' = A_H e``."""
    x0 = np.zeros(a_h.shape[0])
    x0[0] = 1.0
    segments = _time_segments(np.linalg.eigvals(a_h), points_per_scale=100.0, decay=30.0)
    times, states = _free_response(a_h, x0, segments)
    outside = np.nonzero(np.abs(states[:, 0]) > tolerance)[0]
    return float(times[outside[-1] + 1]) if outside.size else 0.0


def discrete_closed_loop(model: ChannelModel, K: np.ndarray, f: float, dt: float) -> np.ndarray:
    """State matrix of ``[e; z]`` with the ZOH plant and the discrete controller as flown."""
    n = model.order
    phi, gamma = zoh(model.A(), model.B(), dt)
    real = compensator_realisation(model, f)
    ad, bd = zoh(real.A, real.B, dt)
    k = np.asarray(K, dtype=float).reshape(1, -1)
    # u = -K e + C z + D_e e_1
    u_e = -k.copy()
    u_e[0, 0] += real.D[0, 0]
    u_z = real.C
    e1 = np.zeros((1, n))
    e1[0, 0] = 1.0
    top = np.hstack([phi + gamma @ u_e, gamma @ u_z])
    bottom = np.hstack([bd[:, :1] @ e1 + bd[:, 1:] @ u_e, ad + bd[:, 1:] @ u_z])
    return np.vstack([top, bottom])


@lru_cache(maxsize=4096)
def _pade_delay(delay: float, order: int = 3) -> tuple[np.ndarray, ...]:
    """State space of the order-n Padé approximation of ``e^{-s·delay}`` (closed form:
    coefficient k is ``(2n-k)! n! / ((2n)! k! (n-k)!) · (∓delay)^k``).

    Kept per delay, read-only: every delay-margin bisection from the same limit visits
    the same first delays, and ``tune`` runs a few hundred of them."""
    n = order
    coeffs = np.array(
        [
            factorial(2 * n - k)
            * factorial(n)
            / (factorial(2 * n) * factorial(k) * factorial(n - k))
            for k in range(n + 1)
        ]
    )
    powers = delay ** np.arange(n + 1)
    num = (coeffs * powers * (-1.0) ** np.arange(n + 1))[::-1]
    den = (coeffs * powers)[::-1]
    from scipy.signal import tf2ss  # 1 s to import: not on fly's start-up path

    realisation: tuple[np.ndarray, ...] = tf2ss(num / den[0], den / den[0])
    for matrix in realisation:
        matrix.setflags(write=False)
    return realisation


def delayed_closed_loop(model: ChannelModel, K: np.ndarray, f: float, delay: float) -> np.ndarray:
    """``[e; z; d]`` of the continuous loop with a transport delay before the plant input.

    The autopilot's rate loop answers ~40 ms late (DESIGN §7); the compensator, which
    reads ``G⁻¹ e_1 - u``, takes that mismatch for a disturbance, so its bandwidth
    trades γ against this margin.
    """
    return _delayed_loop(model.A(), model.B(), compensator_realisation(model, f), K, delay)


def _delayed_loop(
    a: np.ndarray, b: np.ndarray, real: CompensatorRealisation, K: np.ndarray, delay: float
) -> np.ndarray:
    """:func:`delayed_closed_loop` from the channel's ``A``, ``B`` and compensator, which
    a delay-margin bisection builds once."""
    n = a.shape[0]
    ad, bd, cd, dd = _pade_delay(delay)
    nd = ad.shape[0]
    sel = np.zeros((1, n))
    sel[0, 0] = 1.0
    u_e = -np.asarray(K, dtype=float).reshape(1, -1) + real.D[0, 0] * sel
    u_z = real.C
    return np.vstack(
        [
            np.hstack([a + b @ (dd * u_e), b @ (dd * u_z), b @ cd]),
            np.hstack(
                [
                    real.B[:, :1] @ sel + real.B[:, 1:] @ u_e,
                    real.A + real.B[:, 1:] @ u_z,
                    np.zeros((n, nd)),
                ]
            ),
            np.hstack([bd @ u_e, bd @ u_z, ad]),
        ]
    )


def delay_margin(
    model: ChannelModel, K: np.ndarray, f: float, limit: float = 1.0, resolution: float = 1e-3
) -> float:
    """Largest input delay (s) the loop with its compensator survives, by bisection (Padé 3).

    Returns ``limit`` when the loop is still stable there.
    """

    a, b, real = model.A(), model.B(), compensator_realisation(model, f)

    def stable(delay: float) -> bool:
        if delay <= 0.0:
            return bool(np.all(np.linalg.eigvals(closed_loop_matrix(model, K)).real < 0.0))
        return bool(np.linalg.eigvals(_delayed_loop(a, b, real, K, delay)).real.max() < 0.0)

    if stable(limit):
        return limit
    low, high = 0.0, limit
    while high - low > resolution:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return low


# ----------------------------------------------------------------- the report


def analyse_channel(
    model: ChannelModel, K: np.ndarray, f: float, loop_rate_hz: float
) -> ChannelAnalysis:
    a_h = closed_loop_matrix(model, K)
    poles = np.linalg.eigvals(a_h)
    poles = poles[np.lexsort((poles.imag, poles.real))]
    magnitudes = np.abs(poles)
    damping = tuple(
        float(-p.real / m) if m > 0 else 1.0 for p, m in zip(poles, magnitudes, strict=True)
    )
    hurwitz = bool(np.all(poles.real < 0.0))
    warnings: list[str] = []
    if not hurwitz:
        warnings.append("A_H is not Hurwitz: the nominal loop is unstable")
        settling = float("inf")
        gamma = Gamma(float("inf"), float("inf"), 0.0)
    else:
        settling = settling_time(a_h)
        gamma = gamma_l1(model, K, f)
        slow = [p for p in poles if -p.real < SLOW_POLE_RAD_S]
        if slow:
            warnings.append(
                f"pole at {slow[0].real:.3g} rad/s is slower than -{SLOW_POLE_RAD_S} rad/s "
                f"(time constant {-1.0 / slow[0].real:.3g} s)"
            )
        if min(damping) < LOW_DAMPING:
            warnings.append(f"damping ratio {min(damping):.2f} is below {LOW_DAMPING}")
    radius = float(
        np.abs(np.linalg.eigvals(discrete_closed_loop(model, K, f, 1.0 / loop_rate_hz))).max()
    )
    if radius >= 1.0:
        warnings.append(
            f"discretised loop is unstable at {loop_rate_hz:g} Hz (spectral radius "
            f"{radius:.3g} >= 1): raise loop_rate_hz or lower the gains"
        )
    elif hurwitz and np.abs(poles).max() * (1.0 / loop_rate_hz) > 0.5:
        warnings.append(
            f"fastest pole {np.abs(poles).max():.3g} rad/s is fast for {loop_rate_hz:g} Hz "
            f"(|p|·dt = {np.abs(poles).max() / loop_rate_hz:.2f} > 0.5)"
        )
    margin = delay_margin(model, K, f) if hurwitz else 0.0
    return ChannelAnalysis(
        channel=model.name,
        poles=tuple(complex(p) for p in poles),
        damping=damping,
        hurwitz=hurwitz,
        settling_s=settling,
        f=f,
        gamma=gamma.gamma,
        gamma_e1=gamma.gamma_e1,
        gamma_accuracy=gamma.accuracy,
        discrete_spectral_radius=radius,
        delay_margin_s=margin,
        warnings=tuple(warnings),
    )


def analyse(config: ControllerConfig) -> dict[ChannelName, ChannelAnalysis]:
    models = channel_models(config)
    return {
        ch: analyse_channel(
            models[ch],
            np.asarray(getattr(config.channels, ch).K, dtype=float),
            getattr(config.channels, ch).f,
            config.loop_rate_hz,
        )
        for ch in CHANNELS
    }


# ----------------------------------------------------------------- extended (x, y)


def horizontal_loop(
    model: ChannelModel,
    K: np.ndarray,
    f: float,
    f_o: float | None,
    delay: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, E, C)`` of one horizontal channel's whole loop, regulating to a still reference
    at yaw 0: state ``[e; z; z_o; d]`` (errors, the channel's compensator, the
    translational compensator when ``f_o`` is given, the Padé delay before the plant),
    ``E`` the input of an acceleration-level disturbance (``ξ'' = … + d``), ``C`` picks
    ``e_1``.

    The translational compensator (:mod:`mavdq.control.extended`) reads ``w = [ξ, a]`` =
    ``[e_1, b1 e_3]`` here and shifts the attitude reference by ``θ_R = a_R/b1``:
    ``ê = e − [0, 0, θ_R, θ_R']``, ``u = −K ê + u_R``.
    """
    return _assembled(_loop_parts(model, K, f, f_o), delay)


@dataclass(frozen=True)
class _LoopParts:
    """What :func:`horizontal_loop` builds before the delay: a loop-margin bisection
    builds it once and assembles it per delay."""

    a: np.ndarray
    b: np.ndarray
    inner: CompensatorRealisation
    sel1: np.ndarray
    u_e: np.ndarray
    u_z: np.ndarray
    u_o: np.ndarray
    a_o: np.ndarray
    b_oe: np.ndarray


def _loop_parts(model: ChannelModel, K: np.ndarray, f: float, f_o: float | None) -> _LoopParts:
    n = model.order
    if n != 4:
        raise ValueError(f"channel {model.name}: the translational loop is for x and y")
    a, b = model.A(), model.B()
    b1 = model.b[0]
    k = np.asarray(K, dtype=float).reshape(1, -1)
    inner = compensator_realisation(model, f)
    sel1 = np.zeros((1, n))
    sel1[0, 0] = 1.0
    # u = U_e e + U_z z + U_o z_o (no delay yet)
    u_e = -k + inner.D[0, 0] * sel1
    u_z = inner.C
    n_o = 0 if f_o is None else 2
    u_o = np.zeros((1, n_o))
    a_o = np.zeros((n_o, n_o))
    b_oe = np.zeros((n_o, n))
    if f_o is not None:
        outer = compensator_realisation(ChannelModel("x", (model.a[0], model.a[1]), (1.0,)), f_o)
        m_w = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, b1, 0.0]])  # w = [ξ, a]
        m_wdot = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, b1]])  # w' (e3' = e4)
        # θ_R = (C_o z_o + D_o w)/b1, θ_R' = (C_o (A_o z_o + B_o w) + D_o w')/b1
        th_z = outer.C / b1
        th_e = outer.D @ m_w / b1
        thd_z = outer.C @ outer.A / b1
        thd_e = (outer.C @ outer.B @ m_w + outer.D @ m_wdot) / b1
        k3, k4 = k[0, 2], k[0, 3]
        # −K ê = −K e + k3 θ_R + k4 θ_R'
        u_e = u_e + k3 * th_e + k4 * thd_e
        u_o = k3 * th_z + k4 * thd_z
        a_o = outer.A
        b_oe = outer.B @ m_w
    return _LoopParts(a, b, inner, sel1, u_e, u_z, u_o, a_o, b_oe)


def _assembled(parts: _LoopParts, delay: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a, b, inner, sel1 = parts.a, parts.b, parts.inner, parts.sel1
    u_e, u_z, u_o, a_o, b_oe = parts.u_e, parts.u_z, parts.u_o, parts.a_o, parts.b_oe
    n, n_o = a.shape[0], a_o.shape[0]
    if delay > 0.0:
        ad, bd, cd, dd = _pade_delay(delay)
    else:
        ad, bd, cd, dd = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)))
    nd = ad.shape[0]
    u_all = np.hstack([u_e, u_z, u_o, np.zeros((1, nd))])  # u from the whole state
    size = n + n + n_o + nd
    A = np.zeros((size, size))
    rows_e, rows_z = slice(0, n), slice(n, 2 * n)
    rows_o, rows_d = slice(2 * n, 2 * n + n_o), slice(2 * n + n_o, size)
    # plant: e' = A e + B (C_d x_d + D_d u)
    A[rows_e] += b @ (dd * u_all)
    A[rows_e, rows_e] += a
    A[rows_e, rows_d] += b @ cd
    # the channel's compensator reads e_1 and the command it sent
    A[rows_z] += inner.B[:, 1:] @ u_all
    A[rows_z, rows_e] += inner.B[:, :1] @ sel1
    A[rows_z, rows_z] += inner.A
    # the translational compensator reads ξ and a
    A[rows_o, rows_e] += b_oe
    A[rows_o, rows_o] += a_o
    # the delay's own states
    A[rows_d] += bd @ u_all
    A[rows_d, rows_d] += ad
    E = np.zeros((size, 1))
    E[1, 0] = 1.0  # ξ'' = … + d
    C = np.zeros((1, size))
    C[0, 0] = 1.0
    return A, E, C


@dataclass(frozen=True)
class HorizontalAnalysis:
    """One horizontal channel flown by ``paper`` and by ``extended``, side by side."""

    channel: ChannelName
    f_o: float
    slowest_pole: tuple[complex, complex]
    """(paper, extended): the closed loop's slowest pole"""
    dc_gain: tuple[float, float]
    """(paper, extended): steady ``e_1`` per m/s² of acceleration disturbance"""
    gamma_acc: tuple[float, float]
    """(paper, extended): ``∫|h|`` from that disturbance to ``e_1`` (m per m/s²·s)"""
    step_peak: tuple[float, float]
    """(paper, extended): largest ``|e_1|`` after a unit step of it (m per m/s²): the
    excursion a sudden steady wind causes"""
    delay_margin_s: tuple[float, float]

    def to_json(self) -> dict[str, object]:
        return {
            "f_o": self.f_o,
            "slowest_pole": [[p.real, p.imag] for p in self.slowest_pole],
            "dc_gain_m_per_m_s2": list(self.dc_gain),
            "gamma_acc": list(self.gamma_acc),
            "step_peak_m_per_m_s2": list(self.step_peak),
            "delay_margin_s": list(self.delay_margin_s),
        }


def _loop_delay_margin(
    model: ChannelModel, K: np.ndarray, f: float, f_o: float | None, limit: float = 1.0
) -> float:
    parts = _loop_parts(model, K, f, f_o)

    def stable(delay: float) -> bool:
        A, _, _ = _assembled(parts, delay)
        return bool(np.linalg.eigvals(A).real.max() < 0.0)

    if not stable(0.0):
        return 0.0
    if stable(limit):
        return limit
    low, high = 0.0, limit
    while high - low > 1e-3:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return low


def analyse_horizontal(config: ControllerConfig) -> dict[ChannelName, HorizontalAnalysis]:
    """``paper`` against ``extended`` on x and y (the config's ``extended:`` section)."""
    if config.extended is None:
        raise ValueError(f"config {config.name}: no `extended:` section to analyse")
    f_o = config.extended.f_o
    models = channel_models(config)
    results: dict[ChannelName, HorizontalAnalysis] = {}
    for ch in ("x", "y"):
        model = models[ch]
        gains = getattr(config.channels, ch)
        K = np.asarray(gains.K, dtype=float)
        slowest, dc, gamma, peak, margin = [], [], [], [], []
        for outer in (None, f_o):
            A, E, C = horizontal_loop(model, K, gains.f, outer)
            poles = np.linalg.eigvals(A)
            slowest.append(complex(poles[np.argmin(np.abs(poles.real))]))
            dc.append(float((C @ np.linalg.solve(-A, E)).item()))
            impulse = _impulse(A, E, points_per_scale=200.0, decay=30.0)
            l1, _ = _impulse_l1(impulse, C)
            gamma.append(float(l1[0]))
            # step response y(t) = C A⁻¹ (e^{At} − I) E, from the impulse's exact samples
            c_ainv = np.linalg.solve(A.T, C.T).T
            peak.append(float(np.abs((impulse.states - E[:, 0]) @ c_ainv.T).max()))
            margin.append(_loop_delay_margin(model, K, gains.f, outer))
        results[ch] = HorizontalAnalysis(
            channel=ch,
            f_o=f_o,
            slowest_pole=(slowest[0], slowest[1]),
            dc_gain=(dc[0], dc[1]),
            gamma_acc=(gamma[0], gamma[1]),
            step_peak=(peak[0], peak[1]),
            delay_margin_s=(margin[0], margin[1]),
        )
    return results
