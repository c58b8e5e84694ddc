"""``mavdq tune``: the design reproduces docs/gain-design.md's numbers for configs/x650.yaml,
the written config loads, passes analyze and flies; LQR, a wrong model and a moved
bandwidth give the loops asked for; bad input is one line and exit 2."""

from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from lockstep_harness import fly_scenario
from mavdq.analysis import analyse, analyse_horizontal, delay_margin
from mavdq.cli import main
from mavdq.config import load_controller_config
from mavdq.config.schema import ControllerConfig
from mavdq.model import CHANNELS, channel_models
from mavdq.model.channel_model import ChannelName
from mavdq.tune import design
from mavdq.tune.write import (
    HEADER_END_REGENERATED,
    edit_lines,
    format_number,
    write_config,
)

REPO = Path(__file__).resolve().parents[2]
X650 = REPO / "configs" / "x650.yaml"
HOVER = REPO / "missions" / "hover.yaml"
COARSE = ["--f-grid", "1,2,4,6"]  # few rows: a run in about a second

RATE_RULE = 4 * 0.04  # docs/gain-design.md: 4 x the rate loop's 40 ms
TUNE_RULE = 3 * 0.04  # mavdq tune's default: 3 x the delay (40 ms where none is identified)
NOISE_BUDGET = {"x": 12.0, "y": 12.0, "yaw": 12.0, "z": 2.0}  # tune's default --noise-max
YAW_RULE = 2 * 0.14  # 2 x yaw's 140 ms


def _tune(*argv: str) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["tune", *argv])
    return code, out.getvalue()


def _poles(config: ControllerConfig, ch: ChannelName) -> np.ndarray:
    model = channel_models(config)[ch]
    return design.closed_loop_poles(model, np.asarray(getattr(config.channels, ch).K))


def _same_poles(achieved: np.ndarray, asked: list[complex], rtol: float = 1e-4) -> bool:
    return design.poles_match(achieved, np.asarray(asked), rtol)


TUNED_ONCE = pytest.mark.xdist_group("tune-defaults")
"""the tests of the module's one default tune, on one worker: it is built once, not per worker"""


