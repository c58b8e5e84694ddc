"""One channel in closed loop with its own linear model (Eq. 3): disturbance rejection,
the final-value theorem without the compensator, and discrete against continuous."""

from __future__ import annotations

import numpy as np
import pytest

from mavdq.analysis import closed_loop_matrix
from mavdq.control.channel import ChannelController
from mavdq.control.compensator import compensator_realisation
from mavdq.control.discretise import zoh
from mavdq.model import CHANNELS, ChannelModel, channel_models

BIG = 1e9


def _fly_linear(
    model: ChannelModel,
    controller: ChannelController,
    delta,
    e0: np.ndarray,
    seconds: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH simulation of ``e' = A e + B (u + Δ(t))`` under the discrete controller."""
    dt = controller.dt
    phi, gamma = zoh(model.A(), model.B(), dt)
    e = e0.astype(float).copy()
    steps = round(seconds / dt)
    history = np.empty((steps + 1, model.order))
    history[0] = e
    inputs = np.empty(steps)
    for k in range(steps):
        u = controller.update(tuple(e), 0.0, -BIG, BIG)
        inputs[k] = u
        e = phi @ e + gamma[:, 0] * (u + delta(k * dt))
        history[k + 1] = e
    return history, inputs


def _all_channels(config):
    models = channel_models(config)
    for ch in CHANNELS:
        gains = getattr(config.channels, ch)
        yield ch, models[ch], gains.K, gains.f, 1.0 / config.loop_rate_hz


@pytest.mark.parametrize("config_name", ["x650", pytest.param("paper", marks=pytest.mark.slow)])
def test_compensator_drives_e1_to_zero_and_nominal_leaves_fvt_offset(config_name, request) -> None:
    config = request.getfixturevalue(config_name)
    delta = 0.05
    for ch, model, K, f, dt in _all_channels(config):
        a_h = closed_loop_matrix(model, np.asarray(K))
        slowest = np.abs(np.linalg.eigvals(a_h).real).min()
        seconds = min(30.0 / min(slowest, f), 250.0)
        e0 = np.zeros(model.order)
        robust = ChannelController(model, K, f, dt)
        hist_r, _ = _fly_linear(model, robust, lambda t: delta, e0, seconds)
        nominal = ChannelController(model, K, f, dt, compensate=False)
        hist_n, _ = _fly_linear(model, nominal, lambda t: delta, e0, seconds)
        # Final-value theorem: e_1(∞) = lim s·[(sI - A_H)⁻¹ B Δ/s]_1 = -[A_H⁻¹ B]_1 Δ.
        fvt = float(-(np.linalg.solve(a_h, model.B()))[0, 0] * delta)
        assert abs(fvt) > 1e-4, ch
        assert hist_n[-1, 0] == pytest.approx(fvt, rel=1e-3), ch
        assert abs(hist_r[-1, 0]) < 1e-3 * abs(fvt), ch


def test_saturation_feeds_applied_input_to_the_compensator(x650) -> None:
    """Anti-windup: after a saturated stretch the compensator still estimates Δ, so the
    loop recovers without the overshoot an unaware integrator would build up."""
    model = channel_models(x650)["z"]
    gains = x650.channels.z
    dt = 0.01
    phi, gamma = zoh(model.A(), model.B(), dt)
    controller = ChannelController(model, gains.K, gains.f, dt)
    e = np.array([-2.0, 0.0])  # 2 m below the reference
    limit = 0.1
    delta = -0.03
    worst_overshoot = 0.0
    saturated_ticks = 0
    for _ in range(3000):
        u = controller.update(tuple(e), 0.0, -limit, limit)
        saturated_ticks += controller.status.saturated
        e = phi @ e + gamma[:, 0] * (u + delta)
        worst_overshoot = max(worst_overshoot, e[0])
    assert saturated_ticks > 20
    assert abs(e[0]) < 1e-3
    assert worst_overshoot < 0.5


def test_reset_starts_at_steady_state(x650) -> None:
    model = channel_models(x650)["x"]
    gains = x650.channels.x
    controller = ChannelController(model, gains.K, gains.f, 0.01)
    controller.reset(e1=0.3, u=0.0)
    first = controller.status.z
    controller.update((0.3, 0.0, 0.0, 0.0), 0.0, -BIG, BIG)
    # z is at the fixed point for (e_1, u) = (0.3, 0); the tick applied -K e, so only
    # the u-driven part moves: without that input it would not move at all.
    frozen = ChannelController(model, gains.K, gains.f, 0.01)
    frozen.reset(e1=0.3, u=0.0)
    assert frozen.status.z == first
    u_R = controller.status.u_R
    assert u_R == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(
    ("model", "K"),
    [
        (ChannelModel("z", (0.0, 0.0), (17.8,)), (0.3364, 0.2803)),  # x650's height
        (ChannelModel("z", (-2.0, -1.0), (3.0,)), (4.0, 3.0)),  # with position stiffness
        (ChannelModel("x", (0.0, 0.0, -100.0, -20.0), (9.81, 25.0)), (80.0, 60.0, 20.0, 3.0)),
    ],
    ids=["x650-z", "a0", "order-4"],
)
def test_resume_starts_at_the_steady_state_that_keeps_the_learned_u_r(
    model: ChannelModel, K: tuple[float, ...]
) -> None:
    """After ticks that taught it a u_R, resume() at another e_1 starts without a transient
    and with the same u_R: the disturbance it had learned (with a0 ≠ 0 that steady state
    holds u_R = u + (a0/b)·e_1, not u)."""
    channel = ChannelController(model, K, 4.0, 0.01)
    e1 = 0.3
    channel.reset(e1=e1, u=0.0)
    error = (e1,) + (0.0,) * (model.order - 1)
    learned_u = 0.0
    for _ in range(4000):  # a constant input the channel must cancel: u_R learns it
        u = channel.command(error, 0.0, -10.0, 10.0) + 0.1
        channel.apply(u)
        learned_u = channel.status.u_R
    assert abs(learned_u) > 0.05
    channel.resume(e1=-0.2)
    assert channel.status.u_R == pytest.approx(learned_u, abs=1e-12)
    error = (-0.2,) + (0.0,) * (model.order - 1)
    channel.command(error, 0.0, -10.0, 10.0)
    assert channel.core.pending_u_robust == pytest.approx(learned_u, abs=1e-9)  # first tick u_R


def test_frozen_compensator_holds_its_state(x650) -> None:
    model = channel_models(x650)["yaw"]
    gains = x650.channels.yaw
    controller = ChannelController(model, gains.K, gains.f, 0.01)
    controller.update((0.2, 0.0), 0.0, -BIG, BIG)
    before = controller.status.z
    controller.frozen = True
    controller.update((0.5, 0.1), 0.0, -BIG, BIG)
    assert controller.status.z == before
    controller.frozen = False
    controller.update((0.5, 0.1), 0.0, -BIG, BIG)
    assert controller.status.z != before


def test_an_input_cut_after_the_channel_advances_the_compensator_on_the_cut(x650) -> None:
    """``command`` then ``apply(less)`` is ``update`` with the limit at ``less``: the
    compensator integrates what was applied, and the tick counts as saturated."""
    model = channel_models(x650)["x"]
    gains = x650.channels.x
    errors = (0.3, 0.2, 0.1, 0.05)
    cut = ChannelController(model, gains.K, gains.f, 0.01)
    limited = ChannelController(model, gains.K, gains.f, 0.01)
    free = ChannelController(model, gains.K, gains.f, 0.01)
    wanted = cut.command(errors, 0.0, -BIG, BIG)
    assert cut.status.z == (0.0,) * model.order  # nothing advanced yet
    less = 0.5 * wanted
    cut.apply(less)
    limited.update(errors, 0.0, min(less, -less), max(less, -less))
    free.update(errors, 0.0, -BIG, BIG)
    assert cut.status.u == less
    assert cut.status.z == limited.status.z != free.status.z
    assert cut.status.saturated and not free.status.saturated
    assert cut.unsaturated_robust is None


def _continuous_loop(model: ChannelModel, K, f: float, delta, e0: np.ndarray, times: np.ndarray):
    """The same loop in continuous time: plant + continuous compensator, solved tightly."""
    from scipy.integrate import solve_ivp  # 0.2 s to import: only where it is used

    real = compensator_realisation(model, f)
    k = np.asarray(K, dtype=float)
    n = model.order
    A, B = model.A(), model.B()[:, 0]

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        e, z = x[:n], x[n:]
        u = -k @ e + (real.C @ z).item() + real.D[0, 0] * e[0]
        de = A @ e + B * (u + delta(t))
        dz = real.A @ z + real.B @ np.array([e[0], u])
        return np.concatenate([de, dz])

    x0 = np.concatenate([e0, np.zeros(n)])
    sol = solve_ivp(
        rhs, (times[0], times[-1]), x0, t_eval=times, rtol=1e-10, atol=1e-12, method="LSODA"
    )
    return sol.y[:n].T


@pytest.mark.parametrize("channel", ["x", "yaw", "z"])
def test_discrete_controller_tracks_continuous(x650, channel) -> None:
    """Initial 1 m/1 rad error (a step) and a disturbance step at 4 s. Tolerance: at
    100 Hz within 5 % of the step; and the mismatch shrinks roughly with dt (1 kHz)."""
    model = channel_models(x650)[channel]
    gains = getattr(x650.channels, channel)
    e0 = np.zeros(model.order)
    e0[0] = 1.0

    def delta(t: float) -> float:
        return 0.05 if t >= 4.0 else 0.0

    errors = []
    for rate in (100.0, 1000.0):
        dt = 1.0 / rate
        controller = ChannelController(model, gains.K, gains.f, dt)
        hist, _ = _fly_linear(model, controller, delta, e0, 10.0)
        times = np.arange(hist.shape[0]) * dt
        cont = _continuous_loop(model, gains.K, gains.f, delta, e0, times)
        errors.append(np.abs(hist[:, 0] - cont[:, 0]).max())
    assert errors[0] < 0.05
    assert errors[1] < errors[0] / 4.0
