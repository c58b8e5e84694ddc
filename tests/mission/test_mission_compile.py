"""A mission's phases compiled into the reference timeline: the yaw a phase names; and
its name, which names log folders."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from mavdq.mission import compile_mission
from mavdq.mission.schema import Mission

EAST = math.radians(90.0)


def _mission(*phases: dict[str, object]) -> Mission:
    return Mission.model_validate(
        {
            "name": "yaw",
            "config": "x650",
            "takeoff": {"height_m": 1.0, "duration_s": 2.0, "settle_s": 1.0},
            "phases": list(phases),
            "criteria": {"steady_max_abs": {}},
        }
    )


def _hover(yaw_deg: float | None, **extra: object) -> dict[str, object]:
    at = {"north": 0.0, "east": 0.0, "height": 1.0}
    return {"kind": "hover", "at": at, "duration_s": 4.0, "settle_s": 1.0, "yaw_deg": yaw_deg,
            **extra}  # fmt: skip


def _yaws(mission: Mission, yaw0: float) -> list[float]:
    compiled = compile_mission(mission, (0.0, 0.0, 0.0), yaw0)
    steps = round(compiled.duration / 0.01)
    return [compiled.timeline.sample(k * 0.01)[1].yaw for k in range(steps + 1)]


def test_a_phase_without_a_yaw_keeps_the_heading_it_starts_with() -> None:
    """``yaw_deg: null``: the take-off's heading, kept through the phase; a named yaw is
    from north, as before."""
    kept = _yaws(_mission(_hover(None, transition_s=0.0)), EAST)
    assert all(yaw == pytest.approx(EAST) for yaw in kept)
    turned = _yaws(_mission(_hover(0.0)), EAST)
    assert turned[0] == pytest.approx(EAST) and turned[-1] == pytest.approx(0.0)


def test_a_waypoint_without_a_yaw_keeps_the_previous_ones() -> None:
    points = [
        {"north": 1.0, "east": 0.0, "height": 1.0, "yaw_deg": 45.0},
        {"north": 1.0, "east": 1.0, "height": 1.0, "yaw_deg": None},
    ]
    phase = {"kind": "waypoints", "points": points, "speed_m_s": 0.5, "settle_s": 0.0}
    yaws = _yaws(_mission(phase), 0.0)
    assert yaws[-1] == pytest.approx(math.radians(45.0))


def test_a_circle_too_short_for_both_ramps_is_one_line_naming_the_phase() -> None:
    from mavdq.errors import ConfigError

    circle = {"name": "loop", "kind": "circle", "center": {"north": 0.0, "east": 0.0,
              "height": 1.0}, "radius_m": 1.0, "period_s": 10.0, "ramp_s": 3.0,
              "duration_s": 5.0, "settle_s": 1.0}  # fmt: skip
    with pytest.raises(ConfigError, match=r"phase loop: duration_s 5 is shorter than twice"):
        compile_mission(_mission(circle))


@pytest.mark.parametrize("name", ["../../escaped", "a/b", "a\\b", "..", ""])
def test_a_mission_name_that_is_a_path_is_refused_in_one_line(tmp_path: Path, name: str) -> None:
    """``mavdq fly`` and ``mavdq compare --logs`` name log folders after the mission: a
    name with a path in it wrote outside them."""
    from mavdq.errors import ConfigError
    from mavdq.mission import load_mission

    document = _mission(_hover(0.0)).model_dump(mode="json")
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump({**document, "name": name}))
    with pytest.raises(ConfigError, match="name") as refused:
        load_mission(path)
    assert "\n" not in str(refused.value)


@pytest.mark.parametrize(
    ("name", "refused"),
    [
        ("takeoff", "phase 1's name 'takeoff' is what the flight log calls"),
        ("idle", "phase 1's name 'idle' is what the flight log calls"),
        ("holding", "phase 1's name 'holding' is what the flight log calls"),
        ("north (geofence)", "phase 1's name 'north \\(geofence\\)' ends with '\\(geofence\\)'"),
        ("a,b", "phase 1's name 'a,b' has ',' in it, which flight.csv's unquoted"),
        ('say "hi"', "phase 1's name 'say \"hi\"' has '\"' in it"),
    ],
)
def test_a_phase_named_as_the_logs_own_rows_is_refused(
    tmp_path: Path, name: str, refused: str
) -> None:
    """flight.csv's ``phase`` names the rows outside the mission's phases too: a phase named
    ``takeoff`` was left out of the criteria (the report drops the take-off window by
    name), one named ``idle`` was read by ``identify`` as not flying."""
    from mavdq.errors import ConfigError
    from mavdq.mission import load_mission

    document = _mission(_hover(0.0)).model_dump(mode="json")
    path = tmp_path / "m.yaml"
    document["phases"] = [_hover(0.0, name=name)]
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ConfigError, match=f"m.yaml: phases: {refused}") as raised:
        load_mission(path)
    assert "\n" not in str(raised.value)
    document["phases"] = [_hover(0.0, name="renamed"), _hover(0.0, name="renamed")]
    path.write_text(yaml.safe_dump(document))
    assert len(load_mission(path).phases) == 2  # renamed it loads, twice over too


def test_the_control_loops_modes_are_reserved_phase_names() -> None:
    """Every mode the loop writes into flight.csv's ``phase`` is a name no phase may take."""
    from mavdq.identify.data import _NOT_FLYING
    from mavdq.mission.schema import RESERVED_PHASE_NAMES
    from mavdq.service.loop import LoopMode

    assert {mode.value for mode in LoopMode} <= RESERVED_PHASE_NAMES
    assert _NOT_FLYING.issubset(mode.value for mode in LoopMode)
