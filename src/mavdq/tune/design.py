"""The design behind ``mavdq tune``: pure functions on a :class:`ChannelModel`.

**Nominal gains K_i** (Eq. 6), so that ``A_iH = A_i - B_i K_i`` is Hurwitz where asked:

* pole placement (:func:`place`, ``scipy.signal.place_poles``) on the poles of
  :func:`target_poles`, the shape docs/gain-design.md chose, scaled by a bandwidth ``ω_n``
  and a damping ``ζ`` per channel:

  ========  =====================================================  =======================
  channel   poles                                                   defaults
  ========  =====================================================  =======================
  x, y      the pair (ω_n, ζ), the attitude pole ``-a``, and the     ω_n 1.5, ζ 0.8, a 5:
            rate loop's own ``-1/τ`` left where it is (torque        -1.2 ± 0.9j, -5, -20
            level, which has none: ``-4a``)
  yaw       ``-ω_n`` and the rate loop's ``-1/τ_ψ`` left in place   ω_n 2: -2, -1/τ_ψ
            (no ζ; torque level: the pair (ω_n, ζ))
  z         the pair (ω_n, ζ)                                       ω_n √6, ζ 5/(2√6):
                                                                    -2, -3
  ========  =====================================================  =======================

  Leaving ``-1/τ`` in place keeps the gain on the angle rate small, so the ~40 ms the
  rate loop answers late (DESIGN §7) is not amplified. A pair with ζ ≥ 1 is two real poles
  of product ``ω_n²`` and sum ``2ζω_n``; repeated poles (ζ = 1) are placed by Ackermann's
  formula, which ``place_poles`` leaves to single-input systems.
* LQR (:func:`lqr`): ``K = R⁻¹BᵀP`` with ``P`` from ``solve_continuous_are`` and
  Bryson's weights ``Q = diag(1/e_max²)``, ``R = 1/u_max²`` (:data:`DEFAULT_Q`,
  :data:`DEFAULT_R`).

**Robust filter bandwidths f_i** (Eq. 8): the compensator reads ``G⁻¹(p) e_1 - u``, so the
rate loop's delay looks to it like a disturbance it then fights. :func:`choose_f` takes the
largest f of a grid whose loop (nominal feedback, compensator, Padé delay before the plant:
:func:`mavdq.analysis.delay_margin`) keeps a delay margin of at least ``multiple × delay``
(docs/gain-design.md: 4 × 40 ms for x, y, z; 2 × 140 ms for yaw).

**Noise gain** (:func:`noise_gain`): what a larger f costs. Position noise ``n`` on the
measured ``e_1`` reaches the channel input ``u`` through both the nominal feedback and the
compensator (whose feed-through is ``-fⁿ/b``); the noise gain is the peak over frequency of
``|u(jω)/n(jω)|`` in the closed loop without delay (the H∞ norm, its high-frequency
asymptote ``|k1 + fⁿ/b|``). Units: ``u`` per unit of ``e_1``, e.g. (rad/s)/m for x.

**extended's f_o** (:func:`choose_f_o`): the same rule on the whole horizontal loop with the
translational compensator (:func:`mavdq.analysis.horizontal_loop`); its noise gain includes
the shift of the attitude reference. Where the delay never binds (it reads the applied
attitude, so the rate loop's delay is no model error to it), f_o is chosen by a noise
budget when one is given, else the config's f_o is kept.

**cascade** (:func:`scale_cascade`): PX4's gains are kept unless a bandwidth is asked; then
the linearised position loop (ideal attitude, ``ξ'' = a_sp``)::

    (1 + K_vd) s³ + K_vp s² + (K_vp K_p + K_vi) s + K_vi K_p = 0

has every pole scaled by ``α = ω_target/ω_n`` with ``ω_n = √(K_p K_vp/(1 + K_vd))`` by
``K_p, K_vp → α·K_p, α·K_vp`` and ``K_vi → α²·K_vi`` (``K_vd`` unchanged): the same damping,
the asked ω_n. The attitude gains stay PX4's.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.linalg import solve_continuous_are
from scipy.optimize import minimize_scalar

from mavdq.analysis import (
    _free_response,
    _loop_delay_margin,
    _time_segments,
    closed_loop_matrix,
    delay_margin,
    gamma_l1,
    horizontal_loop,
)
from mavdq.control.compensator import compensator_realisation
from mavdq.model.channel_model import ChannelModel, ChannelName

DEFAULT_DELAY_S = 0.04
"""the rate loop's delay where the config has none identified: DESIGN §7 (PX4 and ArduPilot
SITL, 36-44 ms)"""
DEFAULT_YAW_DELAY_S = 0.14
"""yaw's equivalent delay, DESIGN §7 (acceleration-limited, ~140 ms)"""
DEFAULT_ATTITUDE_POLE = 5.0
"""x, y: the attitude pole's speed, rad/s (docs/gain-design.md: -5)."""
TORQUE_RATE_RATIO = 4.0
"""x, y at torque level (no rate-loop pole to keep): the fourth pole at this multiple of the
attitude pole (-20, where the rate level has -1/τ)."""

