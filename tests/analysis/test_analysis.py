"""Section 4: poles, Theorem 1's γ and the discrete closed loop."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from mavdq.analysis import (
    analyse,
    analyse_channel,
    analyse_horizontal,
    closed_loop_matrix,
    discrete_closed_loop,
    disturbance_to_error_system,
    gamma_l1,
)
from mavdq.cli import main
from mavdq.control.compensator import compensator_realisation
from mavdq.model import CHANNELS, channel_models


@pytest.mark.parametrize("config_name", ["x650", pytest.param("paper", marks=pytest.mark.slow)])
def test_gamma_falls_as_f_grows(config_name, request) -> None:
    """γ of the tracking error falls for f = 1, 2, 5, 10, 20 on every channel; the full γ
    (every state of e_i) falls once f passes the fastest closed-loop pole."""
    config = request.getfixturevalue(config_name)
    models = channel_models(config)
    for ch in CHANNELS:
        K = np.asarray(getattr(config.channels, ch).K)
        tracking = [gamma_l1(models[ch], K, f).gamma_e1 for f in (1.0, 2.0, 5.0, 10.0, 20.0)]
        assert all(b < a for a, b in itertools.pairwise(tracking)), (ch, tracking)
        assert tracking[-1] < 0.5 * tracking[0], (ch, tracking)
        fastest = np.abs(np.linalg.eigvals(closed_loop_matrix(models[ch], K))).max()
        grid = [fastest * m for m in (1.0, 2.0, 4.0, 8.0)]
        full = [gamma_l1(models[ch], K, f).gamma for f in grid]
        assert all(b < a for a, b in itertools.pairwise(full)), (ch, full)


def test_gamma_matches_brute_force_integration(x650) -> None:
    """Independent check: scipy's impulse response on a uniform fine grid."""
    from scipy.signal import StateSpace, impulse  # 1 s to import: only where it is used

    model = channel_models(x650)["x"]
    K = np.asarray(x650.channels.x.K)
    result = gamma_l1(model, K, 2.0)
    A, B, C = disturbance_to_error_system(model, K, 2.0)
    # A 0.5 ms grid: the trapezoid rule's own error is below 1e-5 here (6.6e-6 measured
    # against a 0.1 ms grid), ten times inside the tolerance below.
    t = np.linspace(0.0, 60.0, 120_001)
    worst = 0.0
    for k in range(C.shape[0]):
        _, h = impulse(StateSpace(A, B, C[k : k + 1], np.zeros((1, 1))), T=t)
        worst = max(worst, float(np.trapezoid(np.abs(h), t)))
    assert result.accuracy < 1e-4
    assert result.gamma == pytest.approx(worst, rel=1e-4)


def test_full_closed_loop_poles_are_A_H_and_filter_poles(x650) -> None:
    """With an exact model the compensator adds the filter's poles (-f, n-fold) and
    leaves A_iH's alone: the separation the paper relies on."""
    for ch, model in channel_models(x650).items():
        gains = getattr(x650.channels, ch)
        K = np.asarray(gains.K)
        real = compensator_realisation(model, gains.f)
        n = model.order
        # u = -K e + C z + D_e e1 ; e' = A e + B u ; z' = Ac z + Bc [e1, u]
        u_e = -K.reshape(1, -1).copy()
        u_e[0, 0] += real.D[0, 0]
        sel = np.zeros((1, n))
        sel[0, 0] = 1.0
        big = np.block(
            [
                [model.A() + model.B() @ u_e, model.B() @ real.C],
                [real.B[:, :1] @ sel + real.B[:, 1:] @ u_e, real.A + real.B[:, 1:] @ real.C],
            ]
        )
        got = np.sort_complex(np.linalg.eigvals(big))
        want = np.sort_complex(
            np.concatenate([np.linalg.eigvals(closed_loop_matrix(model, K)), np.full(n, -gains.f)])
        )
        # Repeated poles at -f are sensitive: compare as polynomials.
        np.testing.assert_allclose(np.poly(got), np.poly(want), rtol=1e-6, atol=1e-6)


def test_discrete_spectral_radius_approaches_continuous(x650) -> None:
    model = channel_models(x650)["x"]
    gains = x650.channels.x
    K = np.asarray(gains.K)
    slowest = np.abs(np.linalg.eigvals(closed_loop_matrix(model, K)).real).min()
    slowest = min(slowest, gains.f)
    for rate in (100.0, 1000.0):
        radius = np.abs(np.linalg.eigvals(discrete_closed_loop(model, K, gains.f, 1 / rate))).max()
        assert radius == pytest.approx(np.exp(-slowest / rate), rel=1e-3)


def test_paper_height_gains_warn_but_do_not_refuse(paper) -> None:
    results = analyse(paper)
    z = results["z"]
    assert z.hurwitz
    assert min(abs(p.real) for p in z.poles) == pytest.approx(0.0556, abs=1e-3)
    assert any("slower than" in w for w in z.warnings)


def test_paper_height_at_100hz_is_unstable_in_discrete_time(paper) -> None:
    model = channel_models(paper)["z"]
    result = analyse_channel(model, np.asarray(paper.channels.z.K), 1.0, 100.0)
    assert result.hurwitz and result.discrete_spectral_radius > 1.0
    assert any("unstable at 100 Hz" in w for w in result.warnings)


