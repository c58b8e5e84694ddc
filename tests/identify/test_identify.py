"""``mavdq identify``: the fits on synthetic data from known models, then on a flight of
the built-in mock, and every bad input as one line."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from synthetic_channels import (
    DT,
    excitation,
    height_response,
    rate_response,
    translation_response,
)

from mavdq.cli import main
from mavdq.config import load_controller_config
from mavdq.identify.data import identify_flight, load_flight
from mavdq.identify.fit import fit_height, fit_rate_channel, fit_translation
from mavdq.service.recorder import COLUMNS

# the steps flight is flown once, on one worker
pytestmark = pytest.mark.xdist_group("identify-steps")


N = 3000  # 30 s at 100 Hz


@pytest.mark.parametrize(
    ("tau", "delay_s", "seed"),
    [(0.03, 0.010, 1), (0.049, 0.038, 2), (0.07, 0.025, 3), (0.09, 0.060, 4)],
)
def test_rate_fit_recovers_tau_and_delay(tau: float, delay_s: float, seed: int) -> None:
    u = excitation(N, 0.5, seed)
    omega = rate_response(u, tau, delay_s, noise=0.01, seed=seed)
    fit = fit_rate_channel("x", u, omega, DT)
    assert fit.accepted, fit.summary()
    assert fit.param("tau").value == pytest.approx(tau, rel=0.10)
    assert abs(fit.delay_s - delay_s) <= DT
    p = fit.param("tau")
    assert p.low < p.value < p.high
    assert fit.vaf_percent > 90.0


def test_a_rate_bias_adds_the_lags_step_response_which_the_delay_grid_solves_for() -> None:
    """The delay grid solves for β instead of searching it: ``simulate_lag(u + β)`` is
    ``simulate_lag(u) + β (1 − aᵏ)`` at any delay, and at each whole-sample delay the
    projected search finds the two-parameter least-squares optimum."""
    from scipy.optimize import least_squares

    from mavdq.identify.fit import _whole_sample_fit, simulate_lag

    u = excitation(N, 0.5, 6)
    for tau, delay in ((0.04, 4.0), (0.3, 13.6), (0.012, 0.0)):
        a = np.exp(-DT / tau)
        step = 1.0 - a ** np.arange(N)
        shifted = simulate_lag(u + 0.03, tau, delay, DT, 0.2) - simulate_lag(u, tau, delay, DT, 0.2)
        assert np.max(np.abs(shifted - 0.03 * step)) < 1e-12
    omega = rate_response(u + 0.02, 0.05, 0.04, noise=0.01, seed=6)
    mask = np.ones(N, dtype=bool)
    mask[:40] = False
    for m in (2, 4, 7):
        cost, (log_tau, beta) = _whole_sample_fit(u, omega, mask, m, DT, float(omega[0]))

        def residuals(theta: np.ndarray, m: int = m) -> np.ndarray:
            sim = simulate_lag(u + theta[1], np.exp(theta[0]), float(m), DT, float(omega[0]))
            return (sim - omega)[mask]

        direct = least_squares(residuals, np.array([np.log(0.1), 0.0]), method="lm")
        assert cost == pytest.approx(direct.cost, rel=1e-6)
        assert log_tau == pytest.approx(direct.x[0], abs=1e-4)
        assert beta == pytest.approx(direct.x[1], abs=1e-5)


def test_yaw_acceleration_limit_is_named_and_first_order_is_not() -> None:
    u = excitation(N, 1.0, 5)
    limited = rate_response(u, 0.15, 0.05, noise=0.005, seed=5, accel_limit=2.6)
    fit = fit_rate_channel("yaw", u, limited, DT, detect_limit=True)
    assert fit.accepted and any("acceleration-limited" in n for n in fit.notes), fit.summary()
    plain = rate_response(excitation(N, 0.5, 6), 0.3, 0.14, noise=0.005, seed=6)
    fit = fit_rate_channel("yaw", excitation(N, 0.5, 6), plain, DT, detect_limit=True)
    assert fit.accepted and not fit.notes, fit.summary()
    assert fit.param("tau").value == pytest.approx(0.3, rel=0.10)


@pytest.mark.parametrize(
    ("hover", "delay_s", "seed"), [(0.35, 0.03, 1), (0.574, 0.04, 2), (0.65, 0.02, 3)]
)
def test_height_fit_recovers_b_z_and_hover_thrust(hover: float, delay_s: float, seed: int) -> None:
    b_z = 9.80665 / hover
    thrust = hover + excitation(N, 0.05, seed)
    climb = height_response(thrust, b_z, hover, delay_s, noise=0.01, seed=seed)
    fit = fit_height(thrust, climb, DT)
    assert fit.accepted, fit.summary()
    assert fit.param("b_z").value == pytest.approx(b_z, rel=0.10)
    assert fit.param("hover_thrust").value == pytest.approx(hover, rel=0.03)
    assert abs(fit.delay_s - delay_s) <= DT


def test_an_ardupilot_flight_is_fitted_on_the_thrust_as_sent() -> None:
    """ArduPilot's angle boost divides the thrust by cos φ cos θ itself: on a tilted
    vehicle the vertical thrust is the command, and multiplying by the cosines again would
    read a 20° bank as a hover thrust 6 % too low."""
    from mavdq.identify.data import FlightSeries

    hover, b_z = 0.574, 9.80665 / 0.574
    thrust = hover + excitation(N, 0.05, 7)
    climb = height_response(thrust, b_z, hover, 0.04, noise=0.01, seed=7)
    roll = np.full(N, np.radians(20.0))
    signals = {c: np.zeros(N) for c in ("t", "pitch", "yaw", "p", "q", "r", "z", "vx", "vy")}
    signals.update(t=np.arange(N) * DT, roll=roll, vz=-climb, sp_thrust=thrust)
    signals.update(sp_p=np.zeros(N), sp_q=np.zeros(N), sp_r=np.zeros(N))
    valid = np.ones(N, dtype=bool)
    boosted = FlightSeries(signals, valid, DT, "synthetic", thrust_boosted=True)
    plain = FlightSeries(signals, valid, DT, "synthetic", thrust_boosted=False)
    fit = identify_flight(boosted, ("z",))["z"]
    assert fit.param("hover_thrust").value == pytest.approx(hover, rel=0.01), fit.summary()
    assert any("ArduPilot boosts the thrust" in n for n in fit.notes)
    wrong = identify_flight(plain, ("z",))["z"].param("hover_thrust").value
    assert wrong == pytest.approx(hover * np.cos(np.radians(20.0)), rel=0.01)


def test_translation_fit_recovers_b1() -> None:
    angle = 0.05 * np.convolve(excitation(N, 1.0, 7), np.ones(30) / 30, mode="same")
    speed = translation_response(angle, 9.81, 0.125, noise=0.01, seed=7)
    fit = fit_translation("x", angle, speed, DT)
    assert fit.accepted, fit.summary()
    assert fit.param("b1").value == pytest.approx(9.81, rel=0.10)


def test_refuses_an_input_that_never_moved_and_a_poor_fit() -> None:
    still = fit_rate_channel("x", np.zeros(N), np.random.default_rng(0).normal(0, 0.01, N), DT)
    assert not still.accepted and "never moved" in (still.refusal or "")
    rng = np.random.default_rng(1)
    noise = fit_rate_channel("x", rng.normal(0, 0.2, N), rng.normal(0, 0.2, N), DT)
    assert not noise.accepted and "VAF" in (noise.refusal or "")
    short = fit_height(np.full(50, 0.5), np.zeros(50), DT)
    assert not short.accepted and "samples" in (short.refusal or "")


# --- on the built-in mock -----------------------------------------------------------------

REPO = Path(__file__).resolve().parents[2]
X650 = REPO / "configs" / "x650.yaml"
# configs/mock-x650.yaml: tau 0.049 s behind 37.5-39.4 ms (+2 ms telemetry), the step figure
# with a free gain; in the design's unity-gain form the same rate loop is tau 0.041 s behind
# 44 ms (test_identify_flight.py): both add up to the same total lag.
MOCK_TAU_S = 0.049
MOCK_DELAY_S = 0.0395
MOCK_HOVER = 0.574  # configs/mock-x650.yaml: true hover thrust


def _steps_mission(path: Path) -> Path:
    """Raw steps in x, y, yaw and height, three times over, so the held-out last 30 %
    sees each channel move too."""
    h = 1.0
    sequence = [
        (0.5, 0.0, h, 0.0),
        (0.0, 0.0, h, 0.0),
        (0.0, 0.5, h, 0.0),
        (0.0, 0.0, h, 0.0),
        (0.0, 0.0, h, 30.0),
        (0.0, 0.0, h, 0.0),
        (0.0, 0.0, h + 0.3, 0.0),
        (0.0, 0.0, h, 0.0),
    ]
    phases = [
        {
            "name": f"step{rep}{i}",
            "kind": "step",
            "to": {"north": n, "east": e, "height": z},
            "yaw_deg": yaw,
            "shape": "raw",
            "duration_s": 2.5,
            "settle_s": 2.0,
        }
        for rep in range(3)
        for i, (n, e, z, yaw) in enumerate(sequence)
    ]
    mission = {
        "name": "identify_steps",
        "description": "raw steps in x, y, yaw and height",
        "config": str(X650),
        "takeoff": {"height_m": h, "duration_s": 2.0, "settle_s": 1.0},
        "phases": phases,
        "criteria": {"steady_max_abs": {"x": 1.0, "y": 1.0, "z": 1.0, "yaw_deg": 40.0}},
    }
    path.write_text(yaml.safe_dump(mission, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from lockstep_harness import _Quiet
    from mavdq.mission import load_mission
    from mavdq.service.flight import FlightPlan
    from mavdq.service.runner import LinkChoice, fly

    root = tmp_path_factory.mktemp("identify")
    mission = _steps_mission(root / "steps.yaml")
    plan = FlightPlan(
        mission=load_mission(mission),
        mission_path=str(mission),
        config=load_controller_config(X650),
        config_path=str(X650),
        log_dir=root / "flight",
        arm_allowed=True,
        builtin_mock=True,
    )
    outcome = fly(plan, LinkChoice(url=None), _Quiet())
    assert outcome.report["passed"], outcome.report
    return root / "flight"


@pytest.fixture(scope="module")
def identified(flown: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("identified") / "myquad.yaml"
    assert main(["identify", "--log", str(flown), "--out", str(out)]) == 0
    return out


def _model(path: Path) -> dict[str, dict[str, float]]:
    channels = yaml.safe_load(path.read_text())["channels"]
    return {ch: channels[ch]["model"] for ch in ("x", "y", "yaw", "z")}


def test_mock_flight_gives_a_valid_config_with_the_true_hover_thrust(identified: Path) -> None:
    config = load_controller_config(identified)  # loads, A_iH Hurwitz
    assert config.channels.z.model.hover_thrust == pytest.approx(MOCK_HOVER, rel=0.03)
    base = load_controller_config(X650)
    assert config.channels.x.K == base.channels.x.K  # the gains are the input's
    assert "# Identified by `mavdq identify` from" in identified.read_text()
    assert main(["analyze", str(identified)]) == 0


def test_mock_rate_loop_total_lag_matches_its_measured_figure(flown: Path) -> None:
    """τ + d, the rate loop's equivalent lag, is what closed-loop flight data pin down."""
    fits = identify_flight(load_flight(flown))
    for ch in ("x", "y"):
        fit = fits[ch]
        assert fit.accepted, fit.summary()
        total = fit.param("tau").value + fit.delay_s
        assert total == pytest.approx(MOCK_TAU_S + MOCK_DELAY_S, rel=0.10), fit.summary()