@pytest.fixture(scope="module")
def tuned(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """``mavdq tune configs/x650.yaml --out`` with every default, once for the module."""
    path = tmp_path_factory.mktemp("tune") / "x650-tuned.yaml"
    code, stdout = _tune(str(X650), "--out", str(path))
    assert code == 0, stdout
    return path, stdout


# --- x650 reproduced -------------------------------------------------------------------------


@TUNED_ONCE
def test_defaults_reproduce_x650s_gains(tuned: tuple[Path, str], x650: ControllerConfig) -> None:
    """K_x, K_y, K_z within 1e-3 of x650's. K_ψ is docs/gain-design.md's own script's
    [2, 0.6] (poles -2, -1/τ_ψ): x650 has [1.998, 0.599], placed with -1/τ_ψ rounded to
    -3.33, which is 1.7e-3 off in k2."""
    config = load_controller_config(tuned[0])
    for ch in ("x", "y", "z"):
        new, old = getattr(config.channels, ch).K, getattr(x650.channels, ch).K
        assert new == pytest.approx(old, rel=1e-3), ch
    yaw = config.channels.yaw.K
    assert yaw == pytest.approx([2.0, 0.6], rel=1e-6)
    assert yaw == pytest.approx(x650.channels.yaw.K, rel=2e-3)
    assert np.sort(_poles(x650, "yaw").real) == pytest.approx([-3.33, -2.0], abs=1e-9)
    for ch, asked in {
        "x": [-1.2 + 0.9j, -1.2 - 0.9j, -5, -20],
        "yaw": [-2, -1 / 0.3],
        "z": [-2, -3],
    }.items():
        assert _same_poles(_poles(config, ch), asked), ch


@TUNED_ONCE
def test_defaults_take_the_largest_f_the_rules_allow_on_the_fine_grid(
    tuned: tuple[Path, str], x650: ControllerConfig
) -> None:
    """On the default grid (0.5..20 by 0.5) the rules give f = 6.5, 6.5, 4, 5, not x650's
    4, 4, 3, 4: docs/gain-design.md applied its rule to the f of its table only (below).
    Each chosen f keeps the delay margin (3 x 40 ms; yaw 2 x 140 ms) and the noise budget;
    the next f of the grid breaks one of them (x, y, z: the noise budget; yaw: the margin)."""
    config = load_controller_config(tuned[0])
    models = channel_models(config)
    chosen = {ch: getattr(config.channels, ch).f for ch in CHANNELS}
    assert chosen == {"x": 6.5, "y": 6.5, "yaw": 4.0, "z": 5.0}
    for ch, f in chosen.items():
        K = np.asarray(getattr(config.channels, ch).K)
        rule = YAW_RULE if ch == "yaw" else TUNE_RULE
        assert delay_margin(models[ch], K, f) >= rule, ch
        assert design.noise_gain(models[ch], K, f) <= NOISE_BUDGET[ch], ch
        next_margin = delay_margin(models[ch], K, f + 0.5)
        next_noise = design.noise_gain(models[ch], K, f + 0.5)
        assert next_margin < rule or next_noise > NOISE_BUDGET[ch], ch
        if ch == "yaw":
            assert next_margin < rule


def test_on_the_grid_of_gain_design_md_the_rule_gives_x650s_f_except_yaw(
    x650: ControllerConfig,
) -> None:
    """docs/gain-design.md tabulates f = 2, 3, 4, 8 only: there the rule picks 4 for x, y
    and z, as x650 has. For yaw it picks 4 too (301 ms >= 280 ms, as that page's own table
    says: 300 ms), where x650 has 3: a more cautious choice than its stated rule."""
    models = channel_models(x650)
    got = {}
    for ch in CHANNELS:
        K = np.asarray(getattr(x650.channels, ch).K)
        rule = YAW_RULE if ch == "yaw" else RATE_RULE
        got[ch] = design.choose_f(models[ch], K, [2.0, 3.0, 4.0, 8.0], rule).f
    assert got == {"x": 4.0, "y": 4.0, "yaw": 4.0, "z": 4.0}
    assert x650.channels.yaw.f == 3.0
    yaw_K = np.asarray(x650.channels.yaw.K)
    assert delay_margin(models["yaw"], yaw_K, 4.0) == pytest.approx(0.30, abs=0.005)


@TUNED_ONCE
def test_the_trade_off_table_marks_the_chosen_row(tuned: tuple[Path, str]) -> None:
    stdout = tuned[1]
    x_table = stdout[stdout.index("x, y: what f costs") :]
    row = next(line for line in x_table.splitlines() if "◀ chosen" in line)
    cells = [c.strip() for c in row.strip("│ ").split("│")]
    assert cells[0] == "6.5" and cells[3] == "166 ms"
    assert "noise gain" in x_table and "γ e_1" in x_table
    assert "the delay does not bind it" in stdout and "kept the config's 1.5" in stdout
    assert "cascade: gains kept" in stdout


# --- the written config ------------------------------------------------------------------------


@TUNED_ONCE
def test_the_written_config_loads_and_passes_analyze(
    tuned: tuple[Path, str], capsys: pytest.CaptureFixture[str]
) -> None:
    config = load_controller_config(tuned[0])
    for ch, res in analyse(config).items():
        assert res.hurwitz, ch
        assert res.delay_margin_s >= (YAW_RULE if ch == "yaw" else RATE_RULE), ch
    for ch, res in analyse_horizontal(config).items():
        assert min(res.delay_margin_s) >= RATE_RULE, ch
    assert main(["analyze", str(tuned[0])]) == 0
    assert "NO" not in capsys.readouterr().out


@TUNED_ONCE
def test_only_the_gain_lines_change_and_every_comment_stays(tuned: tuple[Path, str]) -> None:
    text = tuned[0].read_text()
    header, _, body = text.partition("# X650-class quadrotor")
    assert header.startswith("# Tuned by `mavdq tune") and "f 6.5" in header
    old = X650.read_text().splitlines()
    new = ("# X650-class quadrotor" + body).splitlines()
    assert len(old) == len(new)
    changed = [(a, b) for a, b in zip(old, new, strict=True) if a != b]
    assert changed and all(a.strip().split(":")[0] in ("K", "f", "name") for a, _ in changed)
    # named after its file, as identify names its config: a report says which one flew
    assert ("name: x650", "name: x650-tuned") in changed
    original = yaml.safe_load(X650.read_text())
    written = yaml.safe_load(text)
    assert written.pop("name") == "x650-tuned" and original.pop("name") == "x650"
    for ch in CHANNELS:
        for key in ("K", "f"):
            written["channels"][ch].pop(key)
            original["channels"][ch].pop(key)
    assert written == original  # extended.f_o kept at 1.5, cascade at PX4's defaults


@TUNED_ONCE
def test_the_tuned_config_flies_the_hover_on_the_mock(
    tuned: tuple[Path, str], tmp_path: Path
) -> None:
    report = fly_scenario(HOVER, "default", tmp_path, config=load_controller_config(tuned[0]))
    assert report["passed"], report
    assert report["failsafes"] == []


# --- other designs -------------------------------------------------------------------------------


def test_lqr_gives_a_hurwitz_design(x650: ControllerConfig, tmp_path: Path) -> None:
    for ch, model in channel_models(x650).items():
        K = design.lqr(model, design.DEFAULT_Q[ch], design.DEFAULT_R[ch])
        assert np.all(design.closed_loop_poles(model, K).real < 0.0), ch
    out = tmp_path / "lqr.yaml"
    code, stdout = _tune("x650", "--method", "lqr", "--q", "z=2:0", *COARSE, "--out", str(out))
    assert code == 0, stdout
    config = load_controller_config(out)
    z = channel_models(config)["z"]
    gains = config.channels.z.K
    assert gains == pytest.approx(design.lqr(z, (2.0, 0.0), 4.0), rel=1e-5)
    for ch in CHANNELS:
        assert np.all(_poles(config, ch).real < 0.0), ch
    assert "(LQR)" in stdout


def test_a_wrong_model_gets_other_gains_with_the_poles_where_asked(
    tmp_path: Path, x650: ControllerConfig
) -> None:
    """τ doubled (0.1 s; yaw 0.6 s): the kept rate-loop pole moves to -1/τ, the rest stays
    where the defaults put it, so K differs from x650's."""
    wrong = tmp_path / "slow-rate-loop.yaml"
    text = X650.read_text().replace("tau: 0.05}", "tau: 0.1}").replace("tau: 0.3}", "tau: 0.6}")
    wrong.write_text(text)
    out = tmp_path / "tuned.yaml"
    code, stdout = _tune(str(wrong), *COARSE, "--out", str(out))
    assert code == 0, stdout
    config = load_controller_config(out)
    assert config.channels.x.model.tau == 0.1
    for ch, asked in {
        "x": [-1.2 + 0.9j, -1.2 - 0.9j, -5, -10],
        "y": [-1.2 + 0.9j, -1.2 - 0.9j, -5, -10],
        "yaw": [-2, -1 / 0.6],
        "z": [-2, -3],
    }.items():
        assert _same_poles(_poles(config, ch), asked), ch
    for ch in ("x", "yaw"):
        new, old = getattr(config.channels, ch).K, getattr(x650.channels, ch).K
        assert not np.allclose(new, old, rtol=1e-2), ch
    # x650's own gains on the slow model put the poles elsewhere
    slow = load_controller_config(wrong)
    assert not _same_poles(_poles(slow, "x"), [-1.2 + 0.9j, -1.2 - 0.9j, -5, -10], 1e-2)


def test_a_bandwidth_moves_that_channels_poles_only(tmp_path: Path) -> None:
    """x at ω_n 3 rad/s, ζ 0.8: its pair moves to -2.4 ± 1.8j. It costs margin (about
    125 ms), so the rule is relaxed to 3 x 40 ms here."""
    out = tmp_path / "fast-x.yaml"
    code, stdout = _tune("x650", "--bandwidth", "x=3", "--delay-multiple", "3", *COARSE,
                         "--out", str(out))  # fmt: skip
    assert code == 0, stdout
    config = load_controller_config(out)
    assert _same_poles(_poles(config, "x"), [-2.4 + 1.8j, -2.4 - 1.8j, -5, -20])
    assert _same_poles(_poles(config, "y"), [-1.2 + 0.9j, -1.2 - 0.9j, -5, -20])
    assert delay_margin(channel_models(config)["x"], np.asarray(config.channels.x.K), 1.0) < 0.13


def test_pole_placement_shapes(x650: ControllerConfig) -> None:
    models = channel_models(x650)
    assert design.target_poles(models["z"], math.sqrt(6.0), None) == pytest.approx([-2, -3])
    # ζ = 1 is a double pole: Ackermann places it
    K = design.place(models["z"], design.target_poles(models["z"], 2.0, 1.0))
    assert design.closed_loop_poles(models["z"], K) == pytest.approx([-2, -2], abs=1e-6)
    with pytest.raises(design.DesignError, match="no damping to set"):
        design.target_poles(models["yaw"], 2.0, 0.7)
    assert design.has_pair(models["x"]) and not design.has_pair(models["yaw"])


# --- noise gain, f_o, cascade -----------------------------------------------------------------


def test_the_noise_gain_is_the_closed_loops_peak_from_e1_noise_to_u(
    x650: ControllerConfig,
) -> None:
    """Read off analysis.horizontal_loop without f_o it is the channel's own loop; at high
    frequency it tends to the feed-through k1 + fⁿ/b; it grows with f."""
    model = channel_models(x650)["x"]
    K = np.asarray(x650.channels.x.K)
    for f in (1.0, 4.0, 8.0):
        own = design.noise_gain(model, K, f)
        via_loop = design.peak_gain(*design._horizontal_noise_system(model, K, f, None))
        assert own == pytest.approx(via_loop, rel=1e-6)
        assert own >= K[0] + f**4 / model.input_gain - 1e-9
    gains = [design.noise_gain(model, K, f) for f in (2.0, 4.0, 6.0, 8.0)]
    assert gains == sorted(gains)
    assert design.noise_gain(model, K, 4.0, 1.5) > design.noise_gain(model, K, 4.0)


def _dense_peak(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float, omegas: np.ndarray) -> float:
    """``max |C (jωI - A)⁻¹ B + D|`` over ``omegas``, by brute force (2×2 ``A``)."""
    (a, b), (c, d) = A
    s = 1j * omegas
    det = (s - a) * (s - d) - b * c
    x0 = ((s - d) * B[0, 0] + b * B[1, 0]) / det
    x1 = (c * B[0, 0] + (s - a) * B[1, 0]) / det
    return float(np.abs(C[0, 0] * x0 + C[0, 1] * x1 + D).max())


@pytest.mark.parametrize("zeta", [0.005, 0.05, 0.3])
def test_the_peak_gain_finds_a_sharp_resonance_and_a_repeated_pole(zeta: float) -> None:
    """``ω_n² / (s² + 2ζω_n s + ω_n²)`` peaks at ``1 / (2ζ√(1-ζ²))``, however narrow its
    peak (ζ = 0.005: 1 % wide, a sample or two of the grid); the peak is found in series
    with a triple pole at -f (a defective matrix, as the compensator's filter makes one),
    with a feed-through added, and 1e70 times faster."""
    wn = 7.0
    A = np.array([[0.0, 1.0], [-(wn**2), -2.0 * zeta * wn]])
    B = np.array([[0.0], [wn**2]])
    C = np.array([[1.0, 0.0]])
    peak = 1.0 / (2.0 * zeta * math.sqrt(1.0 - zeta**2))
    assert design.peak_gain(A, B, C, 0.0) == pytest.approx(peak, rel=1e-6)
    f = 300.0  # far above wn: the filter barely touches the resonance
    filt = np.array([[-f, f, 0.0], [0.0, -f, f], [0.0, 0.0, -f]])
    series = np.block([[A, np.zeros((2, 3))], [np.array([[0.0, 0.0], [0.0, 0.0], [f, 0.0]]), filt]])
    out = np.array([[0.0, 0.0, 1.0, 0.0, 0.0]])
    cascade = design.peak_gain(series, np.vstack([B, np.zeros((3, 1))]), out, 0.0)
    assert cascade == pytest.approx(peak, rel=1e-3)
    brute = _dense_peak(A, B, C, 2.0 * peak, np.geomspace(0.1, 100.0, 400_000))
    assert design.peak_gain(A, B, C, 2.0 * peak) == pytest.approx(brute, rel=1e-6)
    assert design.peak_gain(-A, B, C, 0.0) == math.inf  # poles in the right half-plane
    # The same cascade 1e70 times faster has the same peak, though its characteristic
    # polynomial's coefficients (up to 1e350) overflow: the exact grid takes over.
    fast = 1e70
    scaled = design.peak_gain(series * fast, np.vstack([B, np.zeros((3, 1))]) * fast, out, 0.0)
    assert scaled == pytest.approx(cascade, rel=1e-6)


def test_a_noise_budget_caps_f_below_the_delay_rules_choice(x650: ControllerConfig) -> None:
    model = channel_models(x650)["x"]
    K = np.asarray(x650.channels.x.K)
    grid = design.DEFAULT_F_GRID
    free = design.choose_f(model, K, grid, RATE_RULE)
    capped = design.choose_f(model, K, grid, RATE_RULE, noise_max=5.0)
    assert free.f == 6.5 and capped.f is not None and capped.f < free.f
    assert design.noise_gain(model, K, capped.f) <= 5.0
    assert design.noise_gain(model, K, capped.f + 0.5) > 5.0


def test_f_o_the_delay_does_not_bind_a_noise_budget_picks_it(x650: ControllerConfig) -> None:
    model = channel_models(x650)["x"]
    loops = [design.HorizontalDesign(model, np.asarray(x650.channels.x.K), 4.0)]
    grid = [0.5, 1.0, 1.5, 2.0, 3.0]
    kept = design.choose_f_o(loops, grid, RATE_RULE, current=1.5)
    assert (kept.f_o, kept.reason, kept.delay_binds) == (1.5, "kept", False)
    noise = {r.f_o: r.noise_gain for r in kept.rows}
    budget = (noise[1.0] + noise[1.5]) / 2
    chosen = design.choose_f_o(loops, grid, RATE_RULE, current=1.5, noise_max=budget)
    assert (chosen.f_o, chosen.reason) == (1.0, "noise budget")


def test_cascade_bandwidth_scales_every_pole_of_its_linearised_loop(
    x650: ControllerConfig, tmp_path: Path
) -> None:
    assert x650.input == "rate" and x650.cascade is not None
    gains = x650.cascade.model_dump()
    new, axes = design.scale_cascade(gains, {"xy": 2.0})
    (xy,) = axes
    alpha = 2.0 / xy.omega_before
    assert np.sort_complex(np.array(xy.poles_after)) == pytest.approx(
        np.sort_complex(alpha * np.array(xy.poles_before))
    )
    assert new["xy_vel_d_acc"] == gains["xy_vel_d_acc"] and new["z_p"] == gains["z_p"]
    out = tmp_path / "cascade.yaml"
    code, stdout = _tune("x650", "--cascade-bandwidth", "xy=2", *COARSE, "--out", str(out),
                         "--name", "x650-brisk")  # fmt: skip
    assert code == 0, stdout
    written = load_controller_config(out)
    assert written.name == "x650-brisk"
    assert written.input == "rate" and written.cascade is not None
    assert written.cascade.xy_p == pytest.approx(new["xy_p"], rel=1e-5)
    assert written.cascade.roll_p == x650.cascade.roll_p


# --- the writer -------------------------------------------------------------------------------


def test_the_line_editor_keeps_comments_and_flow_mappings() -> None:
    text = "a:\n  b: {c: 1}   # keep\n  K: [1, 2]    # gains\n  f: 4.0\nf: 9.0\n"
    edited, found = edit_lines(text, {("a", "K"): [3.0, 4.5], ("a", "f"): 6.5})
    assert found == {("a", "K"), ("a", "f")}
    assert edited == "a:\n  b: {c: 1}   # keep\n  K: [3.0, 4.5]    # gains\n  f: 6.5\nf: 9.0\n"
    assert format_number(1e-5) == "1.0e-05" and yaml.safe_load(format_number(1e-5)) == 1e-5


def test_a_config_without_its_gains_on_lines_is_regenerated_whole(tmp_path: Path) -> None:
    """A variant that `extends:` another states no K of its own: the resolved config is
    written, with the gains, and loads."""
    source = REPO / "configs" / "paper-table1-kz-redesigned.yaml"
    out = tmp_path / "variant.yaml"
    values = {("channels", "x", "K"): [1.0, 2.0, 3.0, 1.5], ("channels", "x", "f"): 2.0}
    written = write_config(source, out, values, ["a header"])
    assert written.how == "regenerated"
    config = load_controller_config(out)
    assert config.channels.x.K == [1.0, 2.0, 3.0, 1.5] and config.channels.x.f == 2.0
    assert config.channels.z.K == [1.631, 0.8155]  # the variant's own, kept
    assert out.read_text().startswith("# a header\n# Regenerated from the resolved config")
    # and no claim that the input's comments were kept
    assert f"{HEADER_END_REGENERATED}\nname: paper-table1-kz-redesigned\n" in out.read_text()
    assert "comments included" not in out.read_text()


def test_an_extends_path_follows_the_written_file(tmp_path: Path) -> None:
    source = REPO / "configs" / "paper-table1-kz-redesigned.yaml"
    out = tmp_path / "z-only.yaml"
    written = write_config(source, out, {("channels", "z", "K"): [1.5, 0.8]}, ["K_z only"])
    assert written.how == "edited"
    text = out.read_text()
    assert "# Why: as printed" in text and "extends: ../" in text
    again = tmp_path / "again.yaml"  # tuned twice: one header, the newer
    write_config(out, again, {("channels", "z", "K"): [1.6, 0.8]}, ["second"])
    assert again.read_text() == text.replace("K_z only", "second").replace("1.5, 0.8", "1.6, 0.8")
    config = load_controller_config(out)
    assert config.channels.z.K == [1.5, 0.8] and config.channels.x.K == [1.0, 3.0, 6.0, 2.0]


# --- bad input -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["x650", "--bandwidth", "w=2"], ("--bandwidth 'w=2': unknown channel 'w'",)),
        (["x650", "--bandwidth", "x=fast"], ("--bandwidth x: 'fast' is not a number",)),
        (["x650", "--damping", "-0.5"], ("--damping: '-0.5': expected a number > 0",)),
        (["x650", "--damping", "yaw=0.7"], ("channel yaw: no damping to set",)),
        (["absent.yaml"], ("absent.yaml: no such file",)),
        (["configs/absent.yaml"], ("configs/absent.yaml: no such file",)),
        (["x650", "--method", "lqr", "--q", "x=1:0"], ("2 weights in q, expected 4",)),
        (["x650", "--q", "x=1:0:0:0"], ("give them with --method lqr",)),
        (["x650", "--f-grid", "1:2"], ("expected LO:HI:STEP",)),
        (["x650", "--bandwidth", "x=20"], ("channel x: no f in", "lower the channel's bandwidth")),
        (["x650", "--cascade-bandwidth", "yaw=1"], ("unknown channel 'yaw'",)),
        (["paper-table1", "--cascade-bandwidth", "1"], ("no cascade: section",)),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else None,
)
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], words: tuple[str, ...], capsys: pytest.CaptureFixture[str],
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)  # no configs/ here: bare names are the shipped ones
    code = main(["tune", *COARSE, *argv])  # the case's own --f-grid comes last and wins
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("mavdq: error: ") and err.count("\n") == 1, err
    for word in words:
        assert word in err, err


