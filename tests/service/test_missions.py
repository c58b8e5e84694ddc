"""Every mission flies in lockstep on the in-process mock and passes its criteria.

These fly the whole product: mission → timeline → service loop → MAVLink bytes →
mock autopilot → 6-DOF plant → MAVLink bytes back, on the mock's virtual clock.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import pytest

from lockstep_harness import fly_scenario, mission_plan
from mavdq.service.flight import FlightPlan
from mavdq.service.runner import LinkChoice, fly, write_report

# the hover flight is flown once, on one worker
pytestmark = pytest.mark.xdist_group("missions-hover")


REPO = Path(__file__).resolve().parents[2]
MISSIONS = sorted((REPO / "missions").glob("*.yaml"))
HOVER = REPO / "missions/hover.yaml"


def _plan(mission_path: Path, tmp_path: Path, config_path: Path | None = None) -> FlightPlan:
    return mission_plan(mission_path, tmp_path / mission_path.stem, config_path)


def test_every_shipped_mission_is_here() -> None:
    names = {p.stem for p in MISSIONS}
    assert {"hover", "step_x", "step_y", "circle", "waypoints"} <= names


@pytest.fixture(scope="module")
def hover_flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[FlightPlan, Any]:
    """missions/hover.yaml as shipped, flown once: three tests read the same flight."""
    plan = _plan(HOVER, tmp_path_factory.mktemp("hover"))
    return plan, fly(plan, LinkChoice(url=None), ui=_Quiet())


@pytest.mark.parametrize("mission_path", MISSIONS, ids=lambda p: p.stem)
def test_mission_passes_in_lockstep(
    mission_path: Path, tmp_path: Path, request: pytest.FixtureRequest
) -> None:
    if mission_path == HOVER:
        plan, outcome = request.getfixturevalue("hover_flight")
    else:
        plan = _plan(mission_path, tmp_path)
        outcome = fly(plan, LinkChoice(url=None), ui=_Quiet())
    report = outcome.report
    assert report["passed"], report
    assert report["failsafes"] == []
    criteria = plan.mission.criteria.steady_max_abs
    for axis, bound in (("x", criteria.x), ("y", criteria.y), ("z", criteria.z)):
        if bound is not None:
            assert report["axes"][axis]["steady_max_abs"] <= bound
    loop = report["loop"]
    assert loop["ticks"] >= 0.9 * plan.config.loop_rate_hz * report["duration_s"]
    # (overruns are wall-clock: they belong to benchmarks/bench_service.py, not here)
    # Nothing lost: the CSV holds a row per tick, the tlog every packet.
    write_report(outcome, None)
    rows = (outcome.log_dir / "flight.csv").read_text().splitlines()
    assert len(rows) - 1 == loop["ticks"]
    assert (outcome.log_dir / "flight.tlog").stat().st_size > 0
    assert json.loads((outcome.log_dir / "report.json").read_text())["passed"] is True


def test_hover_on_the_ardupilot_flavour(tmp_path: Path) -> None:
    plan = _plan(HOVER, tmp_path)
    plan.set_params = True  # the mock, like SITL, may start with GUID_OPTIONS unset
    outcome = fly(plan, LinkChoice(url=None, mock_autopilot="ardupilot"), ui=_Quiet())
    assert outcome.report["autopilot"].startswith("ardupilot"), outcome.report
    assert outcome.report["passed"], outcome.report
    # ArduPilot's motors start ARMING_DELAY_SEC after arming: waited out before the take-off,
    # which then follows its reference (0.34 m below it when the take-off did not wait).
    with (outcome.log_dir / "flight.csv").open() as rows:
        below = [float(r["true_z"]) - float(r["ref_z"]) for r in csv.DictReader(rows)
                 if r["phase"] == "takeoff"]  # fmt: skip
    assert below and max(below) < 0.05, max(below)


def test_lockstep_is_deterministic(tmp_path: Path, hover_flight: tuple[FlightPlan, Any]) -> None:
    _, a = hover_flight  # flown earlier in this process, with other flights in between
    b = fly(_plan(HOVER, tmp_path / "b"), LinkChoice(url=None), _Quiet())
    assert a.report["axes"] == b.report["axes"]
    assert a.report["loop"]["ticks"] == b.report["loop"]["ticks"]


class _Quiet:
    def status(self, text: str) -> None:
        pass

    def progress(self, *args: object) -> None:
        pass


@pytest.mark.slow
def test_paper_gains_through_the_torque_input(tmp_path: Path) -> None:
    """Table 1 and Section 5's gains, flown through the mock's in-process torque input.

    x, y and yaw hold the paper's Case 1 bounds. The printed K_z = [2.5 45] does not hold
    height, as ``mavdq analyze`` predicts (about 3 ms of delay margin against 12-25 ms of
    motor lag): the test pins that failure so a change to it is noticed.
    """
    plan = _plan(HOVER, tmp_path, REPO / "configs/paper-table1.yaml")
    report = fly(plan, LinkChoice(url=None), ui=_Quiet()).report
    axes = report["axes"]
    assert report["loop"]["rate_hz"] == 500.0
    assert axes["x"]["steady_max_abs"] <= 0.15
    assert axes["y"]["steady_max_abs"] <= 0.10
    assert axes["yaw"]["steady_max_abs"] <= 2.0
    assert axes["z"]["steady_max_abs"] > 0.05
    assert report["passed"] is False


@pytest.mark.slow
def test_paper_gains_with_redesigned_height_pass_hover(tmp_path: Path) -> None:
    config = REPO / "configs/paper-table1-kz-redesigned.yaml"
    plan = _plan(HOVER, tmp_path, config)
    assert plan.config.input == "torque"
    assert plan.config.channels.x.K == [1.0, 3.0, 6.0, 2.0]  # the rest is the paper's
    outcome = fly(plan, LinkChoice(url=None), ui=_Quiet())
    assert outcome.report["passed"], outcome.report


@pytest.mark.slow
def test_a_raw_10_m_step_at_torque_level_keeps_within_the_tilt_limit(tmp_path: Path) -> None:
    """The torque level commands angular acceleration, so its tilt bound acts on the
    rate the angle turns at: without it this step tilted the vehicle to 54.6° (35° limit)."""
    config = REPO / "configs/paper-table1-kz-redesigned.yaml"
    mission = tmp_path / "raw10.yaml"
    mission.write_text(
        f"""name: raw10