@pytest.mark.slow
def test_identify_twice_gives_the_same_config(
    flown: Path, identified: Path, tmp_path: Path
) -> None:
    again = tmp_path / "myquad.yaml"
    assert main(["identify", "--log", str(flown), "--out", str(again)]) == 0
    assert again.read_text() == identified.read_text()


def test_a_tlog_alone_gives_the_same_models(flown: Path, identified: Path, tmp_path: Path) -> None:
    only = tmp_path / "tlog-only"
    only.mkdir()
    shutil.copy(flown / "flight.tlog", only / "flight.tlog")
    out = tmp_path / "from-tlog.yaml"
    assert main(["identify", "--log", str(only), "--out", str(out)]) == 0
    from_csv, from_tlog = _model(identified), _model(out)
    for ch in ("x", "y", "yaw"):
        assert from_tlog[ch]["tau"] == pytest.approx(from_csv[ch]["tau"], rel=0.02)
    assert from_tlog["z"]["hover_thrust"] == pytest.approx(from_csv["z"]["hover_thrust"], rel=0.01)
    # the file itself, as a user may name it: the same fit
    by_file = tmp_path / "from-the-file.yaml"
    assert main(["identify", "--log", str(only / "flight.tlog"), "--out", str(by_file)]) == 0
    assert _model(by_file) == from_tlog