def test_tune_never_overwrites_its_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "mine.yaml"
    config.write_text(X650.read_text())
    assert main(["tune", str(config), "--out", str(config)]) == 2
    assert "tune never overwrites its input" in capsys.readouterr().err
    assert config.read_text() == X650.read_text()


# --- identified delays ---------------------------------------------------------------------


def _slow_config(tmp_path: Path) -> Path:
    """x650 with a slow, late rate loop, as `mavdq identify` writes it (model.delay_s)."""
    text = X650.read_text()
    for old in ("tau: 0.05}",):
        assert text.count(old) == 2
        text = text.replace(old, "tau: 0.08, delay_s: 0.065}")
    path = tmp_path / "slow.yaml"
    path.write_text(text)
    return path


def test_the_identified_delay_is_the_one_the_rule_multiplies(tmp_path: Path) -> None:
    slow = _slow_config(tmp_path)
    code, stdout = _tune(str(slow), "--out", str(tmp_path / "out.yaml"))
    assert code == 0, stdout
    assert "margin ≥ 3 × 65 ms" in stdout  # x and y: their model.delay_s, not 40 ms
    assert "margin ≥ 3 × 40 ms" in stdout  # z: none identified, DESIGN §7's figure
    # At the default bandwidth (1.5 rad/s) no f keeps 195 ms: lowered, and said so.
    assert "x: bandwidth lowered from the default 1.5 to 1.35 rad/s" in stdout
    config = load_controller_config(tmp_path / "out.yaml")
    models = channel_models(config)
    K = np.asarray(config.channels.x.K)
    assert delay_margin(models["x"], K, config.channels.x.f) >= 3 * 0.065
    assert "x: bandwidth 1.35 rad/s (the default 1.5 lowered" in (tmp_path / "out.yaml").read_text()