DEFAULT_BANDWIDTH: dict[ChannelName, float] = {
    "x": 1.5,
    "y": 1.5,
    "yaw": 2.0,
    "z": math.sqrt(6.0),
}
"""ω_n per channel (rad/s): docs/gain-design.md's poles (z: -2, -3 is ω_n √6)."""
DEFAULT_DAMPING: dict[ChannelName, float] = {
    "x": 0.8,
    "y": 0.8,
    "yaw": 5.0 / (2.0 * math.sqrt(6.0)),
    "z": 5.0 / (2.0 * math.sqrt(6.0)),
}
"""ζ of each channel's pair (z: -2, -3 is ζ 5/(2√6) ≈ 1.02; yaw only at torque level)."""

DEFAULT_Q: dict[ChannelName, tuple[float, ...]] = {
    "x": (4.0, 1.0, 0.0, 0.0),
    "y": (4.0, 1.0, 0.0, 0.0),
    "yaw": (4.0, 0.0),
    "z": (1.0, 0.0),
}
"""Bryson: ``1/e_max²`` on e_i. x, y: 0.5 m, 1 m/s, angle and rate free; yaw 0.5 rad; z 1 m."""
DEFAULT_R: dict[ChannelName, float] = {"x": 1.0, "y": 1.0, "yaw": 1.0, "z": 4.0}
"""Bryson: ``1/u_max²``. x, y, yaw: 1 rad/s of rate command; z: 0.5 of thrust."""

DEFAULT_F_GRID: tuple[float, ...] = tuple(0.5 * k for k in range(1, 41))
"""f searched, rad/s: 0.5 to 20 in steps of 0.5."""
SHOWN_F: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 20.0)
"""the f the trade-off table always shows (if on the grid), beside the chosen one."""


class DesignError(ValueError):
    """A design that cannot be made as asked, in one line that says what to change."""


# ----------------------------------------------------------------- poles and K_i


def kept_pole(model: ChannelModel) -> float | None:
    """The model's own lag pole that placement leaves where it is: the rate loop's ``-1/τ``
    (x, y: ``a3`` when ``a2 = 0``; yaw: ``a1`` when ``a0 = 0``); None at torque level."""
    if model.order == 4:
        a2, a3 = model.a[2], model.a[3]
        return float(a3) if a2 == 0.0 and a3 < 0.0 else None
    if model.name == "z":
        return None
    a0, a1 = model.a
    return float(a1) if a0 == 0.0 and a1 < 0.0 else None


def has_pair(model: ChannelModel) -> bool:
    """Whether the channel's design has a pair, hence a damping ζ to choose."""
    return model.order == 4 or kept_pole(model) is None


def pole_pair(omega: float, zeta: float) -> list[complex]:
    """The two roots of ``s² + 2ζω s + ω²``."""
    if zeta < 1.0:
        real, imag = -zeta * omega, omega * math.sqrt(1.0 - zeta * zeta)
        return [complex(real, imag), complex(real, -imag)]
    spread = math.sqrt(zeta * zeta - 1.0)
    return [complex(-omega * (zeta - spread)), complex(-omega * (zeta + spread))]


