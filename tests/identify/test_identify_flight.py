"""``mavdq identify``'s own flight, in lockstep on plant variants of the mock with known
figures (plant_variants.py): the excitation, what the fit recovers, and identify → tune →
fly on the same variant, from the shipped config and from a deliberately wrong one."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from plant_variants import MOCK, REPO, VARIANTS, X650, RateFigures, Variant, open_loop_rate_figures

from lockstep_harness import fly_scenario, mock_link
from mavdq.cli import main
from mavdq.cli.identify import identification_flight
from mavdq.config import load_controller_config
from mavdq.identify.data import identify_flight, load_flight
from mavdq.identify.excitation import MULTISINE_GRID_PER_S, Doublets, Multisine, build_schedule
from mavdq.identify.excited import excitation_mission
from mavdq.identify.fit import ChannelFit
from mavdq.mission import compile_mission

pytestmark = pytest.mark.xdist_group("identify-variants")  # one worker flies each variant once
G = 9.80665
DT = 0.01  # configs/x650.yaml: 100 Hz
MISSIONS = [REPO / "missions" / f"{name}.yaml" for name in ("hover", "step_x", "circle")]
CHANNELS = ("x", "y", "yaw", "z")


def telemetry_latency_s() -> float:
    """The default scenario's ATTITUDE latency: part of the delay a client sees."""
    scenario = yaml.safe_load(MOCK.read_text())["scenarios"]["default"]
    return float(scenario["telemetry"]["latency_s"])


class Identified:
    """One identification flight on a variant: its folder, fits and exciting controller."""

    def __init__(self, variant: Variant, config: Path, root: Path) -> None:
        self.variant = variant
        self.plant = variant.write(root)
        self.truth: RateFigures = open_loop_rate_figures(self.plant)
        self.statuses: list[str] = []
        self.folder, self.excited, self.failsafes = identification_flight(
            config,
            CHANNELS,
            mock_link("default", 7, self.plant),
            root / "flights",
            _Recording(self.statuses),  # type: ignore[arg-type]
            arm_allowed=True,
        )
        self.fits: dict[str, ChannelFit] = identify_flight(load_flight(self.folder))


class _Recording:
    """A console that keeps the status lines (what a user would read)."""

    def __init__(self, lines: list[str]) -> None:
        self.lines = lines

    def status(self, text: str) -> None:
        self.lines.append(text)

    def progress(self, *args: object) -> None:
        pass

    def end_progress(self) -> None:
        pass


def _variant_param(variant: Variant) -> object:
    """A variant as a fixture parameter: each on its own worker (its tests' group joins the
    module's), and every one but x650 left out of the quick run (``slow``)."""
    marks = [pytest.mark.xdist_group(variant.name)]
    if variant.name != "x650":
        marks.append(pytest.mark.slow)
    return pytest.param(variant, marks=marks, id=variant.name)


