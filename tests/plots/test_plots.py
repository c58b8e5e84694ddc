"""``mavdq report``: the figures of a short lockstep flight (hover, and a circle with its
path from above) and of a tiny campaign are written as non-empty PNGs, as many as the
layout says; a folder that is neither is one line and exit 2."""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from mavdq.campaign import files
from mavdq.campaign.plan import FlightSpec
from mavdq.campaign.run import report_row
from mavdq.cli import main
from mavdq.config import load_controller_config
from mavdq.mission import load_mission
from mavdq.mission.loader import mission_config_path
from mavdq.plots.flight import read_flight
from mavdq.service.flight import FlightPlan, SilentUi
from mavdq.service.runner import LinkChoice, fly, write_report
from short_missions import write_short_circle, write_short_hover

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _flight_folder(tmp_path: Path, mission_path: Path) -> Path:
    mission = load_mission(mission_path)
    config_path = mission_config_path(mission_path, mission)
    plan = FlightPlan(
        mission=mission, mission_path=str(mission_path),
        config=load_controller_config(config_path), config_path=str(config_path),
        log_dir=tmp_path / mission.name, arm_allowed=True, builtin_mock=True,
    )  # fmt: skip
    outcome = fly(plan, LinkChoice(url=None, mock_scenario="default", mock_seed=2), SilentUi())
    write_report(outcome, None)
    return outcome.log_dir


def _pngs(folder: Path) -> dict[str, int]:
    found = {}
    for path in sorted(folder.glob("*.png")):
        assert path.read_bytes()[:8] == PNG_SIGNATURE, path
        found[path.name] = path.stat().st_size
    return found


@pytest.mark.parametrize(
    ("write", "expected"),
    [
        pytest.param(
            write_short_hover,
            ["attitude.png", "inputs.png", "positions.png"],
            marks=pytest.mark.slow,  # the circle draws the same figures and its path
        ),
        (write_short_circle, ["attitude.png", "inputs.png", "path_xy.png", "positions.png"]),
    ],
    ids=["hover", "circle"],
)
def test_report_draws_a_flight_in_the_papers_layout(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    write: Callable[[Path], Path],
    expected: list[str],
) -> None:
    folder = _flight_folder(tmp_path, write(tmp_path))
    log = read_flight(folder)
    assert log.has("true_x") and log.windows()[0].kind == "takeoff"
    assert log.bound("z") is not None  # the criteria came with the report
    assert main(["report", str(folder)]) == 0
    pngs = _pngs(folder)
    assert sorted(pngs) == expected
    assert all(size > 20_000 for size in pngs.values()), pngs
    assert sorted(capsys.readouterr().out.split()) == [str(folder / name) for name in expected]


def test_report_out_puts_the_figures_elsewhere_and_reads_a_log_without_report(
    tmp_path: Path,
) -> None:
    folder = _flight_folder(tmp_path, write_short_hover(tmp_path))
    (folder / "report.json").unlink()  # the phases then come from the CSV's phase column
    assert main(["report", str(folder), "--out", str(tmp_path / "figures")]) == 0
    assert sorted(_pngs(tmp_path / "figures")) == ["attitude.png", "inputs.png", "positions.png"]
    assert not _pngs(folder)


def _row(mission: str, controller: str, scenario: str, seed: int) -> dict[str, object]:
    value = 0.01 * (1 + seed) * (2 if controller == "nominal" else 1)
    axes = {a: {"rms": value, "max_abs": 2 * value, "steady_max_abs": 1.5 * value}
            for a in ("x", "y", "z", "yaw")}  # fmt: skip
    return {
        "passed": True, "duration_s": 7.0, "failsafes": [], "criteria_missed": [],
        "loop": {"ticks": 1300, "late_ticks": 0, "stale_ticks": 0},
        "axes": axes, "axes_true": axes,
    }  # fmt: skip


