"""The compensator realisation against its transfer function ``-F(p)[G⁻¹(p) e_1 - u]``
and against Eq. 10 as printed (DESIGN §3)."""

from __future__ import annotations

import numpy as np
import pytest

from mavdq.control.compensator import compensator_realisation, shifted_coefficients
from mavdq.control.discretise import zoh
from mavdq.model import ChannelModel

FREQUENCIES = np.logspace(-2, 3, 40)


def _frequency_response(real, w: float) -> np.ndarray:
    """``[H_e(jw), H_u(jw)]`` of the realisation."""
    n = real.A.shape[0]
    return (real.C @ np.linalg.solve(1j * w * np.eye(n) - real.A, real.B) + real.D)[0]


def _expected(model: ChannelModel, f: float, w: float) -> np.ndarray:
    """``u_R = -F G⁻¹ e_1 + F u`` with ``F = fⁿ/(p+f)ⁿ`` and ``G = b/D``."""
    s = 1j * w
    n = model.order
    F = f**n / (s + f) ** n
    g_inv = np.polyval(model.denominator(), s) / model.input_gain
    return np.array([-F * g_inv, F])


MODELS = [
    ChannelModel("yaw", (0.0, 0.0), (9.81,)),  # Table 1
    ChannelModel("yaw", (0.0, -1.0 / 0.3), (1.0 / 0.3,)),  # rate level: a1 = -1/τ
    ChannelModel("z", (-0.7, 0.4), (3.0,)),  # every coefficient non-zero
    ChannelModel("x", (0.0, 0.0, 0.0, 0.0), (9.81, 9.7)),  # Table 1
    ChannelModel("x", (0.0, 0.0, 0.0, -20.0), (9.81, 20.0)),  # rate level
    ChannelModel("y", (-0.3, -0.2, -1.5, -4.0), (9.0, 7.0)),  # every coefficient non-zero
]


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.name}{m.a}")
@pytest.mark.parametrize("f", [0.5, 1.0, 3.0, 12.0])
def test_realisation_equals_transfer_function(model: ChannelModel, f: float) -> None:
    real = compensator_realisation(model, f)
    for w in FREQUENCIES:
        got = _frequency_response(real, w)
        want = _expected(model, f, w)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_shifted_coefficients_reproduce_polynomial() -> None:
    den = np.array([1.0, 2.5, -0.3, 4.0, 1.2])
    f = 1.7
    c = shifted_coefficients(den, f)
    for p in (-3.0, 0.0, 0.4, 2.0):
        q = p + f
        assert sum(cj * q**j for j, cj in enumerate(c)) == pytest.approx(np.polyval(den, p))


def _eq10_as_printed(a0: float, a1: float, b: float, f: float):
    """Eq. 10 exactly as the paper prints it, with ``(2f_ψ - a1ψ)``."""
    A = np.array([[-f, 0.0], [1.0, -f]])
    B = np.array([[-(f**2 + a1 * f - a0), b], [2 * f - a1, 0.0]])
    C = np.array([[0.0, f**2 / b]])
    D = np.array([[-(f**2) / b, 0.0]])
    return A, B, C, D


def _simulate(A, B, C, D, inputs: np.ndarray, dt: float) -> np.ndarray:
    ad, bd = zoh(A, B, dt)
    z = np.zeros(A.shape[0])
    out = []
    for w in inputs:
        out.append((C @ z + D @ w).item())
        z = ad @ z + bd @ w
    return np.asarray(out)


def test_eq10_literal_matches_general_realisation_when_a1_is_zero() -> None:
    rng = np.random.default_rng(7)
    inputs = rng.normal(size=(2000, 2))
    a0, a1, b, f = 0.0, 0.0, 9.81, 1.0
    printed = _simulate(*_eq10_as_printed(a0, a1, b, f), inputs, 0.01)
    real = compensator_realisation(ChannelModel("yaw", (a0, a1), (b,)), f)
    general = _simulate(real.A, real.B, real.C, real.D, inputs, 0.01)
    np.testing.assert_allclose(general, printed, rtol=1e-12, atol=1e-12)


def test_eq10_printed_sign_is_wrong_when_a1_is_not_zero() -> None:
    """At rate level (a1 = -1/τ) the printed ``2f - a1`` misses ``-F[G⁻¹ e_1 - u]``;
    the general realisation (``2f + a1``) hits it."""
    tau, f = 0.3, 2.0
    model = ChannelModel("yaw", (0.0, -1.0 / tau), (1.0 / tau,))
    A, B, C, D = _eq10_as_printed(0.0, model.a[1], model.b[0], f)
    w = 1.0
    n = 2
    printed = (C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D)[0]
    want = _expected(model, f, w)
    assert abs(printed[0] - want[0]) > 0.1 * abs(want[0])
    general = _frequency_response(compensator_realisation(model, f), w)
    np.testing.assert_allclose(general, want, rtol=1e-12)
