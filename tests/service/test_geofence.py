"""The geofence: the reference is held where the vehicle can still stop inside the fence,
a vehicle outside is brought back, and a mission that keeps pushing out lands after
``geofence.land_after_s``.

Geometry, the stopping distance and the guard are tested on their own; the behaviour in
flight is tested in lockstep on the in-process mock with missions that fly out of their
fence, judged on the mock's true position where it matters.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from scipy.linalg import expm

from mavdq.analysis import closed_loop_matrix
from mavdq.config import load_controller_config
from mavdq.config.schema import BoxFence, CylinderFence
from mavdq.control.types import Reference
from mavdq.errors import ConfigError
from mavdq.link.transport import Receiver, Transport
from mavdq.mission import compile_mission, load_mission
from mavdq.model.channel_model import GRAVITY, ChannelModel
from mavdq.service.flight import FlightPlan
from mavdq.service.geofence import (
    Braking,
    Fence,
    FenceBrake,
    FenceGuard,
    Stopping,
    fence_brake,
    overshoot_per_speed,
)
from mavdq.service.lockstep import LockstepTransport
from mavdq.service.runner import LinkChoice, fly

REPO = Path(__file__).resolve().parents[2]
X650_PATH = REPO / "configs/x650.yaml"
ORIGIN = (10.0, -5.0, 2.0)  # a take-off point away from the NED origin, 2 m below it

CYLINDER = CylinderFence(
    shape="cylinder", radius_m=5.0, height_max_m=4.0, margin_m=0.5, land_after_s=2.0
)
BOX = BoxFence(
    shape="box",
    north_min_m=-2.0,
    north_max_m=6.0,
    east_min_m=-3.0,
    east_max_m=1.0,
    height_max_m=4.0,
    margin_m=0.5,
    land_after_s=2.0,
)


def _at(north: float, east: float, height: float) -> tuple[float, float, float]:
    return (ORIGIN[0] + north, ORIGIN[1] + east, ORIGIN[2] - height)


# --- geometry ----------------------------------------------------------------------------


def test_cylinder_clamps_radially_and_at_the_ceiling() -> None:
    fence = Fence(CYLINDER, ORIGIN)
    inside = _at(3.0, -2.0, 1.0)
    assert fence.clamp(inside, 0.5) == (inside, (False, False, False))
    point, moved = fence.clamp(_at(9.0, 12.0, 1.0), 0.5)  # 15 m out, direction (0.6, 0.8)
    assert point == pytest.approx(_at(4.5 * 0.6, 4.5 * 0.8, 1.0))
    assert moved == (True, True, False)
    point, moved = fence.clamp(_at(0.0, 1.0, 10.0), 0.5)
    assert point == pytest.approx(_at(0.0, 1.0, 3.5)) and moved == (False, False, True)
    assert fence.distance_outside(_at(9.0, 12.0, 1.0)) == pytest.approx(10.0)
    assert fence.distance_outside(_at(0.0, 0.0, 4.25)) == pytest.approx(0.25)
    assert fence.distance_outside(inside) == 0.0
    assert fence.distance_outside(_at(0.0, 0.0, -3.0)) == 0.0  # no floor: the ground


def test_box_clamps_each_axis_on_its_own() -> None:
    fence = Fence(BOX, ORIGIN)
    point, moved = fence.clamp(_at(20.0, -0.5, 2.0), 0.5)
    assert point == pytest.approx(_at(5.5, -0.5, 2.0)) and moved == (True, False, False)
    point, moved = fence.clamp(_at(-9.0, -9.0, 9.0), 0.5)
    assert point == pytest.approx(_at(-1.5, -2.5, 3.5)) and moved == (True, True, True)
    assert fence.distance_outside(_at(0.0, 1.75, 0.0)) == pytest.approx(0.75)
    assert fence.distance_outside(_at(-2.5, 0.0, 0.0)) == pytest.approx(0.5)
    assert "box north -2..6 m" in fence.describe()


# A brake of round numbers: D(v) = 0.5·v + v²/(2·4) on the walls, 0.2·v + v²/(2·2) up.
BRAKE = FenceBrake(horizontal=Braking(0.5, 4.0), vertical=Braking(0.2, 2.0))
STILL_AIR = (0.0, 0.0, 0.0)


# --- the stopping distance --------------------------------------------------------------


def test_a_stopped_reference_is_overrun_by_the_closed_loops_peak_per_unit_speed() -> None:
    """By hand, on ``y'' = u``: K = [6, 5] puts the poles at -2, -3, so from e(0) = [0, 1]
    ``e_1 = e^-2t - e^-3t``, peaking at t = ln 1.5 at (2/3)² - (2/3)³ = 4/27; K = [2.25, 2.4]
    puts them at -1.2 ± 0.9j, ``e_1 = e^-1.2t sin(0.9t)/0.9``, peaking where tan(0.9t) = 0.75
    (sin = 0.6)."""
    unit = ChannelModel("z", (0.0, 0.0), (1.0,))
    real = closed_loop_matrix(unit, np.array([6.0, 5.0]))
    assert overshoot_per_speed(real) == pytest.approx(4.0 / 27.0, rel=1e-4)
    pair = closed_loop_matrix(unit, np.array([2.25, 2.4]))
    t = math.atan(0.75) / 0.9
    assert overshoot_per_speed(pair) == pytest.approx(math.exp(-1.2 * t) * 0.6 / 0.9, rel=1e-4)


def test_the_stopping_distance_is_the_lag_run_plus_the_braking_distance() -> None:
    braking = Braking(lag_s=0.5, decel_m_s2=4.0)
    assert braking.distance(3.0) == pytest.approx(0.5 * 3.0 + 3.0**2 / (2 * 4.0))  # 2.625 m
    assert braking.distance(0.0) == 0.0 and braking.distance(-2.0) == 0.0  # still, or away


def test_the_x650_brake_comes_from_its_gains_limits_and_delay() -> None:
    """configs/x650.yaml by hand: walls decelerate at g·tan 30°; the ceiling at the descent
    limit's 4 (m/s²)/(m/s) · 1 m/s, which binds before the thrust floor's g(1 - 0.08/0.55);
    the height loop s² + b k2 s + b k1 (b = g/0.55) overshoots a stopped reference by
    ``(e^{p2 t} - e^{p1 t})/(p2 - p1)`` at t = ln(p1/p2)/(p2 - p1), and the 40 ms delay adds
    to it. A 2 m/s climb then stops 2·T + 2²/(2·4) past where its reference stopped."""
    config = load_controller_config(X650_PATH)
    brake = fence_brake(config)
    assert config.fence_brake.response_delay_s == 0.04
    assert brake.horizontal.decel_m_s2 == pytest.approx(GRAVITY * math.tan(math.radians(30.0)))
    assert GRAVITY * (1.0 - 0.08 / 0.55) > 4.0 * 1.0
    assert brake.vertical.decel_m_s2 == pytest.approx(4.0)
    b = GRAVITY / 0.55
    p1, p2 = sorted(np.roots([1.0, b * 0.2803, b * 0.3364]).real)  # -2.995, -2.002
    t = math.log(p1 / p2) / (p2 - p1)
    overshoot = (math.exp(p2 * t) - math.exp(p1 * t)) / (p2 - p1)  # 0.148 s
    assert brake.vertical.lag_s == pytest.approx(overshoot + 0.04, rel=1e-4)
    assert brake.vertical.distance(2.0) == pytest.approx(2.0 * (overshoot + 0.04) + 0.5, rel=1e-4)
    # x, y (order 4, tau 0.05 s): the same peak, read off 1 ms steps of e^{A_H t} instead
    x = ChannelModel("x", (0.0, 0.0, 0.0, -1.0 / 0.05), (9.81, 1.0 / 0.05))
    a_h = closed_loop_matrix(x, np.array(config.channels.x.K))
    step, e = expm(a_h * 1e-3), np.array([0.0, 1.0, 0.0, 0.0])
    dense = 0.0
    for _ in range(3000):
        e = step @ e
        dense = max(dense, float(e[0]))
    assert brake.horizontal.lag_s == pytest.approx(dense + 0.04, rel=1e-4)  # 0.442 + 0.04 s


def _guard(
    fence_config: Any, reference: Reference, vehicle: Any = None, velocity: Any = STILL_AIR
) -> FenceGuard:
    motion = None if vehicle is None else (vehicle, velocity)
    return FenceGuard(
        Fence(fence_config, ORIGIN), lambda t: ("out", reference), lambda: motion, BRAKE
    )


def test_the_guard_holds_a_reference_at_the_fence_and_times_the_push() -> None:
    leaving = Reference(
        position=_at(8.0, 0.0, 1.0),
        velocity=(1.0, 0.5, -0.2),
        acceleration=(0.1, 0.2, 0.3),
        jerk=(1.0, 1.0, 1.0),
        snap=(2.0, 2.0, 2.0),
        yaw=0.7,
        yaw_rate=0.1,
    )
    guard = _guard(CYLINDER, leaving, vehicle=_at(4.0, 0.0, 1.0))
    phase, held = guard(3.0)
    assert phase == "out (geofence)"
    assert held.position == pytest.approx(_at(4.5, 0.0, 1.0))
    # The clamped (horizontal) axes hold still; height and yaw go on as the mission says.
    assert held.velocity == (0.0, 0.0, -0.2) and held.acceleration == (0.0, 0.0, 0.3)
    assert held.jerk == (0.0, 0.0, 1.0) and held.snap == (0.0, 0.0, 2.0)
    assert (held.yaw, held.yaw_rate) == (0.7, 0.1)
    guard(4.5)
    assert guard.pushing_for(4.5) == pytest.approx(1.5)
    assert guard.stats.reference_clamped_ticks == 2 and guard.stats.vehicle_outside_ticks == 0
    assert len(guard.stats.events) == 1 and "mission reference leaves" in guard.stats.events[0]


def test_the_push_ends_when_the_reference_is_back_inside() -> None:
    positions = iter([_at(8.0, 0.0, 1.0), _at(8.0, 0.0, 1.0), _at(1.0, 0.0, 1.0)])
    guard = FenceGuard(
        Fence(CYLINDER, ORIGIN),
        lambda t: ("p", Reference(position=next(positions))),
        lambda: (_at(0.0, 0.0, 1.0), STILL_AIR),
        BRAKE,
    )
    guard(1.0)
    guard(2.0)
    assert guard.pushing_for(2.0) == pytest.approx(1.0)
    phase, reference = guard(3.0)
    assert phase == "p" and reference.position == _at(1.0, 0.0, 1.0)
    assert guard.pushing_for(3.0) == 0.0


def test_a_vehicle_outside_is_brought_back_to_the_fence_whatever_the_mission() -> None:
    inside = Reference(position=_at(0.0, 0.0, 1.0), velocity=(0.3, 0.0, 0.0), yaw=1.0)
    guard = _guard(BOX, inside, vehicle=_at(7.0, 0.0, 1.0))
    phase, held = guard(1.0)
    assert phase == "out (geofence)"
    assert held.position == pytest.approx(_at(5.5, 0.0, 1.0))
    assert held.velocity == (0.0, 0.0, 0.0) and held.yaw == 1.0
    assert guard.stats.max_outside_m == pytest.approx(1.0)
    assert "vehicle outside" in guard.stats.events[0]
    assert guard.pushing_for(1.5) == pytest.approx(0.5)


def test_a_vehicle_moving_at_the_fence_is_held_its_stopping_distance_short() -> None:
    """At 2 m/s toward the box's north face (6 m, margin 0.5) the limit moves in by
    D(2) = 0.5·2 + 2²/(2·4) = 1.5 m: the reference is held at 4 m, not 5.5 m, with the
    north axis still; at 6 m/s, D = 7.5 m is more than the room, and the limit is the
    south one (-1.5 m); moving away, the mission's reference is untouched."""
    going = Reference(
        position=_at(5.0, 0.0, 1.0),
        velocity=(2.0, 0.3, 0.0),
        acceleration=(0.5, 0.1, 0.0),
        jerk=(1.0, 1.0, 0.0),
        snap=(2.0, 2.0, 0.0),
    )
    guard = _guard(BOX, going, vehicle=_at(3.0, 0.0, 1.0), velocity=(2.0, 0.0, 0.0))
    phase, held = guard(1.0)
    assert phase == "out (geofence)"
    assert held.position == pytest.approx(_at(4.0, 0.0, 1.0))
    assert held.velocity == (0.0, 0.3, 0.0) and held.acceleration == (0.0, 0.1, 0.0)
    assert held.jerk == (0.0, 1.0, 0.0) and held.snap == (0.0, 2.0, 0.0)
    assert guard.stats.events == [
        "geofence: the mission flies at the box north -2..6 m, east -3..1 m, ceiling 4 m above "
        "take-off faster than the vehicle can stop inside: braking"
    ]
    assert guard.stats.max_stopping_distance_m == pytest.approx(1.5)
    fast = _guard(BOX, going, vehicle=_at(3.0, 0.0, 1.0), velocity=(6.0, 0.0, 0.0))
    assert fast(1.0)[1].position == pytest.approx(_at(-1.5, 0.0, 1.0))
    away = _guard(BOX, going, vehicle=_at(3.0, 0.0, 1.0), velocity=(-2.0, 0.0, 0.0))
    assert away(1.0) == ("out", going)