def target_poles(
    model: ChannelModel,
    bandwidth: float,
    damping: float | None,
    attitude: float = DEFAULT_ATTITUDE_POLE,
) -> np.ndarray:
    """The poles :func:`place` puts ``A_iH``'s at (table in the module docstring).

    ``damping`` None takes :data:`DEFAULT_DAMPING`; a channel without a pair refuses one.
    ``attitude``: x and y's attitude pole is ``-attitude``.
    """
    if not (math.isfinite(bandwidth) and bandwidth > 0.0):
        raise DesignError(f"channel {model.name}: bandwidth {bandwidth:g}: expected > 0 rad/s")
    kept = kept_pole(model)
    if not has_pair(model):
        if damping is not None:
            raise DesignError(
                f"channel {model.name}: no damping to set: its poles are -ω_n and the rate "
                f"loop's own {kept:.4g} rad/s, left in place"
            )
        return np.array([-bandwidth, kept], dtype=complex)
    zeta = DEFAULT_DAMPING[model.name] if damping is None else damping
    if not (math.isfinite(zeta) and zeta > 0.0):
        raise DesignError(f"channel {model.name}: damping {zeta:g}: expected ζ > 0")
    poles = pole_pair(bandwidth, zeta)
    if model.order == 4:
        if not (math.isfinite(attitude) and attitude > 0.0):
            raise DesignError(f"channel {model.name}: attitude pole {attitude:g}: expected > 0")
        fourth = kept if kept is not None else -TORQUE_RATE_RATIO * attitude
        poles += [complex(-attitude), complex(fourth)]
    return np.array(poles, dtype=complex)