description: a raw 10 m north step
config: {config}
takeoff: {{height_m: 2.0, duration_s: 3.0, settle_s: 2.0}}
phases:
  - {{name: step, kind: step, to: {{north: 10.0, east: 0.0, height: 2.0}}, shape: raw,
     duration_s: 12.0, settle_s: 8.0}}
criteria:
  steady_max_abs: {{x: 0.15, y: 0.10, z: 0.05, yaw_deg: 2.0}}
"""
    )
    plan = _plan(mission, tmp_path)
    outcome = fly(plan, LinkChoice(url=None), ui=_Quiet())
    write_report(outcome, None)
    with (outcome.log_dir / "flight.csv").open() as rows:
        logged = [
            (float(r["roll"]), float(r["pitch"]), float(r["x"])) for r in csv.DictReader(rows)
        ]
    flown = [row for row in logged if all(math.isfinite(v) for v in row)]
    tilt = max(math.degrees(math.acos(math.cos(r) * math.cos(p))) for r, p, _ in flown)
    limit = plan.config.limits.tilt_deg
    assert limit - 10.0 < tilt <= limit + 1.0, tilt  # it does lean to the limit, not past it
    assert flown[-1][2] > 9.0  # and gets there


def test_a_late_tick_is_no_sample_of_the_estimates_error(tmp_path: Path) -> None:
    """Seed 7 of the waypoints mission in default has a 150 ms ATTITUDE gap in a 33°/s
    turn: the held yaw against the moving reference read 4.03° (over the 3° criterion)
    where the true yaw error never passed 2.4°. A late tick has no new sample, so the
    estimate's errors skip it; the truth's count every tick."""
    report = fly_scenario(REPO / "missions/waypoints.yaml", "default", tmp_path, seed=7)
    assert report["loop"]["late_ticks"] >= 5
    estimate = report["axes"]["yaw"]["steady_max_abs"]
    truth = report["axes_true"]["yaw"]["steady_max_abs"]
    assert abs(estimate - truth) < 0.3, (estimate, truth)
    assert report["passed"], report["criteria_missed"]


def test_nominal_controller_flies_hover_but_keeps_the_height_offset(
    tmp_path: Path, hover_flight: tuple[FlightPlan, Any]
) -> None:
    """--controller nominal: the same mission without u_R. The mock hovers at 0.574
    while the config says 0.55, an input disturbance only the compensator removes."""
    paper_plan, paper = hover_flight
    assert paper_plan.controller == "paper"  # the default: the shipped hover as flown above
    plan = _plan(HOVER, tmp_path / "nominal")
    plan.controller = "nominal"
    results = {"paper": paper.report, "nominal": fly(plan, LinkChoice(url=None), _Quiet()).report}
    assert results["paper"]["passed"]
    assert results["nominal"]["failsafes"] == []
    paper_z = results["paper"]["axes"]["z"]["steady_max_abs"]
    nominal_z = results["nominal"]["axes"]["z"]["steady_max_abs"]
    assert nominal_z > 2 * paper_z