def test_a_cylinder_brakes_on_the_outward_speed_and_the_ceiling_on_the_climb() -> None:
    """Radius 5 m, margin 0.5: a vehicle 3 m east moving east at 2 m/s (and north, along
    the fence, at 1 m/s, which does not count) holds the reference at radius
    4.5 - 1.5 = 3 m; climbing at 1 m/s, the ceiling's limit (3.5 m) moves in by
    0.2·1 + 1²/(2·2) = 0.45 m."""
    leaving = Reference(position=_at(0.0, 6.0, 3.8), velocity=(0.0, 2.0, -1.0))
    guard = _guard(CYLINDER, leaving, vehicle=_at(0.0, 3.0, 2.5), velocity=(1.0, 2.0, -1.0))
    _, held = guard(0.0)
    assert held.position == pytest.approx(_at(0.0, 3.0, 3.05))
    assert held.velocity == (0.0, 0.0, 0.0)
    stopping = Fence(CYLINDER, ORIGIN).stopping(_at(0.0, 3.0, 2.5), (1.0, 2.0, -1.0), BRAKE)
    assert (stopping.outward, stopping.up) == pytest.approx((1.5, 0.45))
    assert stopping == Stopping(outward=stopping.outward, up=stopping.up)  # no box faces


def test_the_report_adds_how_hard_the_guard_braked_once_the_fence_acted() -> None:
    """Braking lasts from the first brake to the vehicle no longer moving at the fence (a
    jitter of speed after the stop starts no new braking); the closest approach is the
    vehicle's clearance. A guard that never acted reports the keys it always did."""
    quiet = _guard(BOX, Reference(position=_at(0.0, 0.0, 1.0)), vehicle=_at(0.0, 0.0, 1.0))
    quiet(0.0)
    assert set(quiet.report()) == {
        "fence", "reference_clamped_ticks", "vehicle_outside_ticks", "max_outside_m"
    }  # fmt: skip
    motions = iter(
        [
            (_at(3.0, 0.0, 1.0), (2.0, 0.0, 0.0)),
            (_at(4.5, 0.0, 1.0), (1.0, 0.0, 0.0)),
            (_at(5.2, 0.0, 1.0), (0.0, 0.0, 0.0)),  # stopped 0.8 m from the north face
            (_at(5.2, 0.0, 1.0), (0.01, 0.0, 0.0)),
        ]
    )
    now: list[tuple[Any, Any]] = []
    guard = FenceGuard(
        Fence(BOX, ORIGIN),
        lambda t: ("out", Reference(position=_at(8.0, 0.0, 1.0))),
        lambda: now[-1],
        BRAKE,
    )
    for t in (0.0, 0.5, 1.0, 1.5):
        now.append(next(motions))
        guard(t)
    report = guard.report()
    assert report["braking_s"] == pytest.approx(1.0)
    assert report["closest_approach_m"] == pytest.approx(0.8)
    assert report["max_stopping_distance_m"] == pytest.approx(1.5)  # D(2 m/s)


