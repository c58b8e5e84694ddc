"""Exact zero-order-hold discretisation (DESIGN §3), so the loop rate changes nothing but dt."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Φ, Γ)`` with ``x_{k+1} = Φ x_k + Γ u_k`` for ``x' = A x + B u``, u held over dt.

    Uses the block exponential ``expm([[A, B], [0, 0]] dt)``, exact for held inputs.
    """
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    phi_gamma = expm(block * dt)
    return phi_gamma[:n, :n], phi_gamma[:n, n:]


def foh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Φ, Γ1, Γ2)`` with ``x_{k+1} = Φ x_k + (Γ1 − Γ2) u_k + Γ2 u_{k+1}`` for ``x' = A x
    + B u``, u linear between samples (first-order hold, triangle interpolation).

    For an input that moves steadily (a position, not an error), a zero-order hold lags
    it by half a sample, which a direct feed-through of the current sample then reads as
    an acceleration of ``f²·v·dt/2``; a first-order hold has no such lag. Block
    exponential of ``[[A, B, 0], [0, 0, I/dt], [0, 0, 0]] dt``.
    """
    n, m = B.shape
    block = np.zeros((n + 2 * m, n + 2 * m))
    block[:n, :n] = A
    block[:n, n : n + m] = B
    block[n : n + m, n + m :] = np.eye(m) / dt
    e = expm(block * dt)
    return e[:n, :n], e[:n, n : n + m], e[:n, n + m :]