def _coarse_clock_copy(flown: Path, folder: Path, *, tlog: bool) -> Path:
    """``flown`` as mavdq wrote flight.csv before: t to 6 significant digits, on a machine
    up 4.8 h (over a real link t is the event loop's clock, seconds since boot)."""
    folder.mkdir()
    lines = (flown / "flight.csv").read_text().splitlines()
    rows = [lines[0]]
    for line in lines[1:]:
        t, rest = line.split(",", 1)
        rows.append(f"{float(t) + 17340.0:.6g},{rest}")
    (folder / "flight.csv").write_text("\n".join(rows) + "\n")
    if tlog:
        shutil.copy(flown / "flight.tlog", folder / "flight.tlog")
    return folder


def test_a_csv_whose_clock_cannot_tell_the_ticks_apart_is_not_fitted(
    flown: Path,
    identified: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Fitted as it stood, such a log gave tau 0.51 s and a 400 ms delay for 0.037 s and
    49 ms, and passed the VAF check. With the flight's tlog beside it, the tlog is fitted
    instead (and said so); without, it is one line."""
    both = _coarse_clock_copy(flown, tmp_path / "both", tlog=True)
    out = tmp_path / "from-both.yaml"
    assert main(["identify", "--log", str(both), "--out", str(out)]) == 0
    assert "its time stamps repeat" in caplog.text and "fitting flight.tlog instead" in caplog.text
    from_csv, fitted = _model(identified), _model(out)
    for ch in ("x", "y", "yaw"):
        assert fitted[ch]["tau"] == pytest.approx(from_csv[ch]["tau"], rel=0.02)
    alone = _coarse_clock_copy(flown, tmp_path / "alone", tlog=False)
    assert main(["identify", "--log", str(alone), "--out", str(tmp_path / "no.yaml")]) == 2
    _one_line_error(capsys, "flight.csv: its time stamps repeat")
    assert not (tmp_path / "no.yaml").exists()


# --- bad input ------------------------------------------------------------------------------


def _one_line_error(capsys: pytest.CaptureFixture[str], *words: str) -> None:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    for word in words:
        assert word in err, err


def test_a_folder_without_a_log_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["identify", "--log", str(tmp_path)]) == 2
    _one_line_error(capsys, "no flight.csv or flight.tlog")
    assert main(["identify", "--log", str(tmp_path / "nowhere")]) == 2
    _one_line_error(capsys, "no such flight folder")
    (tmp_path / "notes.txt").write_text("x")
    assert main(["identify", "--log", str(tmp_path / "notes.txt")]) == 2
    _one_line_error(capsys, "is not a flight folder, its flight.csv or a .tlog")


def test_a_truncated_tlog_is_one_line(
    flown: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = tmp_path / "cut"
    cut.mkdir()
    data = (flown / "flight.tlog").read_bytes()
    (cut / "flight.tlog").write_bytes(data[:3000])  # before lift-off
    assert main(["identify", "--log", str(cut)]) == 2
    _one_line_error(capsys, "flight.tlog")
    (cut / "flight.tlog").write_bytes(b"\x00garbage" * 7)
    assert main(["identify", "--log", str(cut)]) == 2
    _one_line_error(capsys, "flight.tlog")


def test_a_channel_that_never_moved_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A hover log whose yaw command stayed 0: yaw refused (exit 1, no config written),
    one line naming it."""
    rows = []
    rng = np.random.default_rng(3)
    for k in range(1500):
        row = dict.fromkeys(COLUMNS, "0")
        z = "0.0" if k < 10 else "-1.0"  # on the ground first, then hovering at 1 m
        row.update(t=f"{k * DT:.2f}", phase="hold", z=z, sp_thrust="0.574")
        row["q"] = f"{rng.normal(0, 0.01):.5f}"
        rows.append(",".join(row[c] for c in COLUMNS))
    (tmp_path / "flight.csv").write_text(",".join(COLUMNS) + "\n" + "\n".join(rows) + "\n")
    out = tmp_path / "never.yaml"
    assert main(["identify", "--log", str(tmp_path), "--channels", "yaw", "--out", str(out)]) == 1
    _one_line_error(capsys, "yaw", "never moved")
    assert not out.exists()


def test_a_log_whose_excitation_aborted_is_refused_as_the_live_run_refused_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """docs/identify.md: ``--log`` on an identification flight gives the live run's fit. A
    tilt limit that cuts the doublets short refuses x live; read back from its folder, the
    same flight must not be fitted as if its hover were the excitation."""
    config = tmp_path / "abort.yaml"
    text = X650.read_text().replace("limits: {tilt_deg: 10.0", "limits: {tilt_deg: 3.0")
    assert "limits: {tilt_deg: 3.0" in text
    config.write_text(text)
    live = ["identify", "--config", str(config), "--channels", "x"]
    assert main([*live, "--log-dir", str(tmp_path / "flights"), "--quiet"]) == 1
    assert "x: refused: excitation aborted (tilt" in capsys.readouterr().out
    (folder,) = (tmp_path / "flights").iterdir()
    out = tmp_path / "fitted.yaml"
    assert main([*live, "--log", str(folder), "--out", str(out)]) == 1
    assert "x: refused: excitation aborted (tilt" in capsys.readouterr().out
    assert not out.exists()
    # named by its flight.csv, the same flight, the same refusal
    assert main([*live, "--log", str(folder / "flight.csv"), "--out", str(out)]) == 1
    assert "x: refused: excitation aborted (tilt" in capsys.readouterr().out
    assert not out.exists()


def test_out_that_is_a_folder_is_refused_before_the_flight(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "outdir"
    folder.mkdir()
    flights = tmp_path / "flights"
    assert main(["identify", "--log-dir", str(flights), "--out", str(folder), "--quiet"]) == 2
    assert "that is a folder; give the config file to write" in capsys.readouterr().err
    assert not flights.exists()  # nothing flown


def test_flight_options_with_log_are_refused_not_ignored(
    flown: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--log fits a flight already flown: options that only a flight reads would be
    silently ignored. --autopilot stays: it says whose thrust the log holds."""
    args = ["identify", "--log", str(flown), "--scenario", "calm", "--seed", "3", "--arm"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--log reads a flight already flown: drop --arm, --scenario, --seed" in err
    assert main(["identify", "--log", str(flown), "--autopilot", "px4"]) == 0