# --- files -------------------------------------------------------------------------------


def _mission(tmp_path: Path, phases: list[dict], fence: dict | None, name: str = "fenced") -> Path:
    data: dict[str, Any] = {
        "name": name,
        "config": str(X650_PATH),
        "takeoff": {"height_m": 1.0, "duration_s": 2.0, "settle_s": 1.0},
        "phases": phases,
        "criteria": {"steady_max_abs": {"x": 0.3, "y": 0.3, "z": 0.1}},
    }
    if fence is not None:
        data["geofence"] = fence
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


FENCE = {"shape": "cylinder", "radius_m": 3.0, "height_max_m": 3.0, "margin_m": 0.5}


def test_a_mission_may_override_the_config_fence(tmp_path: Path) -> None:
    hover = [{"kind": "hover", "at": {"north": 0, "east": 0, "height": 1}, "duration_s": 1,
              "settle_s": 0}]  # fmt: skip
    mission = load_mission(_mission(tmp_path, hover, {**FENCE, "land_after_s": 1.0}))
    assert isinstance(mission.geofence, CylinderFence) and mission.geofence.radius_m == 3.0
    assert load_mission(_mission(tmp_path, hover, None, "plain")).geofence is None
    box = {"shape": "box", "north_min_m": -1, "north_max_m": 4, "east_min_m": -1,
           "east_max_m": 1, "height_max_m": 3, "margin_m": 0.2, "land_after_s": 0}  # fmt: skip
    assert isinstance(load_mission(_mission(tmp_path, hover, box, "boxed")).geofence, BoxFence)


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"shape": "sphere"}, "geofence.shape: expected one of 'cylinder', 'box', got 'sphere'"),
        ({"radius_m": -1.0}, "geofence.radius_m: expected a number > 0"),
        ({"margin_m": 3.0}, "geofence: margin_m 3 leaves no room inside the fence"),
        ({"land_after_s": None}, "geofence.land_after_s: missing required key"),
        ({"floor_m": 1.0}, "geofence.floor_m: unknown key; expected one of: shape, radius_m"),
    ],
)
def test_a_bad_mission_fence_is_one_line(tmp_path: Path, change: dict, words: str) -> None:
    fence = {**FENCE, "land_after_s": 1.0, **change}
    fence = {k: v for k, v in fence.items() if v is not None}
    hover = [{"kind": "hover", "at": {"north": 0, "east": 0, "height": 1}, "duration_s": 1,
              "settle_s": 0}]  # fmt: skip
    path = _mission(tmp_path, hover, fence)
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    assert str(info.value).startswith(f"{path}: ") and words in str(info.value), info.value
    assert "\n" not in str(info.value)