def test_report_draws_a_campaign_as_box_plots_per_mission(tmp_path: Path) -> None:
    rows = [
        report_row(FlightSpec(m, c, s, seed), _row(m, c, s, seed))
        for m in ("hover_short", "circle_short")
        for s in ("calm", "wind")
        for c in ("paper", "nominal")
        for seed in (0, 1)
    ]
    files.write(tmp_path / "campaign", files.Campaign(rows))
    assert main(["report", str(tmp_path / "campaign")]) == 0
    pngs = _pngs(tmp_path / "campaign")
    assert sorted(pngs) == ["campaign-circle_short.png", "campaign-hover_short.png"]
    assert all(size > 20_000 for size in pngs.values())
    assert all(math.isfinite(float(r["axes_true.x.rms"])) for r in rows)


def test_a_controller_that_never_flew_is_in_the_legend_and_keeps_its_colour() -> None:
    """Every cascade flight failed (a torque config): the figure used to leave it out with
    no word. Each controller keeps one colour across the missions' figures, one mission
    lacking a controller or not; and a mission none of whose flights flew is still drawn
    against the truth, as the rest."""
    from mavdq.campaign.run import failed_row
    from mavdq.plots.campaign import _mission_figure
    from mavdq.plots.canvas import pyplot

    def spec(m: str, c: str, seed: int) -> FlightSpec:
        return FlightSpec(m, c, "calm", seed)

    flown = [report_row(spec(m, c, k), _row(m, c, "calm", k))
             for m, cs in (("a", ("paper", "nominal")), ("b", ("nominal",))) for c in cs
             for k in (0, 1)]  # fmt: skip
    failed = [failed_row(spec(m, "cascade", k), "UserError: torque level") for m in "ab"
              for k in (0, 1)]  # fmt: skip
    failed += [failed_row(spec("c", "paper", 0), "UserError: no")]
    plt = pyplot(False)
    palette = ["paper", "nominal", "cascade"]
    legends = {}
    for mission in "abc":
        rows = [r for r in flown + failed if r["mission"] == mission]
        fig = _mission_figure(plt, mission, rows, palette, "axes_true")
        (legend,) = fig.legends
        legends[mission] = {
            text.get_text(): patch.get_facecolor()[:3]
            for text, patch in zip(legend.get_texts(), legend.get_patches(), strict=True)
        }
        assert "against the truth" in fig.get_suptitle()
        plt.close(fig)
    assert list(legends["a"]) == ["paper", "nominal", "cascade (2 failed to fly)"]
    assert list(legends["b"]) == ["nominal", "cascade (2 failed to fly)"]
    assert legends["a"]["nominal"] == legends["b"]["nominal"]
    assert legends["a"]["cascade (2 failed to fly)"] == legends["b"]["cascade (2 failed to fly)"]
    assert list(legends["c"]) == ["paper (1 failed to fly)"]


def test_report_refuses_a_folder_that_is_neither(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "neither a flight folder (flight.csv) nor a campaign folder" in err
    assert main(["report", str(tmp_path / "nope")]) == 2


def _drop_column(path: Path, name: str) -> None:
    lines = path.read_text().splitlines()
    at = lines[0].split(",").index(name)
    path.write_text("\n".join(",".join(c for k, c in enumerate(line.split(",")) if k != at)
                              for line in lines) + "\n")  # fmt: skip


def _damaged_flight(folder: Path, damage: str) -> None:
    report = folder / "report.json"
    if damage == "report a list":
        report.write_text("[]")
    elif damage == "window without kind":
        report.write_text(report.read_text().replace('"kind"', '"sort"'))
    elif damage == "log without u_x":
        _drop_column(folder / "flight.csv", "u_x")
    elif damage == "log without ref_x":
        _drop_column(folder / "flight.csv", "ref_x")


@pytest.fixture(scope="module")
def flown_hover(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One short hover's flight folder, flown once for the tests that damage a copy."""
    tmp_path = tmp_path_factory.mktemp("flown")
    return _flight_folder(tmp_path, write_short_hover(tmp_path))


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("report a list", "not a report mavdq wrote (not a JSON object)"),
        ("window without kind", "each window needs name, kind, start_s"),
        ("log without u_x", "not a mavdq flight log (no u_x column)"),
        ("log without ref_x", "not a mavdq flight log (no ref_x column)"),
    ],
)
def test_a_damaged_flight_folder_is_one_line_not_a_traceback(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    flown_hover: Path,
    damage: str,
    message: str,
) -> None:
    folder = tmp_path / "flight"
    shutil.copytree(flown_hover, folder)
    _damaged_flight(folder, damage)
    assert main(["report", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err, err


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("controller,scenario,seed,error\npaper,calm,0,\n", "a row without mission"),
        ("mission,controller,scenario,seed,error\n", "a campaign without a single flight"),
    ],
)
def test_a_damaged_campaign_is_one_line_for_report_and_compare(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, message: str
) -> None:
    (tmp_path / files.CSV_NAME).write_text(content)
    for command in (["report", str(tmp_path)], ["compare", "--from", str(tmp_path)]):
        assert main(command) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err, (command, err)


