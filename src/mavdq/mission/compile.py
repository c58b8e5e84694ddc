"""A mission as a timeline of reference segments plus the windows its criteria cover."""

from __future__ import annotations

from dataclasses import dataclass
from math import hypot, pi, radians

from mavdq.control.types import Vec3
from mavdq.errors import ConfigError
from mavdq.mission.schema import (
    TAKEOFF_PHASE,
    CirclePhase,
    HoverPhase,
    Mission,
    Point,
    StepPhase,
    WaypointsPhase,
    phase_name,
)
from mavdq.reference import Circle, ShapedMove, Timeline
from mavdq.reference.segments import Segment
from mavdq.reference.shaping import PEAK_VELOCITY_FACTOR


@dataclass(frozen=True)
class PhaseWindow:
    """Mission-time interval of one phase and the start of its steady-state window."""

    name: str
    start: float
    steady_from: float
    end: float


@dataclass(frozen=True)
class CompiledMission:
    mission: Mission
    timeline: Timeline
    windows: tuple[PhaseWindow, ...]

    @property
    def duration(self) -> float:
        return self.timeline.duration


def _ned(point: Point, origin: Vec3) -> Vec3:
    return (origin[0] + point.north, origin[1] + point.east, origin[2] - point.height)


def _yaw(yaw_deg: float | None, current: float) -> float:
    """A phase's yaw, rad: the one it names, or None: the heading it starts with."""
    return current if yaw_deg is None else radians(yaw_deg)


def _check_whole(phase: str, move: ShapedMove, key: str) -> None:
    """A phase that ends before its shaped move does would hand the next phase the goal
    while the reference is still on its way: a jump the mission never asked for."""
    turn = (move.goal_yaw - move.start_yaw + pi) % (2 * pi) - pi
    moves = move.start != move.goal or abs(turn) > 1e-12
    if moves and move.shape_s > move.duration:
        raise ConfigError(
            f"phase {phase}: duration_s {move.duration:g} is shorter than its {key} "
            f"{move.shape_s:g}, so its move would be cut off half-way and the reference "
            f"would jump: make duration_s at least {move.shape_s:g}, or {key} shorter"
        )


def compile_mission(
    mission: Mission, origin: Vec3 = (0.0, 0.0, 0.0), yaw0: float = 0.0
) -> CompiledMission:
    """Segments for take-off and every phase, starting at ``origin`` (NED, on the ground)."""
    timeline = Timeline()
    windows: list[PhaseWindow] = []
    takeoff = mission.takeoff
    top = (origin[0], origin[1], origin[2] - takeoff.height_m)
    position, yaw = origin, yaw0

    def add(name: str, segments: list[Segment], settle: float) -> None:
        nonlocal position, yaw
        start = timeline.duration
        for segment in segments:
            timeline.append(name, segment)
        end = timeline.duration
        windows.append(PhaseWindow(name, start, min(start + settle, end), end))
        position, yaw = segments[-1].end

    add(
        TAKEOFF_PHASE,
        [
            ShapedMove(
                position, top, yaw, yaw, takeoff.duration_s, takeoff.duration_s + takeoff.settle_s
            )
        ],
        takeoff.duration_s + takeoff.settle_s,  # take-off is not judged as steady
    )
    for index, phase in enumerate(mission.phases):
        name = phase_name(index, phase)
        if isinstance(phase, HoverPhase):
            goal = _ned(phase.at, origin)
            move = ShapedMove(
                position, goal, yaw, _yaw(phase.yaw_deg, yaw), phase.transition_s, phase.duration_s
            )
            _check_whole(name, move, "transition_s")
            add(name, [move], phase.settle_s)
        elif isinstance(phase, StepPhase):
            goal = _ned(phase.to, origin)
            shape = 0.0 if phase.shape == "raw" else phase.shape_s
            goal_yaw = _yaw(phase.yaw_deg, yaw)
            move = ShapedMove(position, goal, yaw, goal_yaw, shape, phase.duration_s)
            _check_whole(name, move, "shape_s")
            add(name, [move], phase.settle_s)
        elif isinstance(phase, CirclePhase):
            if phase.ramp_s > 0.0 and phase.duration_s < 2.0 * phase.ramp_s:
                raise ConfigError(
                    f"phase {name}: duration_s {phase.duration_s:g} is shorter than twice its "
                    f"ramp_s {phase.ramp_s:g}: the circle ramps up over ramp_s and down to "
                    f"rest over another; make duration_s at least {2.0 * phase.ramp_s:g}"
                )
            center = _ned(phase.center, origin)
            sign = 1.0 if phase.direction == "clockwise" else -1.0
            circle = Circle(
                center=center,
                radius=phase.radius_m,
                rate=sign * 2.0 * pi / phase.period_s,
                ramp_s=phase.ramp_s,
                yaw=_yaw(phase.yaw_deg, yaw),
                duration=phase.duration_s,
            )
            segments: list[Segment] = []
            if phase.transition_s > 0.0:
                segments.append(
                    ShapedMove(
                        position,
                        circle.start,
                        yaw,
                        circle.yaw,
                        phase.transition_s,
                        phase.transition_s,
                    )
                )
            segments.append(circle)
            add(name, segments, phase.settle_s + phase.transition_s)
        elif isinstance(phase, WaypointsPhase):
            segments = []
            here = position
            here_yaw = yaw
            for point in phase.points:
                goal = _ned(point, origin)
                distance = hypot(goal[0] - here[0], goal[1] - here[1], goal[2] - here[2])
                leg = max(phase.min_leg_s, PEAK_VELOCITY_FACTOR * distance / phase.speed_m_s)
                goal_yaw = _yaw(point.yaw_deg, here_yaw)
                segments.append(ShapedMove(here, goal, here_yaw, goal_yaw, leg, leg + point.hold_s))
                here, here_yaw = goal, goal_yaw
            add(name, segments, phase.settle_s)
    return CompiledMission(mission, timeline, tuple(windows))