def test_a_bandwidth_the_user_asked_for_is_never_lowered(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    slow = _slow_config(tmp_path)
    assert (
        main(["tune", str(slow), "--bandwidth", "xy=1.5", "--out", str(tmp_path / "o.yaml")]) == 2
    )
    err = capsys.readouterr().err
    assert "channel x: no f in 0.5..20 rad/s keeps a delay margin of 3 x 65 ms = 195 ms" in err
    assert not (tmp_path / "o.yaml").exists()
    code, _ = _tune(str(slow), "--delay", "0.04", "--out", str(tmp_path / "o.yaml"))
    assert code == 0  # --delay wins over the identified one: 3 x 40 ms is met at 1.5 rad/s


def test_y_keeps_its_own_delay_rule_when_only_its_delay_differs_from_x(tmp_path: Path) -> None:
    """x and y alike but for model.delay_s: y is not handed x's f (whose margin would
    fall short of y's longer rule while its header claimed it kept it)."""
    data = yaml.safe_load(X650.read_text())
    del data["extended"]  # its f_o rule would bind first (the horizontal loop has y's delay)
    data["channels"]["x"]["model"]["delay_s"] = 0.02
    data["channels"]["y"]["model"]["delay_s"] = 0.06
    path = tmp_path / "late-y.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    code, stdout = _tune(str(path), "--out", str(tmp_path / "out.yaml"))
    assert code == 0, stdout
    config = load_controller_config(tmp_path / "out.yaml")
    models = channel_models(config)
    assert (config.channels.x.model.delay_s, config.channels.y.model.delay_s) == (0.02, 0.06)
    for ch, delay in (("x", 0.02), ("y", 0.06)):
        gains = getattr(config.channels, ch)
        assert delay_margin(models[ch], np.asarray(gains.K), gains.f) >= 3 * delay, ch
    assert config.channels.y.f < config.channels.x.f


def test_out_that_is_a_folder_is_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "outdir"
    folder.mkdir()
    assert main(["tune", "x650", "--out", str(folder)]) == 2
    assert "that is a folder; give the config file to write" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [folder] and not any(folder.iterdir())


def test_a_users_config_that_extends_a_shipped_one_is_tuned_into_another_folder(
    tmp_path: Path,
) -> None:
    """``extends: x650.yaml`` names the shipped config (nothing of that name beside it):
    edited in place, the tuned copy keeps that name, which resolves from its own folder
    too; tuned, it is named after its file and its header says every option the design
    used, delays included."""
    mine = tmp_path / "mine.yaml"
    mine.write_text("extends: x650.yaml\nname: mine\nchannels:\n  z:\n    K: [0.3, 0.2]\n")
    (tmp_path / "elsewhere").mkdir()
    edited = tmp_path / "elsewhere" / "z-only.yaml"
    written = write_config(mine, edited, {("channels", "z", "K"): [0.33, 0.28]}, ["K_z"])
    assert written.how == "edited"
    assert yaml.safe_load(edited.read_text())["extends"] == "x650.yaml"
    assert load_controller_config(edited).channels.z.K == [0.33, 0.28]
    (tmp_path / "x650.yaml").mkdir()  # a folder of that name beside it is no config file
    write_config(mine, edited, {("channels", "z", "K"): [0.33, 0.28]}, ["K_z"])
    assert yaml.safe_load(edited.read_text())["extends"] == "x650.yaml"
    assert load_controller_config(edited).channels.z.K == [0.33, 0.28]
    (tmp_path / "x650.yaml").rmdir()
    out = tmp_path / "elsewhere" / "mine-tuned.yaml"
    code, stdout = _tune(str(mine), *COARSE, "--delay", "0.05", "--out", str(out))
    assert code == 0, stdout
    assert load_controller_config(out).name == "mine-tuned"
    header = out.read_text().split("\n# The values above")[0]
    assert "--delay 0.05 --delay-multiple 3 --yaw-delay-multiple 2" in header, header