@pytest.fixture(scope="module", params=[_variant_param(v) for v in VARIANTS])
def identified(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Identified:
    variant: Variant = request.param
    return Identified(variant, X650, tmp_path_factory.mktemp(variant.name))


def _wrong_config(folder: Path) -> Path:
    """x650.yaml with every rate-loop τ doubled and the hover thrust 20 % high."""
    data = yaml.safe_load(X650.read_text())
    for ch in ("x", "y", "yaw"):
        data["channels"][ch]["model"]["tau"] *= 2.0
    data["channels"]["z"]["model"]["hover_thrust"] *= 1.2
    data["name"] = "wrong"
    path = folder / "wrong.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def from_wrong(tmp_path_factory: pytest.TempPathFactory) -> Identified:
    root = tmp_path_factory.mktemp("wrong")
    return Identified(VARIANTS[2], _wrong_config(root), root)


def _assert_recovers(run: Identified) -> None:
    truth, fits = run.truth, run.fits
    latency = telemetry_latency_s()
    for ch in ("x", "y"):
        fit = fits[ch]
        assert fit.accepted, fit.summary()
        assert fit.param("tau").value == pytest.approx(truth.tau_s, rel=0.10), fit.summary()
        assert abs(fit.delay_s - (truth.delay_s + latency)) <= DT, (fit.summary(), truth)
        b1 = fits[f"{ch}-b1"]
        assert b1.accepted, b1.summary()
        assert b1.param("b1").value == pytest.approx(G, rel=0.10), b1.summary()
    z = fits["z"]
    assert z.accepted, z.summary()
    assert z.param("hover_thrust").value == pytest.approx(truth.hover_thrust, rel=0.03), z.summary()
    assert z.param("b_z").value == pytest.approx(G / truth.hover_thrust, rel=0.10), z.summary()
    assert fits["yaw"].accepted, fits["yaw"].summary()


# --- the signals and the schedule -------------------------------------------------------------


def test_a_doublet_train_alternates_and_leaves_no_net_angle() -> None:
    train = Doublets(0.6, 0.15, 1.0, 4)
    t = np.arange(0.0, train.duration_s + 0.5, 0.001)
    u = np.array([train.value(float(x)) for x in t])
    assert np.max(u) == pytest.approx(0.6) and np.min(u) == pytest.approx(-0.6)
    assert abs(np.sum(u) * 0.001) < 1e-3  # ∫u dt = 0: the angle comes back
    assert train.value(0.01) > 0 > train.value(1.31 + 0.01)  # the second doublet starts negative
    assert train.value(train.duration_s + 0.1) == 0.0


def test_a_multisine_peaks_at_its_amplitude_and_fades_in_and_out() -> None:
    sine = Multisine.design(0.5, (0.3, 4.0), 12, 10.0, 1.0)
    t = np.arange(0.0, 10.0, 0.001)
    u = np.array([sine.value(float(x)) for x in t])
    assert np.max(np.abs(u)) == pytest.approx(0.5, rel=1e-3)
    assert abs(u[0]) < 1e-9 and abs(u[-1]) < 1e-3
    rms = float(np.sqrt(np.mean(u[1000:-1000] ** 2)))
    assert rms > 0.5 / 2.5  # Schroeder phases: crest factor under 2.5 (≈ 2.0)


@pytest.mark.parametrize("fade_s", [1.0, 0.0])
def test_a_multisines_scale_is_its_own_peak_on_the_grid_to_the_last_bit(fade_s: float) -> None:
    """The design finds the peak with numpy and decides it with ``value``: the scale is the
    one a scalar search over the whole grid gives, bit for bit, with a fade or without."""
    sine = Multisine.design(0.5, (0.3, 4.0), 12, 10.0, fade_s)
    unit = Multisine(sine.frequencies_hz, sine.phases_rad, 1.0, 10.0, fade_s)
    grid = np.linspace(0.0, 10.0, int(10.0 * MULTISINE_GRID_PER_S))
    assert sine.scale == 0.5 / max(abs(unit.value(float(t))) for t in grid)


def test_the_missions_phases_are_the_schedules_windows() -> None:
    settings = load_controller_config(X650).excitation
    assert settings is not None
    mission, schedule = excitation_mission(settings, ("x", "z"), str(X650))
    windows = {w.name: w for w in compile_mission(mission).windows}
    for segment in schedule.segments:
        window = windows[segment.phase_name]
        assert window.start == pytest.approx(segment.start_s)
        assert window.end == pytest.approx(segment.end_s)
    assert compile_mission(mission).duration == pytest.approx(schedule.end_s)
    assert [s.channel for s in schedule.segments] == ["x", "x", "z", "z"]
    assert build_schedule(settings, ("yaw",), 0.0).segments[0].start_s == 0.0


@pytest.mark.parametrize("heading_deg", [90.0, 353.0])
def test_the_excitation_holds_the_take_off_heading(heading_deg: float) -> None:
    """A vehicle facing east (or ArduPilot SITL's 353°) keeps its heading: a yaw step to
    north at the first excitation would be a 90° yaw error, past excitation.limits, and
    end the excitation before it began."""
    settings = load_controller_config(X650).excitation
    assert settings is not None
    mission, _ = excitation_mission(settings, CHANNELS, str(X650))
    heading = math.radians(heading_deg)
    compiled = compile_mission(mission, (0.0, 0.0, 0.0), heading)
    for k in range(round(compiled.duration / DT) + 1):
        yaw = compiled.timeline.sample(k * DT)[1].yaw
        assert math.remainder(yaw - heading, math.tau) == pytest.approx(0.0, abs=1e-12)


# --- the flight and the fit -------------------------------------------------------------------


def _rows(folder: Path) -> np.ndarray:
    return np.genfromtxt(
        folder / "flight.csv", delimiter=",", names=True, dtype=None, encoding="utf-8"
    )


def test_the_default_excitation_stays_within_10_deg_and_half_a_metre(
    identified: Identified,
) -> None:
    excited = identified.excited
    assert excited.aborted is None, excited.aborted
    assert identified.failsafes == []
    assert excited.completed == {(ch, k) for ch in CHANNELS for k in ("doublets", "multisine")}
    rows = _rows(identified.folder)
    during = np.char.startswith(rows["phase"].astype(str), "excite")
    tilt = np.degrees(np.maximum(np.abs(rows["roll"]), np.abs(rows["pitch"])))[during]
    true_offset = np.sqrt(
        (rows["true_x"] - rows["ref_x"]) ** 2
        + (rows["true_y"] - rows["ref_y"]) ** 2
        + (rows["true_z"] - rows["ref_z"]) ** 2
    )[during]
    assert 3.0 < tilt.max() < 10.0, tilt.max()  # it does excite, within the limit
    assert true_offset.max() < 0.5, true_offset.max()


def test_identify_recovers_tau_delay_b_and_hover_thrust_of_each_variant(
    identified: Identified,
) -> None:
    _assert_recovers(identified)


def test_the_progress_names_each_channel_and_what_is_left(identified: Identified) -> None:
    lines = [line for line in identified.statuses if line.startswith("excite ")]
    assert [line.split(",")[0] for line in lines] == [
        f"excite {ch}: {kind}" for ch in CHANNELS for kind in ("doublets", "multisine")
    ]
    left = [float(line.rsplit(",", 1)[1].split()[0]) for line in lines]
    assert left == sorted(left, reverse=True) and left[-1] > 0.0


def test_identify_log_gives_the_live_runs_fit(
    identified: Identified, capsys: pytest.CaptureFixture[str]
) -> None:
    if identified.variant.name != "x650":
        pytest.skip("once is enough")
    assert main(["identify", "--log", str(identified.folder)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed == [fit.summary() for fit in identified.fits.values()]


def _identify_tune_fly(run: Identified, tmp_path: Path) -> list[dict[str, object]]:
    identified = tmp_path / "identified.yaml"
    tuned = tmp_path / "tuned.yaml"
    assert main(["identify", "--log", str(run.folder), "--out", str(identified)]) == 0
    assert main(["tune", str(identified), "--out", str(tuned)]) == 0
    # the identified delay travels in the config, and tune's delay rule multiplies it
    delay_ms = 1000 * yaml.safe_load(identified.read_text())["channels"]["x"]["model"]["delay_s"]
    assert delay_ms == pytest.approx(1000 * run.fits["x"].delay_s, abs=0.1)
    assert f">= 3 x {delay_ms:.0f} ms" in tuned.read_text()
    config = load_controller_config(tuned)
    return [
        fly_scenario(
            mission,
            "default",
            tmp_path / mission.stem,
            config=config,
            seed=3,
            plant_config=run.plant,
        )
        for mission in MISSIONS
    ]


@pytest.mark.slow
def test_identify_tune_fly_passes_hover_step_x_and_circle_on_each_variant(
    identified: Identified, tmp_path: Path
) -> None:
    for report in _identify_tune_fly(identified, tmp_path):
        assert report["passed"], (report["mission"], report["axes"], report["criteria_missed"])
        assert report["failsafes"] == []


@pytest.mark.slow
def test_from_a_config_with_tau_doubled_and_hover_thrust_20_percent_off(
    from_wrong: Identified, tmp_path: Path
) -> None:
    assert from_wrong.excited.aborted is None, from_wrong.excited.aborted
    _assert_recovers(from_wrong)
    for report in _identify_tune_fly(from_wrong, tmp_path):
        assert report["passed"], (report["mission"], report["axes"], report["criteria_missed"])


@pytest.mark.slow
def test_a_limit_ends_the_excitation_in_a_plain_hover_and_refuses_the_rest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = yaml.safe_load(X650.read_text())
    data["excitation"]["limits"]["tilt_deg"] = 2.0  # the x doublets tilt more than this
    config = tmp_path / "tight.yaml"
    config.write_text(yaml.safe_dump(data, sort_keys=False))
    code = main(["identify", "--config", str(config), "--log-dir", str(tmp_path / "fl"),
                 "--quiet", "--out", str(tmp_path / "out.yaml")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1
    assert "x: excitation aborted (tilt" in err and "> 2° while exciting x (doublets))" in err
    assert not (tmp_path / "out.yaml").exists()
    (folder,) = (tmp_path / "fl").iterdir()
    rows = _rows(folder)
    excited = np.flatnonzero(rows["excitation"] != 0.0)
    assert excited.size > 0
    # nothing was added after the breach, and the flight ended as fly ends one
    last = int(excited[-1])
    assert all(math.isclose(v, 0.0) for v in rows["excitation"][last + 1 :])
    report = json.loads((folder / "report.json").read_text())
    assert report["failsafes"] == [], report["failsafes"]


def test_a_config_without_an_excitation_section_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = yaml.safe_load(X650.read_text())
    del data["excitation"]
    config = tmp_path / "bare.yaml"
    config.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main(["identify", "--config", str(config), "--log-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no excitation: section" in err[0], err


@pytest.mark.slow
def test_on_the_ardupilot_mock_the_fit_knows_the_thrust_is_boosted(tmp_path: Path) -> None:
    from mavdq.service.runner import LinkChoice

    link = LinkChoice(url=None, mock_autopilot="ardupilot", mock_scenario="default", mock_seed=2)
    folder, excited, failsafes = identification_flight(
        X650, CHANNELS, link, tmp_path, None, arm_allowed=True, set_params=True
    )
    assert excited.aborted is None and failsafes == []
    series = load_flight(folder)
    assert series.thrust_boosted  # from the report's autopilot
    z = identify_flight(series, ("z",))["z"]
    truth = open_loop_rate_figures(MOCK).hover_thrust
    assert z.param("hover_thrust").value == pytest.approx(truth, rel=0.03), z.summary()
    alone = tmp_path / "tlog-only"
    alone.mkdir()
    (alone / "flight.tlog").write_bytes((folder / "flight.tlog").read_bytes())
    assert load_flight(alone).thrust_boosted  # from the autopilot's HEARTBEAT


def test_a_px4_flight_is_not_boosted(identified: Identified) -> None:
    if identified.variant.name != "x650":
        pytest.skip("once is enough")
    assert not load_flight(identified.folder).thrust_boosted
    alone = identified.folder.parent / "px4-tlog-only"
    alone.mkdir(exist_ok=True)
    (alone / "flight.tlog").write_bytes((identified.folder / "flight.tlog").read_bytes())
    assert not load_flight(alone).thrust_boosted


def test_a_segment_the_flight_cut_short_is_not_complete() -> None:
    """The mission clock stops (-inf: Ctrl-C, a landing failsafe) mid-multisine: that
    segment is not counted as run, the ones before it are."""
    from mavdq.control.registry import make_controller
    from mavdq.control.types import Reference, VehicleState
    from mavdq.identify.excited import ExcitedController

    config = load_controller_config(X650)
    assert config.excitation is not None
    _, schedule = excitation_mission(config.excitation, ("x",), str(X650))
    doublets, multisine = schedule.segments
    now = [0.0]
    excited = ExcitedController(
        make_controller("paper", config), schedule, config.excitation.limits, config,
        lambda: now[0],
    )  # fmt: skip
    state = VehicleState((0.0, 0.0, -1.5), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    reference = Reference((0.0, 0.0, -1.5))
    excited.reset(state, reference)
    for t in np.arange(doublets.start_s, multisine.start_s + 1.0, 0.01):
        now[0] = float(t)
        excited.update(state, reference)
    now[0] = -math.inf
    excited.update(state, reference)
    assert excited.completed == {("x", "doublets")}
    assert excited.aborted is None
    assert excited.status().extra[-1] == 0.0  # nothing added once the clock stopped
