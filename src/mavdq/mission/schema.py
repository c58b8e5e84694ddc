"""Schema of ``missions/*.yaml``.

Positions are given as ``{north, east, height}`` in metres relative to the
take-off point (height up, as a pilot says it); yaw in degrees at this edge
only (DESIGN §1), from north, or ``null``: the heading the phase (or waypoint) starts
with, the take-off's own for the first. Every phase has a duration and a settle time:
the steady-state criteria cover each phase after its settle time.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator

from mavdq.config.schema import Geofence
from mavdq.config.strict import NonNegativeFloat, PositiveFloat, StrictModel

TAKEOFF_PHASE = "takeoff"
"""the take-off's name in the timeline, flight.csv's ``phase`` and report.json's windows"""
HOLD_PHASE = "holding"
"""flight.csv's ``phase`` while the flight holds where the vehicle is, after the mission
(before the landing; an abort's "holding, then landing")"""
GEOFENCE_MARK = " (geofence)"
"""appended to a phase's name in flight.csv while the geofence holds its reference"""
_NOT_IN_A_CSV_CELL = frozenset(',"\r\n')
"""flight.csv writes a phase's name as it is (mavdq.service.recorder formats each row in
one call, no quoting): one of these would shift every column after it"""
RESERVED_PHASE_NAMES = frozenset(
    {TAKEOFF_PHASE, HOLD_PHASE, "idle", "flying", "resuming", "landing", "stopped"}
)
"""What flight.csv's ``phase`` says of rows that fly no phase of the mission: the two above
and the control loop's modes (mavdq.service.loop.LoopMode, which a test holds to this set).
A phase of that name would be taken for them: one named ``takeoff`` was never judged, one
named ``idle`` was read by ``identify`` as not flying. (``hold``, which the shipped step
missions name their first phase, was the flight's own hold until it became ``holding``.)"""


class Point(StrictModel):
    north: float
    east: float
    height: float


class _Phase(StrictModel):
    name: str | None = None
    settle_s: NonNegativeFloat = Field(
        description="time after the phase starts before its steady-state window opens"
    )


class HoverPhase(_Phase):
    """Hold a point; reached from wherever the previous phase ended by a shaped move."""

    kind: Literal["hover"]
    duration_s: PositiveFloat
    at: Point
    yaw_deg: float | None = 0.0
    transition_s: NonNegativeFloat = Field(
        default=3.0, description="shaped-move time to reach the point (0 = raw step)"
    )


class StepPhase(_Phase):
    """A step to a point (Case 2); shaped over ``shape_s`` unless ``shape: raw``."""

    kind: Literal["step"]
    duration_s: PositiveFloat
    to: Point
    yaw_deg: float | None = 0.0
    shape: Literal["smooth", "raw"] = "smooth"
    shape_s: PositiveFloat = 2.0


class CirclePhase(_Phase):
    """A horizontal circle (Case 3), entered by a shaped move to its start point."""

    kind: Literal["circle"]
    duration_s: PositiveFloat
    center: Point
    radius_m: PositiveFloat
    period_s: PositiveFloat
    direction: Literal["clockwise", "counterclockwise"] = "clockwise"
    ramp_s: NonNegativeFloat = Field(
        default=4.0,
        description="angular-rate ramp time, up at the start and down to rest at the end",
    )
    yaw_deg: float | None = 0.0
    transition_s: NonNegativeFloat = 3.0


class Waypoint(Point):
    yaw_deg: float | None = 0.0
    hold_s: NonNegativeFloat = 0.0


class WaypointsPhase(_Phase):
    """Shaped moves through a list of points, each leg timed from ``speed_m_s``; the
    phase lasts as long as its legs and holds."""

    kind: Literal["waypoints"]
    points: list[Waypoint] = Field(min_length=1)
    speed_m_s: PositiveFloat = Field(description="peak speed of each shaped leg")
    min_leg_s: PositiveFloat = 1.0


Phase = Annotated[
    HoverPhase | StepPhase | CirclePhase | WaypointsPhase, Field(discriminator="kind")
]


def phase_name(index: int, phase: HoverPhase | StepPhase | CirclePhase | WaypointsPhase) -> str:
    """The name a phase goes by in the flight's log and report: its own, else
    ``<number>:<kind>`` (``2:step``), numbered from 1."""
    return phase.name or f"{index + 1}:{phase.kind}"


class Takeoff(StrictModel):
    height_m: PositiveFloat
    duration_s: PositiveFloat = Field(description="shaped climb time")
    settle_s: NonNegativeFloat = 2.0


class AxisBounds(StrictModel):
    x: PositiveFloat | None = None
    y: PositiveFloat | None = None
    z: PositiveFloat | None = None
    yaw_deg: PositiveFloat | None = None


class Criteria(StrictModel):
    """Pass criteria over every phase's steady window: m for x/y/z, degrees for yaw."""

    steady_max_abs: AxisBounds
    rms: AxisBounds = AxisBounds()


class Mission(StrictModel):
    name: str = Field(description="names the flight's log folder and a campaign's tables")
    description: str = ""
    config: str = Field(description="controller config, relative to the mission file")
    takeoff: Takeoff
    phases: list[Phase] = Field(min_length=1)
    criteria: Criteria
    geofence: Geofence | None = Field(
        default=None, description="replaces the config's geofence for this mission"
    )

    @field_validator("phases")
    @classmethod
    def _phase_names_are_not_the_logs_own(cls, phases: list[Phase]) -> list[Phase]:
        """No phase takes a name (:func:`phase_name`) that flight.csv's ``phase`` gives rows
        outside the mission's phases. (Two phases of one name are fine: report.json's
        windows hold each one's times, and identification flights rest between segments.)"""
        for index, phase in enumerate(phases):
            name = phase_name(index, phase)
            if name in RESERVED_PHASE_NAMES:
                raise ValueError(
                    f"phase {index + 1}'s name {name!r} is what the flight log calls rows "
                    f"outside the mission's phases ({', '.join(sorted(RESERVED_PHASE_NAMES))})"
                    ": name it otherwise"
                )
            if name.endswith(GEOFENCE_MARK):
                raise ValueError(
                    f"phase {index + 1}'s name {name!r} ends with {GEOFENCE_MARK.strip()!r}, "
                    "which the flight log adds to a phase's rows while the geofence holds "
                    "its reference: name it otherwise"
                )
            unwritable = sorted({c for c in name if c in _NOT_IN_A_CSV_CELL})
            if unwritable:
                raise ValueError(
                    f"phase {index + 1}'s name {name!r} has {' '.join(map(repr, unwritable))} "
                    "in it, which flight.csv's unquoted phase column cannot hold: name it "
                    "without"
                )
        return phases

    @field_validator("name")
    @classmethod
    def _a_folder_name(cls, name: str) -> str:
        """Log folders are named after the mission (``flights/<time>-<name>``, a
        campaign's ``flights/<name>-...``): a name that is a path would write elsewhere."""
        if not name or name in (".", "..") or any(c in name for c in "/\\\0"):
            raise ValueError(
                "expected a plain name, no '/' or '\\', not '.' or '..' (it names log folders)"
            )
        return name
