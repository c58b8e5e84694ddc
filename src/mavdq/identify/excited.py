"""The identification flight: a mission that hovers through the excitation schedule, and a
controller that adds the schedule's input to the decoupled controller's channels.

:class:`ExcitedController` wraps any registered controller (the paper's by default) and
satisfies the same contract (:mod:`mavdq.control.base`), so the flight sequence, the
recorder and the failsafes are ``mavdq fly``'s own. Its one extra log column,
``excitation``, is the input it added on the tick. It needs the mission's clock, which a
controller otherwise never sees; the flight hands it over (``FlightPlan.controller_wrapper``).

The limits (``excitation.limits``) are checked on every excited tick against the state the
controller was given: on the first breach the excitation ends for the rest of the flight
and the controller alone holds the hover ("aborting to a plain hover"); ``aborted`` says
why, and the fit then refuses the channels that were not finished.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

from mavdq.config.schema import (
    ControllerConfig,
    ExcitationLimits,
    ExcitationSettings,
    RateLimits,
)
from mavdq.control.base import Controller, ControllerStatus
from mavdq.control.types import RateSetpoint, Reference, Setpoint, VehicleState
from mavdq.identify.excitation import Schedule, Segment, add_to_setpoint, build_schedule
from mavdq.mission.schema import Mission
from mavdq.model.channel_model import ChannelName

EXCITATION_COLUMN = "excitation"


class ExcitedController:
    """``inner`` plus the schedule's excitation on the channel that is being identified."""

    def __init__(
        self,
        inner: Controller,
        schedule: Schedule,
        limits: ExcitationLimits,
        config: ControllerConfig,
        clock: Callable[[], float],
    ) -> None:
        if inner.input_level != "rate":
            raise ValueError("the excitation flight adds to rate-level setpoints only")
        self.inner = inner
        self.schedule = schedule
        self.limits = limits
        self._clock = clock
        rate = config.limits
        assert isinstance(rate, RateLimits)  # a rate-level controller flies a rate config
        self._setpoint_limits = (
            math.radians(rate.roll_pitch_rate_dps),
            math.radians(rate.yaw_rate_dps),
            rate.thrust_min,
            rate.thrust_max,
        )
        self.name = inner.name
        self.input_level: Literal["rate", "torque"] = inner.input_level
        self.dt = inner.dt
        self.holds_on_ground = inner.holds_on_ground
        self.log_columns = (*inner.log_columns, EXCITATION_COLUMN)
        self.aborted: str | None = None
        """why the excitation ended early (None: it ran, or is running, to the end)"""
        self.completed: set[tuple[ChannelName, str]] = set()
        """(channel, kind) segments that ran to their end without a breach"""
        self._last = 0.0
        self._current: Segment | None = None

    # --- the contract ----------------------------------------------------------------

    def reset(self, state: VehicleState, reference: Reference) -> None:
        self.inner.reset(state, reference)

    def resume(self, state: VehicleState, reference: Reference) -> None:
        self.inner.resume(state, reference)

    def set_frozen(self, frozen: bool) -> None:
        self.inner.set_frozen(frozen)

    def idle_setpoint(self) -> Setpoint:
        return self.inner.idle_setpoint()

    def level_setpoint(self, roll: float, pitch: float) -> Setpoint:
        return self.inner.level_setpoint(roll, pitch)

    def status(self) -> ControllerStatus:
        inner = self.inner.status()
        return ControllerStatus(inner.errors, inner.channels, (*inner.extra, self._last))

    def update(self, state: VehicleState, reference: Reference) -> Setpoint:
        setpoint = self.inner.update(state, reference)
        self._last = 0.0
        t = self._clock()
        segment, value = self.schedule.at(t)
        self._note_finished(segment, t)
        if segment is None or self.aborted is not None:
            return setpoint
        breach = self._breach(state, reference)
        if breach is not None:
            self.aborted = f"{breach} while exciting {segment.channel} ({segment.kind})"
            self._current = None
            return setpoint
        assert isinstance(setpoint, RateSetpoint)
        self._last = value
        return add_to_setpoint(setpoint, segment.channel, value, self._setpoint_limits)

    # --- what the command shows --------------------------------------------------------

    def progress(self) -> str:
        """One line: the channel being excited and how much of the schedule is left."""
        t = self._clock()
        left = self.schedule.remaining_s(t)
        if self.aborted is not None:
            return f"excitation aborted: {self.aborted}; holding the hover"
        segment, _ = self.schedule.at(t)
        if segment is None:
            return "excitation: done" if left == 0.0 else f"excitation: resting ({left:.0f} s left)"
        return f"{segment.phase_name}, {segment.end_s - t:.1f} s of it, {left:.0f} s left in all"

    # --- internals ---------------------------------------------------------------------

    def _note_finished(self, segment: Segment | None, t: float) -> None:
        """The segment left behind is complete if its time ran out (not when the mission
        clock stopped: an abort or a landing failsafe mid-segment)."""
        current = self._current
        if (
            current is not None
            and segment is not current
            and self.aborted is None
            and t >= current.end_s
        ):
            self.completed.add((current.channel, current.kind))
        self._current = segment

    def _breach(self, state: VehicleState, reference: Reference) -> str | None:
        limits = self.limits
        roll, pitch, yaw = state.euler
        tilt = math.degrees(max(abs(roll), abs(pitch)))
        if tilt > limits.tilt_deg:
            return f"tilt {tilt:.1f}° > {limits.tilt_deg:g}°"
        offset = math.dist(state.position_ned, reference.position)
        if offset > limits.offset_m:
            return f"{offset:.2f} m from the hover point > {limits.offset_m:g} m"
        yaw_error = math.degrees(abs(math.remainder(yaw - reference.yaw, math.tau)))
        if yaw_error > limits.yaw_offset_deg:
            return f"yaw {yaw_error:.1f}° off > {limits.yaw_offset_deg:g}°"
        return None


