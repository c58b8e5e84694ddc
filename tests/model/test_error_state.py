"""Section 2's error states and DESIGN §3's feed-forward: along any trajectory of Eq. 1-2
with input u, the error obeys Eq. 3 exactly as ``e' = A e + B (u - u_ff)``."""

from __future__ import annotations

import numpy as np
import pytest

from mavdq.model import ChannelModel, angle_channel_errors, second_order_errors

T = np.linspace(0.0, 4.0, 40_001)
DT = T[1] - T[0]


def _reference(order: int) -> np.ndarray:
    """r and its first four derivatives, analytic, for r = sin(1.3 t) + 0.4 t²."""
    w = 1.3
    return np.array(
        [
            np.sin(w * T) + 0.4 * T**2,
            w * np.cos(w * T) + 0.8 * T,
            -(w**2) * np.sin(w * T) + 0.8,
            -(w**3) * np.cos(w * T),
            w**4 * np.sin(w * T),
        ][: order + 1]
    )


def _integrate(A: np.ndarray, B: np.ndarray, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
    """RK4 on x' = A x + B u(t) with u sampled on T (midpoints by interpolation).

    On a linear system one RK4 step is an affine map of (x, u_k, u_mid, u_k+1): its
    matrices are taken once from the step itself, so the loop is one product per step."""

    def rk4(x: np.ndarray, u0: float, um: float, u1: float) -> np.ndarray:
        k1 = A @ x + B * u0
        k2 = A @ (x + 0.5 * DT * k1) + B * um
        k3 = A @ (x + 0.5 * DT * k2) + B * um
        k4 = A @ (x + DT * k3) + B * u1
        out: np.ndarray = x + DT / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return out

    n = x0.size
    M = np.column_stack([rk4(col, 0.0, 0.0, 0.0) for col in np.eye(n)])
    n0, nm, n1 = (rk4(np.zeros(n), *one) for one in np.eye(3))
    um = 0.5 * (u[:-1] + u[1:])
    forcing = np.outer(u[:-1], n0) + np.outer(um, nm) + np.outer(u[1:], n1)
    xs = np.empty((T.size, n))
    xs[0] = x0
    for k in range(T.size - 1):
        xs[k + 1] = M @ xs[k] + forcing[k]
    return xs


@pytest.mark.parametrize(
    "model",
    [
        ChannelModel("x", (0.0, 0.0, 0.0, -20.0), (9.81, 20.0)),  # rate level
        ChannelModel("x", (-0.3, -0.2, -1.5, -4.0), (9.0, 7.0)),  # every term non-zero
    ],
)
def test_angle_channel_error_obeys_eq3(model: ChannelModel) -> None:
    a0, a1, a2, a3 = model.a
    b1, b2 = model.b
    # Physical states [ξ, ξ', angle, angle'] under Eq. 1.
    A = np.array([[0, 1, 0, 0], [a0, a1, b1, 0], [0, 0, 0, 1], [0, 0, a2, a3]], dtype=float)
    B = np.array([0, 0, 0, b2], dtype=float)
    u = 0.2 * np.sin(2.1 * T) + 0.05
    xs = _integrate(A, B, np.array([0.1, -0.2, 0.05, 0.0]), u)
    ref = _reference(4)
    errors, ffs = zip(
        *(angle_channel_errors(model, *xs[k], ref[:, k]) for k in range(T.size)), strict=True
    )
    e = np.asarray(errors)
    ff = np.asarray(ffs)
    de = np.gradient(e, DT, axis=0)
    predicted = e @ model.A().T + np.outer(u - ff, model.B()[:, 0])
    np.testing.assert_allclose(de[5:-5], predicted[5:-5], atol=1e-5)
    # And without the feed-forward Eq. 3 would be off by B·u_ff: the test can fail.
    assert np.abs(ff).max() > 0.1


@pytest.mark.parametrize(
    "model",
    [ChannelModel("yaw", (0.0, -1.0 / 0.3), (1.0 / 0.3,)), ChannelModel("z", (-0.5, 0.3), (4.0,))],
)
def test_second_order_error_obeys_eq3(model: ChannelModel) -> None:
    a0, a1 = model.a
    A = np.array([[0, 1], [a0, a1]], dtype=float)
    B = np.array([0, model.b[0]], dtype=float)
    u = 0.3 * np.cos(1.7 * T)
    xs = _integrate(A, B, np.array([0.2, 0.0]), u)
    ref = _reference(2)
    errors, ffs = zip(
        *(second_order_errors(model, *xs[k], ref[:, k]) for k in range(T.size)), strict=True
    )
    e, ff = np.asarray(errors), np.asarray(ffs)
    de = np.gradient(e, DT, axis=0)
    predicted = e @ model.A().T + np.outer(u - ff, model.B()[:, 0])
    np.testing.assert_allclose(de[5:-5], predicted[5:-5], atol=1e-5)


def test_e_x3_definition() -> None:
    """``e_x3 = θ_ch + (a0x r + a1x r' - r'')/b1x`` term by term."""
    model = ChannelModel("x", (0.5, -0.25, 0.0, 0.0), (2.0, 1.0))
    (e1, e2, e3, e4), _ = angle_channel_errors(model, 3.0, 1.0, 0.1, 0.2, (1.0, 2.0, 4.0, 8.0, 0.0))
    assert (e1, e2) == (2.0, -1.0)
    assert e3 == pytest.approx(0.1 + (0.5 * 1.0 - 0.25 * 2.0 - 4.0) / 2.0)
    assert e4 == pytest.approx(0.2 + (0.5 * 2.0 - 0.25 * 4.0 - 8.0) / 2.0)