def _ackermann(A: np.ndarray, B: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """``K = e_nᵀ W_c⁻¹ φ(A)``: single input, any multiplicity."""
    n = A.shape[0]
    ctrb = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
    coeffs = np.real(np.poly(poles))
    phi = sum(c * np.linalg.matrix_power(A, n - k) for k, c in enumerate(coeffs))
    last = np.zeros((1, n))
    last[0, -1] = 1.0
    gain: np.ndarray = last @ np.linalg.solve(ctrb, phi)
    return gain


def closed_loop_poles(model: ChannelModel, K: np.ndarray) -> np.ndarray:
    """Poles of ``A_iH``, slowest first."""
    poles = np.linalg.eigvals(closed_loop_matrix(model, K))
    return poles[np.lexsort((poles.imag, -poles.real))]


def poles_match(achieved: np.ndarray, asked: np.ndarray, rtol: float = 1e-5) -> bool:
    """Every asked pole has an achieved one within ``rtol`` of the largest."""
    scale = max(float(np.abs(asked).max()), 1e-12)
    return all(float(np.abs(achieved - p).min()) <= rtol * scale for p in asked)


def place(model: ChannelModel, poles: Sequence[complex] | np.ndarray) -> np.ndarray:
    """``K_i`` putting the poles of ``A_iH`` at ``poles`` (``place_poles``; Ackermann for
    repeated poles, which it refuses for one input)."""
    asked = np.asarray(poles, dtype=complex)
    if asked.size != model.order:
        raise DesignError(f"channel {model.name}: {asked.size} poles for order {model.order}")
    if np.any(asked.real >= 0.0):
        raise DesignError(f"channel {model.name}: poles {asked} are not all in the left half-plane")
    A, B = model.A(), model.B()
    repeated = any(
        float(np.abs(asked[i] - asked[j])) < 1e-9 * max(1.0, float(np.abs(asked[i])))
        for i in range(asked.size)
        for j in range(i)
    )
    if repeated:
        gain = _ackermann(A, B, asked)
    else:
        from scipy.signal import place_poles  # 0.5-1 s to import: only where poles are placed

        gain = place_poles(A, B, asked).gain_matrix
    K = np.real(np.asarray(gain, dtype=complex)).ravel()
    if not poles_match(closed_loop_poles(model, K), asked):
        raise DesignError(f"channel {model.name}: the poles {asked} could not be placed")
    return K


def lqr(model: ChannelModel, q: Sequence[float], r: float) -> np.ndarray:
    """``K_i = R⁻¹BᵀP`` for ``∫ eᵀQe + r u² dt``, ``Q = diag(q)``."""
    weights = np.asarray(q, dtype=float)
    if weights.size != model.order:
        raise DesignError(
            f"channel {model.name}: {weights.size} weights in q, expected {model.order} "
            f"(one per e_{model.name}1..e_{model.name}{model.order})"
        )
    if not np.all(np.isfinite(weights)) or np.any(weights < 0.0):
        raise DesignError(f"channel {model.name}: q {list(q)}: expected weights >= 0")
    if not (math.isfinite(r) and r > 0.0):
        raise DesignError(f"channel {model.name}: r {r:g}: expected > 0")
    A, B = model.A(), model.B()
    try:
        P = solve_continuous_are(A, B, np.diag(weights), np.array([[r]]))
    except (ValueError, np.linalg.LinAlgError):
        raise DesignError(
            f"channel {model.name}: no LQR solution for q {list(q)}: weight e_1 (q1 > 0)"
        ) from None
    K = (B.T @ P).ravel() / r
    if not np.all(closed_loop_poles(model, K).real < 0.0):
        raise DesignError(
            f"channel {model.name}: LQR with q {list(q)} is not stabilising: weight e_1 (q1 > 0)"
        )
    return np.asarray(K, dtype=float)


# ----------------------------------------------------------------- noise gain


PEAK_CANDIDATES = 3
"""local maxima of the rough grid that :func:`peak_gain` evaluates exactly"""


def _polynomial_magnitude(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float, omegas: np.ndarray
) -> np.ndarray:
    """``|C (jωI - A)⁻¹ B + D|`` from ``det(sI - A)`` and ``det(sI - A + BC) - det(sI - A)
    = C adj(sI - A) B``: cheap on a grid, and only as accurate as the polynomials."""
    with np.errstate(over="ignore", invalid="ignore"):  # overflow: the caller checks
        den = np.poly(A)
        num = np.poly(A - B @ C) - den
        s = 1j * omegas
        result: np.ndarray = np.abs(np.polyval(num, s) / np.polyval(den, s) + D)
    return result


def peak_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float) -> float:
    """``sup_ω |C (jωI - A)⁻¹ B + D|`` of a stable SISO system (inf if it is not stable):
    a log grid over the poles' decades, refined about its largest sample."""
    eigenvalues = np.linalg.eigvals(A)
    if not np.all(eigenvalues.real < 0.0):
        return math.inf
    size = np.abs(eigenvalues)
    low = 1e-3 * float(size[size > 0].min()) if np.any(size > 0) else 1e-3
    high = 1e3 * float(size.max())
    n = A.shape[0]

    def magnitude(omegas: np.ndarray) -> np.ndarray:
        shifted = 1j * omegas[:, None, None] * np.eye(n) - A
        response = C @ np.linalg.solve(shifted, np.broadcast_to(B, (omegas.size, *B.shape)))
        result: np.ndarray = np.abs(response[:, 0, 0] + D)
        return result

    log_w = np.linspace(math.log10(low), math.log10(high), 2000)
    # The grid is read off the transfer function's polynomials (2000 solves made the
    # whole search seven times slower); its few highest local maxima are then taken again
    # exactly, and the largest of them is where the search is refined.
    rough = _polynomial_magnitude(A, B, C, D, 10.0**log_w)
    if not np.all(np.isfinite(rough)):  # the polynomials overflowed: the exact grid
        rough = magnitude(10.0**log_w)
    padded = np.concatenate(([-np.inf], rough, [-np.inf]))
    peaks = np.flatnonzero((rough >= padded[:-2]) & (rough >= padded[2:]))
    candidates = peaks[np.argsort(rough[peaks])[-PEAK_CANDIDATES:]]
    exact = magnitude(10.0 ** log_w[candidates])
    k = int(candidates[int(np.argmax(exact))])
    best = float(exact.max())
    if 0 < k < log_w.size - 1:
        refined = minimize_scalar(
            lambda lw: -float(magnitude(np.array([10.0**lw]))[0]),
            bounds=(float(log_w[k - 1]), float(log_w[k + 1])),
            method="bounded",
        )
        best = max(best, -float(refined.fun))
    return max(best, abs(D))