def test_a_box_must_hold_its_take_off_point(mutated_config) -> None:
    def boxed(data: dict) -> None:
        data["geofence"] = {"shape": "box", "north_min_m": 1.0, "north_max_m": 5.0,
                            "east_min_m": -1.0, "east_max_m": 1.0, "height_max_m": 3.0,
                            "margin_m": 0.2, "land_after_s": 1.0}  # fmt: skip

    path = mutated_config("x650.yaml", boxed)
    with pytest.raises(ConfigError, match=r"geofence\.north_min_m: expected a number < 0"):
        load_controller_config(path)


# --- in flight ---------------------------------------------------------------------------


class _Quiet:
    def status(self, text: str) -> None:
        pass

    def progress(self, *args: object) -> None:
        pass


class _Truth:
    """The built-in mock's link, passed through untouched, noting the plant's true NED
    position each time a packet reaches mavdq (the mock's own, noise-free state)."""

    def __init__(self, inner: Transport) -> None:
        assert isinstance(inner, LockstepTransport)
        self.inner = inner
        self.plant = inner.mock.autopilot.plant
        self.positions: list[tuple[float, float, float]] = []

    def send(self, data: bytes) -> None:
        self.inner.send(data)

    def set_receiver(self, callback: Receiver) -> None:
        def receive(data: bytes) -> None:
            self.positions.append(self.plant.true_state().position_ned)
            callback(data)

        self.inner.set_receiver(receive)

    def close(self) -> None:
        self.inner.close()