def test_the_inputs_axes_name_what_each_level_logs() -> None:
    """Rate level: rad/s and thrust above hover. Torque level: the paper's u of Eqs. 1-2,
    which is not a torque (the torque is I·b₂·u, the lift m(g + b_z u_z)/tilt)."""
    import numpy as np

    from mavdq.plots.flight import FlightLog, _input_units

    nan, one = np.full(3, np.nan), np.ones(3)
    rate = FlightLog(Path("."), {"sp_thrust": one, "sp_tx": nan}, ["hold"] * 3)
    torque = FlightLog(Path("."), {"sp_thrust": nan, "sp_tx": one}, ["hold"] * 3)
    assert _input_units(rate)["x"] == "rad/s"
    units = _input_units(torque)
    assert "N" not in "".join(units.values())
    assert units["x"] == "θ_ch'' = b₂ u" and units["z"] == "ξ_z'' = b_z u"


def test_yaw_is_drawn_on_its_references_branch() -> None:
    """The waypoints mission turns from 180° to 270°: its reference is logged unwrapped,
    the estimate wrapped to ±180°. A vehicle 1° behind a 270° reference is drawn at 269°,
    not a turn away; before the mission (no reference) as logged."""
    import numpy as np

    from mavdq.plots.flight import yaw_on_reference_branch

    ref = np.array([math.nan, 180.0, 270.0, 270.0, -30.0])
    yaw = np.array([5.0, -179.0, -91.0, 179.0, 330.0])
    drawn = yaw_on_reference_branch(yaw, ref)
    assert drawn == pytest.approx([5.0, 181.0, 269.0, 179.0, -30.0])


def test_the_reference_yaw_is_drawn_without_a_whole_turn_between_phases() -> None:
    """The waypoints mission's last leg ends at 270° and its final hold starts at −90°,
    the same heading: drawn as logged, the reference dropped a whole turn there."""
    import numpy as np

    from mavdq.plots.flight import unwrapped_deg

    ref = np.array([math.nan, 180.0, 270.0, -90.0, -80.0, math.nan, 0.0])
    assert np.array_equal(
        unwrapped_deg(ref), [math.nan, 180.0, 270.0, 270.0, 280.0, math.nan, 360.0],
        equal_nan=True,
    )  # fmt: skip


def test_the_attitude_figure_draws_yaw_on_the_references_branch(tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from mavdq.plots.flight import FlightLog, _attitude

    t = np.array([0.0, 1.0, 2.0])
    turn = np.radians([270.0, 270.0, 270.0])
    behind = np.radians([-91.0, -91.0, -91.0])  # 269° wrapped to ±180°
    columns = {"mission_t": t, "roll": t * 0, "pitch": t * 0, "yaw": behind,
               "ref_yaw": turn, "true_yaw": behind}  # fmt: skip
    figure = _attitude(plt, FlightLog(tmp_path, columns, ["hold"] * 3))
    estimate, truth, reference = figure.axes[2].lines[:3]
    assert list(estimate.get_ydata()) == pytest.approx([269.0] * 3)
    assert list(truth.get_ydata()) == pytest.approx([269.0] * 3)
    assert list(reference.get_ydata()) == pytest.approx([270.0] * 3)
    plt.close(figure)