def test_swapped_height_gains_are_what_design_says(paper) -> None:
    model = channel_models(paper)["z"]
    poles = np.linalg.eigvals(closed_loop_matrix(model, np.array([45.0, 2.5])))
    wn = np.sqrt(np.prod(np.abs(poles)))
    zeta = -poles.real.sum() / (2 * wn)
    assert wn == pytest.approx(21.0, abs=0.1) and zeta == pytest.approx(0.58, abs=0.01)


def test_analyze_json_schema(capsys, repo_root) -> None:
    assert main(["analyze", str(repo_root / "configs/x650.yaml"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["channels"]) == {"x", "y", "yaw", "z"}
    for ch in out["channels"].values():
        assert {"poles", "hurwitz", "gamma", "f", "settling_s", "discrete_spectral_radius"} <= set(
            ch
        )
        assert all(len(p) == 2 for p in ch["poles"])
        assert ch["hurwitz"] is True and ch["discrete_spectral_radius"] < 1.0
    assert len(out["channels"]["x"]["poles"]) == 4 and len(out["channels"]["z"]["poles"]) == 2


def test_analyze_table_prints_warnings(capsys, repo_root) -> None:
    assert main(["analyze", str(repo_root / "configs/paper-table1.yaml")]) == 0
    out = capsys.readouterr().out
    assert "warning" in out and "slower than" in out


def test_delay_margin_matches_a_delayed_simulation(x650) -> None:
    """Fly the linear loop (1 kHz controller, exact ZOH plant) with a pure input delay:
    stable a little inside the computed margin, unstable a little outside."""
    from mavdq.analysis import delay_margin
    from mavdq.control.channel import ChannelController
    from mavdq.control.discretise import zoh

    model = channel_models(x650)["z"]
    gains = x650.channels.z
    K = np.asarray(gains.K)
    margin = delay_margin(model, K, gains.f)
    assert 0.05 < margin < 1.0
    dt = 0.001
    phi, gamma = zoh(model.A(), model.B(), dt)

    def peak_after(delay: float) -> float:
        controller = ChannelController(model, gains.K, gains.f, dt)
        buffer = [0.0] * max(1, round(delay / dt))
        e = np.array([0.1, 0.0])
        peak = 0.0
        for k in range(30_000):
            buffer.append(controller.update(tuple(e), 0.0, -1e9, 1e9))
            e = phi @ e + gamma[:, 0] * buffer.pop(0)
            if k > 20_000:
                peak = max(peak, abs(e[0]))
        return peak

    assert peak_after(0.8 * margin) < 1e-3
    assert peak_after(1.25 * margin) > 0.1


def test_delay_margin_shrinks_as_f_grows(x650) -> None:
    from mavdq.analysis import delay_margin

    model = channel_models(x650)["z"]
    K = np.asarray(x650.channels.z.K)
    margins = [delay_margin(model, K, f) for f in (2.0, 4.0, 8.0)]
    assert margins[0] > margins[1] > margins[2]


def test_the_delay_margins_loop_is_the_delayed_closed_loop_and_its_pade_is_not_writable(
    x650,
) -> None:
    """The bisection builds the channel's matrices once and keeps each delay's Padé
    realisation: the same matrix as :func:`delayed_closed_loop` builds whole, and a
    caller cannot change a kept realisation under the next one."""
    from mavdq.analysis import _delayed_loop, _pade_delay, delayed_closed_loop

    for ch in CHANNELS:
        model = channel_models(x650)[ch]
        gains = getattr(x650.channels, ch)
        K = np.asarray(gains.K, dtype=float)
        real = compensator_realisation(model, gains.f)
        for delay in (0.013, 0.04, 0.5):
            whole = delayed_closed_loop(model, K, gains.f, delay)
            parts = _delayed_loop(model.A(), model.B(), real, K, delay)
            assert np.array_equal(whole, parts)
    ad, _, _, _ = _pade_delay(0.04)
    with pytest.raises(ValueError, match="read-only"):
        ad[0, 0] = 0.0


# --- extended: x and y under an acceleration-level disturbance -------------------------


def test_the_paper_leaves_k3_over_k1_b1_per_unit_of_acceleration_and_extended_none(
    x650,
) -> None:
    """DESIGN §3's steady offset e_x1 = k3·d/(k1·b1), from the closed loop itself; the
    translational compensator takes it to zero without costing any delay margin."""
    config = x650
    k1, _, k3, _ = config.channels.x.K
    b1 = config.channels.x.model.b1
    for res in analyse_horizontal(config).values():
        paper, extended = res.dc_gain
        assert paper == pytest.approx(k3 / (k1 * b1), rel=1e-9)
        assert abs(extended) < 1e-9
        assert res.step_peak[1] < 0.6 * res.step_peak[0]
        assert res.delay_margin_s[1] >= res.delay_margin_s[0] - 1e-3
        assert res.delay_margin_s[1] >= 0.16  # 4x the rate loop's 40 ms (DESIGN §7)
        # separation: the closed loop keeps the nominal poles (plus -f_o's)
        assert res.slowest_pole[1].real == pytest.approx(-1.2, abs=0.01)


def test_analyze_prints_and_writes_the_extended_comparison(capsys) -> None:
    assert main(["analyze", "x650", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["extended"]) == {"x", "y"}
    assert data["extended"]["x"]["dc_gain_m_per_m_s2"][0] > 0.5