def _fly(
    tmp_path: Path, mission_path: Path, truth: list[_Truth] | None = None
) -> tuple[dict, list[dict]]:
    mission = load_mission(mission_path)
    plan = FlightPlan(
        mission=mission,
        mission_path=str(mission_path),
        config=load_controller_config(X650_PATH),
        config_path=str(X650_PATH),
        log_dir=tmp_path / "log",
        arm_allowed=True,
        builtin_mock=True,
    )
    probe: Callable[[Transport], Transport] | None = None
    if truth is not None:

        def probe(inner: Transport) -> Transport:
            truth.append(_Truth(inner))
            return truth[-1]

    outcome = fly(plan, LinkChoice(url=None, mock_link=probe), _Quiet())
    with (outcome.log_dir / "flight.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    return outcome.report, rows


def _flown(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["phase"] not in ("idle", "landing")]


def test_a_mission_that_flies_out_holds_at_the_fence_then_lands(tmp_path: Path) -> None:
    """A 10 m leg north at 0.5 m/s in a 3 m fence: braked on the way, held 2.5 m out,
    then, the mission still pushing after land_after_s, a landing; the vehicle never
    crosses the fence."""
    step = [
        {"kind": "waypoints", "speed_m_s": 0.5, "settle_s": 0.0,
         "points": [{"north": 10.0, "east": 0.0, "height": 1.0, "hold_s": 5.0}]},
    ]  # fmt: skip
    report, rows = _fly(tmp_path, _mission(tmp_path, step, {**FENCE, "land_after_s": 2.0}))
    fence = "cylinder of radius 3 m, ceiling 3 m above take-off"
    assert report["failsafes"] == [
        f"geofence: the mission flies at the {fence} faster than the vehicle can stop "
        "inside: braking",
        f"geofence: mission reference leaves the {fence}: holding at the fence",
        "geofence: the mission kept pushing out for more than 2 s: landing",
    ]
    assert "mission not completed" in report["criteria_missed"]
    assert report["geofence"]["vehicle_outside_ticks"] == 0
    assert report["geofence"]["reference_clamped_ticks"] >= 200  # 2 s at 100 Hz
    flown = _flown(rows)
    x0, y0 = float(flown[0]["x"]), float(flown[0]["y"])
    ref_north = [float(r["ref_x"]) - x0 for r in flown]
    assert max(ref_north) == pytest.approx(2.5, abs=0.01)  # x0: the first logged tick
    moving = [r for r in rows if r["phase"] != "idle"]  # the flight and its landing
    reach = [math.hypot(float(r["x"]) - x0, float(r["y"]) - y0) for r in moving]
    assert 2.3 < max(reach) < 3.0, max(reach)
    fenced = [r for r in flown if r["phase"].endswith("(geofence)")]
    # Landing began within a monitor period of land_after_s after the first clamp.
    pushing = float(flown[-1]["mission_t"]) - float(fenced[0]["mission_t"])
    assert 2.0 <= pushing <= 2.0 + 0.15, pushing


def test_a_brief_excursion_is_held_and_the_mission_goes_on(tmp_path: Path) -> None:
    """Waypoints 4 m out and straight back in a 3 m fence with land_after_s 10: the
    reference is braked and held at the fence while the leg is outside, then the mission
    goes on to its end and lands as planned."""
    out_and_back = [
        {"kind": "waypoints", "speed_m_s": 1.0, "settle_s": 0.0,
         "points": [{"north": 4.0, "east": 0.0, "height": 1.0},
                    {"north": 0.0, "east": 0.0, "height": 1.0}]},
        {"kind": "hover", "at": {"north": 0.0, "east": 0.0, "height": 1.0}, "duration_s": 4.0,
         "settle_s": 3.0},
    ]  # fmt: skip
    path = _mission(tmp_path, out_and_back, {**FENCE, "land_after_s": 10.0})
    report, rows = _fly(tmp_path, path)
    fence = "cylinder of radius 3 m, ceiling 3 m above take-off"
    assert report["failsafes"] == [
        f"geofence: the mission flies at the {fence} faster than the vehicle can stop "
        "inside: braking",
        f"geofence: mission reference leaves the {fence}: holding at the fence",
    ]
    assert "mission not completed" not in report["criteria_missed"]
    flown = _flown(rows)
    fenced = [r for r in flown if r["phase"].endswith("(geofence)")]
    assert 50 < len(fenced) < len(flown) // 2  # held for part of the excursion only
    assert not flown[-1]["phase"].endswith("(geofence)")
    assert report["geofence"]["vehicle_outside_ticks"] == 0


def test_the_ceiling_holds_a_climb(tmp_path: Path) -> None:
    climb = [
        {"kind": "step", "to": {"north": 0.0, "east": 0.0, "height": 6.0}, "shape_s": 3.0,
         "duration_s": 6.0, "settle_s": 4.0},
    ]  # fmt: skip
    report, rows = _fly(tmp_path, _mission(tmp_path, climb, {**FENCE, "land_after_s": 1.0}))
    assert any("landing" in f for f in report["failsafes"]), report["failsafes"]
    flown = _flown(rows)
    z0 = float(flown[0]["z"])
    heights = [z0 - float(r["z"]) for r in flown]
    assert 2.0 < max(heights) < 3.0, max(heights)


WALL = {"shape": "cylinder", "radius_m": 5.0, "height_max_m": 3.0, "margin_m": 0.5,
        "land_after_s": 3.0}  # fmt: skip
NOISE_TOLERANCE_M = 0.02
"""The fence stands on the take-off point as estimated on the ground: 4σ of the default
scenario's 5 mm position noise off the true one."""


def _speed_at_the_margin(mission_path: Path, limit: float) -> float:
    """The mission's own reference speed as it passes ``limit`` m from take-off."""
    compiled = compile_mission(load_mission(mission_path))
    ticks = (compiled.timeline.sample(k * 0.01)[1] for k in range(10_000))
    passing = next(r for r in ticks if math.hypot(*r.position[:2]) >= limit)
    return math.hypot(*passing.velocity[:2])


@pytest.mark.parametrize("speed", [pytest.param(1.0, marks=pytest.mark.slow), 3.0, 5.0])
def test_a_leg_flown_straight_at_the_fence_stops_inside_it(tmp_path: Path, speed: float) -> None:
    """A 10 m leg north with the fence 5 m out: the shaped leg passes the margin at its
    peak speed, 1, 3 or 5 m/s. The mock's true position never crosses the fence; at
    walking pace the brake leaves the margin whole and still goes out to it (neither
    overshooting into the margin nor stopping absurdly early)."""
    leg = [
        {"kind": "waypoints", "speed_m_s": speed, "settle_s": 0.0,
         "points": [{"north": 10.0, "east": 0.0, "height": 1.0, "hold_s": 4.0}]},
    ]  # fmt: skip
    path = _mission(tmp_path, leg, WALL)
    margin, radius = WALL["margin_m"], WALL["radius_m"]
    assert _speed_at_the_margin(path, radius - margin) > 0.95 * speed
    truth: list[_Truth] = []
    report, _ = _fly(tmp_path, path, truth)
    take_off = truth[0].positions[0]  # on the ground, before arming
    reach = max(math.hypot(n - take_off[0], e - take_off[1]) for n, e, _ in truth[0].positions)
    clearance = radius - reach
    assert clearance > -NOISE_TOLERANCE_M, f"{-clearance:.3f} m beyond the fence"
    if speed == 1.0:
        assert margin - 0.05 <= clearance <= margin + 0.3, clearance
    geofence = report["geofence"]
    assert geofence["vehicle_outside_ticks"] == 0
    assert geofence["closest_approach_m"] == pytest.approx(clearance, abs=0.05)  # estimated
    assert geofence["braking_s"] > 0.0
    # the brake held the reference back by D(v) at the speed the vehicle flew
    assert geofence["max_stopping_distance_m"] > fence_brake(
        load_controller_config(X650_PATH)
    ).horizontal.distance(0.5 * speed)