def _channel_noise_system(
    model: ChannelModel, K: np.ndarray, f: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``(A, B_n, C_u, D_n)``: state ``[e; z]`` (the plant's errors, the compensator), input
    the noise on the measured e_1, output the channel input u."""
    n = model.order
    a, b = model.A(), model.B()
    real = compensator_realisation(model, f)
    sel = np.zeros((1, n))
    sel[0, 0] = 1.0
    u_e = -np.asarray(K, dtype=float).reshape(1, -1) + real.D[0, 0] * sel
    u_z = real.C
    A = np.vstack(
        [
            np.hstack([a + b @ u_e, b @ u_z]),
            np.hstack([real.B[:, :1] @ sel + real.B[:, 1:] @ u_e, real.A + real.B[:, 1:] @ u_z]),
        ]
    )
    d_n = float(u_e[0, 0])
    b_n = np.vstack([b * d_n, real.B[:, :1] + real.B[:, 1:] * d_n])
    return A, b_n, np.hstack([u_e, u_z]), d_n


def _horizontal_noise_system(
    model: ChannelModel, K: np.ndarray, f: float, f_o: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The same for the whole horizontal loop of :func:`mavdq.analysis.horizontal_loop`
    (with the translational compensator when ``f_o`` is given), read off its matrix: its
    plant rows are ``a + b·u``, so ``u``'s row is what is left of the last one over ``b2``,
    and the noise enters wherever the controller reads ``e_1`` (column 0, less the plant's
    own ``a[:, 0]``)."""
    n = model.order
    A, _, _ = horizontal_loop(model, K, f, f_o)
    plant = np.zeros_like(A)
    plant[:n, :n] = model.A()
    u_row = (A[n - 1] - plant[n - 1]) / model.b[-1]
    b_n = (A[:, 0] - plant[:, 0]).reshape(-1, 1)
    return A, b_n, u_row.reshape(1, -1), float(u_row[0])


def noise_gain(model: ChannelModel, K: np.ndarray, f: float, f_o: float | None = None) -> float:
    """Peak gain from noise on the measured e_1 to the channel input u (module docstring);
    ``f_o``: with extended's translational compensator (x, y)."""
    if f_o is None:
        return peak_gain(*_channel_noise_system(model, K, f))
    return peak_gain(*_horizontal_noise_system(model, K, f, f_o))


# ----------------------------------------------------------------- f_i


def required_margin(delay: float, multiple: float) -> float:
    return delay * multiple


def _margin(model: ChannelModel, K: np.ndarray, f: float, required: float) -> float:
    return delay_margin(model, K, f, limit=max(1.0, 2.0 * required))


@dataclass(frozen=True)
class FChoice:
    """The f that :func:`choose_f` took, and the margin at every f of the grid."""

    f: float | None
    """None: no f of the grid meets the rule"""
    required_margin_s: float
    margins: tuple[tuple[float, float], ...]
    """(f, delay margin s) over the grid, ascending f"""
    noise_max: float | None = None
    noise: tuple[tuple[float, float], ...] = ()
    """(f, noise gain) over the grid, when a noise budget was given"""

    def margin_at(self, f: float) -> float | None:
        return next((m for g, m in self.margins if g == f), None)


def choose_f(
    model: ChannelModel,
    K: np.ndarray,
    grid: Iterable[float],
    required: float,
    noise_max: float | None = None,
) -> FChoice:
    """The largest f of ``grid`` whose loop keeps a delay margin ≥ ``required`` (and a noise
    gain ≤ ``noise_max`` when given): docs/gain-design.md's rule."""
    fs = sorted(set(grid))
    margins = tuple((f, _margin(model, K, f, required)) for f in fs)
    noise = tuple((f, noise_gain(model, K, f)) for f in fs) if noise_max is not None else ()
    quiet = {f for f, g in noise if noise_max is not None and g <= noise_max}
    passing = [f for f, m in margins if m >= required and (noise_max is None or f in quiet)]
    return FChoice(
        f=max(passing) if passing else None,
        required_margin_s=required,
        margins=margins,
        noise_max=noise_max,
        noise=noise,
    )


@dataclass(frozen=True)
class TradeOffRow:
    """One f of a channel's trade-off table: what it buys (γ), what it costs (margin, noise)."""

    f: float
    gamma: float
    """Theorem 1's γ over every state of e_i"""
    gamma_e1: float
    gamma_accuracy: float
    delay_margin_s: float
    noise_gain: float
    meets_rule: bool


def trade_off_row(
    model: ChannelModel, K: np.ndarray, f: float, required: float, margin: float | None = None
) -> TradeOffRow:
    gamma = gamma_l1(model, K, f)
    margin = _margin(model, K, f, required) if margin is None else margin
    return TradeOffRow(
        f=f,
        gamma=gamma.gamma,
        gamma_e1=gamma.gamma_e1,
        gamma_accuracy=gamma.accuracy,
        delay_margin_s=margin,
        noise_gain=noise_gain(model, K, f),
        meets_rule=margin >= required,
    )


def shown_f(
    grid: Sequence[float], chosen: float | None, extra: Iterable[float] = ()
) -> list[float]:
    """The rows a trade-off table shows: :data:`SHOWN_F` on the grid, the chosen f and its
    neighbours on the grid, and ``extra`` (the input config's f)."""
    fs = sorted(set(grid))
    shown = {f for f in fs if any(math.isclose(f, s) for s in SHOWN_F)}
    if chosen is not None and chosen in fs:
        k = fs.index(chosen)
        shown.update(fs[max(0, k - 1) : k + 2])
    shown.update(extra)
    return sorted(shown)


# ----------------------------------------------------------------- extended's f_o


@dataclass(frozen=True)
class OuterRow:
    """One f_o: the delay margin of the whole horizontal loop and its noise gain (the worse
    of x and y)."""

    f_o: float
    delay_margin_s: float
    noise_gain: float
    meets_rule: bool


@dataclass(frozen=True)
class OuterChoice:
    f_o: float
    reason: Literal["delay", "noise budget", "kept"]
    delay_binds: bool
    """some f_o of the grid fails the delay rule"""
    required_margin_s: float
    rows: tuple[OuterRow, ...]
    """every f_o of the grid and the config's, ascending"""
    noise_max: float | None = None


def _step_peak(A: np.ndarray, E: np.ndarray, C: np.ndarray) -> float:
    """Largest ``|y|`` of the step response ``C A⁻¹ (e^{At} − I) E`` (as analyze computes it)."""
    poles = np.linalg.eigvals(A)
    segments = _time_segments(poles, points_per_scale=200.0, decay=30.0)
    _, states = _free_response(A, E[:, 0], segments)
    c_ainv = np.linalg.solve(A.T, C.T).T
    return float(np.abs((states - E[:, 0]) @ c_ainv.T).max())


@dataclass(frozen=True)
class HorizontalDesign:
    """One horizontal channel as designed: model, K_i, f_i."""

    model: ChannelModel
    K: np.ndarray
    f: float


def outer_row(loops: Sequence[HorizontalDesign], f_o: float, required: float) -> OuterRow:
    limit = max(1.0, 2.0 * required)
    margin = min(_loop_delay_margin(d.model, d.K, d.f, f_o, limit) for d in loops)
    noise = max(noise_gain(d.model, d.K, d.f, f_o) for d in loops)
    return OuterRow(f_o, margin, noise, margin >= required)


def step_peak(loops: Sequence[HorizontalDesign], f_o: float | None) -> float:
    """What f_o buys: the largest ``|e_1|`` after a unit step of an acceleration-level
    disturbance (m per m/s², worse of x and y); ``f_o`` None: ``paper``, without it."""
    return max(_step_peak(*horizontal_loop(d.model, d.K, d.f, f_o)) for d in loops)


def choose_f_o(
    loops: Sequence[HorizontalDesign],
    grid: Iterable[float],
    required: float,
    current: float,
    noise_max: float | None = None,
) -> OuterChoice:
    """extended's f_o, one for x and y: the largest f_o of the grid meeting the delay rule on
    both (capped by ``noise_max`` when given); where the delay never binds, by ``noise_max``
    alone, or the config's ``current`` value kept."""
    fs = sorted(set(grid) | {current})
    rows = tuple(outer_row(loops, f_o, required) for f_o in fs)
    delay_ok = [r for r in rows if r.meets_rule]
    binds = len(delay_ok) < len(rows)
    reason: Literal["delay", "noise budget", "kept"]
    if noise_max is not None:
        quiet = [r for r in delay_ok if r.noise_gain <= noise_max]
        if not quiet:
            lowest = min(rows, key=lambda r: r.noise_gain)
            raise DesignError(
                f"extended f_o: no f_o on the grid keeps the noise gain <= {noise_max:g} with "
                f"the delay margin (least: {lowest.noise_gain:.3g} at f_o = {lowest.f_o:g})"
            )
        chosen = max(r.f_o for r in quiet)
        noise_limits = chosen < max(r.f_o for r in delay_ok)
        reason = "noise budget" if noise_limits or not binds else "delay"
    elif binds:
        if not delay_ok:
            raise DesignError(
                f"extended f_o: no f_o on the grid keeps a delay margin of {1000 * required:.0f} ms"
            )
        chosen, reason = max(r.f_o for r in delay_ok), "delay"
    else:
        chosen, reason = current, "kept"
    return OuterChoice(
        f_o=chosen,
        reason=reason,
        delay_binds=binds,
        required_margin_s=required,
        rows=rows,
        noise_max=noise_max,
    )


# ----------------------------------------------------------------- cascade

CascadeAxisName = Literal["xy", "z"]
CASCADE_AXES: tuple[CascadeAxisName, ...] = ("xy", "z")
CASCADE_KEYS: dict[CascadeAxisName, tuple[str, str, str, str]] = {
    "xy": ("xy_p", "xy_vel_p_acc", "xy_vel_i_acc", "xy_vel_d_acc"),
    "z": ("z_p", "z_vel_p_acc", "z_vel_i_acc", "z_vel_d_acc"),
}


def cascade_natural_frequency(gains: Mapping[str, float], axis: CascadeAxisName) -> float:
    """``√(K_p K_vp/(1 + K_vd))``: ω_n of the linearised position loop, integrator aside."""
    p, vel_p, _, vel_d = (gains[k] for k in CASCADE_KEYS[axis])
    return math.sqrt(p * vel_p / (1.0 + vel_d))


def cascade_poles(gains: Mapping[str, float], axis: CascadeAxisName) -> np.ndarray:
    """Roots of ``(1 + K_vd) s³ + K_vp s² + (K_vp K_p + K_vi) s + K_vi K_p``."""
    p, vel_p, vel_i, vel_d = (gains[k] for k in CASCADE_KEYS[axis])
    roots: np.ndarray = np.roots([1.0 + vel_d, vel_p, vel_p * p + vel_i, vel_i * p])
    return roots[np.lexsort((roots.imag, -roots.real))]


@dataclass(frozen=True)
class CascadeAxis:
    axis: CascadeAxisName
    omega_before: float
    omega_after: float
    poles_before: tuple[complex, ...]
    poles_after: tuple[complex, ...]
    warnings: tuple[str, ...] = field(default=())


def scale_cascade(
    gains: Mapping[str, float], bandwidth: Mapping[str, float]
) -> tuple[dict[str, float], list[CascadeAxis]]:
    """cascade's gains with each asked axis (``xy``, ``z``) of its linearised position loop
    scaled to ω_n (module docstring); the other gains as given."""
    new = dict(gains)
    axes: list[CascadeAxis] = []
    for name, omega in bandwidth.items():
        axis = next((a for a in CASCADE_AXES if a == name), None)
        if axis is None:
            raise DesignError(f"cascade {name}: unknown axis; expected one of xy, z")
        if not (math.isfinite(omega) and omega > 0.0):
            raise DesignError(f"cascade {axis}: bandwidth {omega:g}: expected > 0 rad/s")
        before = cascade_natural_frequency(gains, axis)
        alpha = omega / before
        p, vel_p, vel_i, _ = CASCADE_KEYS[axis]
        new[p] = gains[p] * alpha
        new[vel_p] = gains[vel_p] * alpha
        new[vel_i] = gains[vel_i] * alpha * alpha
        warnings: list[str] = []
        if axis == "xy":
            attitude = min(gains["roll_p"], gains["pitch_p"])
            if attitude < 3.0 * omega:
                warnings.append(
                    f"the attitude loop (roll_p/pitch_p {attitude:g} rad/s) is less than 3x "
                    f"faster than {omega:g} rad/s: the linearisation assumes it is"
                )
        axes.append(
            CascadeAxis(
                axis=axis,
                omega_before=before,
                omega_after=cascade_natural_frequency(new, axis),
                poles_before=tuple(complex(x) for x in cascade_poles(gains, axis)),
                poles_after=tuple(complex(x) for x in cascade_poles(new, axis)),
                warnings=tuple(warnings),
            )
        )
    return new, axes