def excitation_mission(
    settings: ExcitationSettings, channels: tuple[ChannelName, ...], config_path: str
) -> tuple[Mission, Schedule]:
    """A hover at ``settings.hover_height_m`` with one phase per excitation segment and
    rest, and the schedule whose windows are those phases (mission time)."""
    takeoff = {"height_m": settings.hover_height_m, "duration_s": settings.takeoff_s,
               "settle_s": settings.settle_s}  # fmt: skip
    schedule = build_schedule(settings, channels, settings.takeoff_s + settings.settle_s)
    at = {"north": 0.0, "east": 0.0, "height": settings.hover_height_m}
    phases: list[dict[str, object]] = []
    t = schedule.segments[0].start_s
    for segment in schedule.segments:
        if segment.start_s > t + 1e-9:
            phases.append(_hover("rest", at, segment.start_s - t))
        phases.append(_hover(segment.phase_name, at, segment.duration_s))
        t = segment.end_s
    phases.append(_hover("rest", at, schedule.end_s - t))
    mission = Mission.model_validate(
        {
            "name": "identify",
            "description": "identification flight: doublets and a multisine per channel",
            "config": config_path,
            "takeoff": takeoff,
            "phases": phases,
            # The excitation moves the vehicle on purpose: only the limits judge it.
            "criteria": {"steady_max_abs": {}},
        }
    )
    return mission, schedule


def _hover(name: str, at: dict[str, float], duration_s: float) -> dict[str, object]:
    """A phase of the hover, at the take-off's heading (``yaw_deg: None``): a yaw step at
    the first excitation would put a vehicle facing east 90° off its yaw reference."""
    return {"name": name, "kind": "hover", "at": at, "duration_s": duration_s,
            "settle_s": 0.0, "transition_s": 0.0, "yaw_deg": None}  # fmt: skip
