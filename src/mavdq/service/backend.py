"""What a flight needs of whatever carries its MAVLink: the backend contract.

:class:`~mavdq.service.flight.Flight` is the one flight sequence (connect → estimate →
preflight → offboard → arm → fly → land). A backend is the adapter underneath it:
mavdq's own link (:mod:`.backends.mavlink`: pymavlink framing, SITL, a vehicle, or the
built-in mock in lockstep) or MAVSDK's native binding (:mod:`.backends.mavsdk`, PX4
only). A backend says *how* to reach the autopilot; it never decides *what* the
flight does next.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from mavdq.link.profiles.base import ParamProblem
from mavdq.service.loop import ControlLoop, LoopStats, SetpointSink
from mavdq.service.state import StateAssembler


@dataclass(frozen=True, slots=True)
class Target:
    """The autopilot a backend connected to."""

    system: int
    component: int | None
    """its component id, where the backend knows it (samples from others are refused)"""
    profile: str
    """``px4`` or ``ardupilot``: the autopilot profile flown"""
    offboard_mode: str
    """the mode mavdq flies it in: OFFBOARD, GUIDED or GUIDED_NOGPS"""


class FlightEvents(Protocol):
    """What a backend reports to the flight it carries (the flight decides what follows)."""

    def status(self, text: str) -> None: ...

    def failsafe(self, text: str) -> None: ...

    def link_lost(self, text: str) -> None:
        """No HEARTBEAT for ``failsafe.link_loss_s``, or the autopilot rebooted."""
        ...

    def taken_over(self, mode_name: str) -> None:
        """The autopilot left the offboard mode (a pilot, or its own failsafe)."""
        ...


Unsubscribe = Callable[[], None]


class FlightBackend(Protocol):
    name: str
    """where the flight goes, for the person watching (a URL, "built-in mock (px4)")"""
    tilt_compensation_by_controller: bool
    """after :meth:`connect`: whether the controller divides thrust by cos φ cos θ"""
    positions_timed_by_autopilot: bool
    """whether each position sample carries the autopilot's own ``time_boot_ms``: the
    estimate guard (:mod:`mavdq.service.estimate`) integrates over those times and runs
    only where they are the autopilot's"""

    async def connect(self) -> Target:
        """Wait for the autopilot (``link.target_timeout_s``); LinkError when none comes."""
        ...

    async def param_problems(self, resume: bool = False) -> list[ParamProblem]:
        """The autopilot parameters mavdq cannot fly with, each with the value that fixes it
        (``resume``: and those that would keep ``--resume`` from resuming)."""
        ...

    async def fix_params(self, problems: list[ParamProblem]) -> None: ...

    async def request_streams(self, rate_hz: float) -> None:
        """ATTITUDE and LOCAL_POSITION_NED at the loop rate."""
        ...

    def setpoint_sink(self) -> SetpointSink:
        """Where the loop's setpoints go (UserError for a config this backend cannot fly)."""
        ...

    def attach(self, loop: ControlLoop, events: FlightEvents) -> list[Unsubscribe]:
        """Telemetry into ``loop``; mode changes, link loss and reboots into ``events``."""
        ...

    def estimate_missing(self, state: StateAssembler) -> str:
        """Why the position estimate is not fit to fly on yet ("" once it is)."""
        ...

    async def preflight(self, events: FlightEvents) -> None:
        """``mavdq preflight``'s checks where the backend can run them; UserError on no-go."""
        ...

    async def enter_offboard(self, loop: ControlLoop) -> None:
        """Once ``loop.streaming`` is set: the autopilot's offboard mode, confirmed."""
        ...

    async def arm(self) -> None: ...

    async def disarm(self) -> None:
        """Disarm, confirmed: a flight stopped between its arm command and the armed state."""
        ...

    def watch_link(self, watching: bool) -> None:
        """Start (mavdq commands the vehicle now) or stop the link-loss watch."""
        ...

    async def land(self) -> None:
        """Hand the vehicle to the autopilot's landing; returns once it shows it."""
        ...

    async def disarmed_within(self, seconds: float) -> bool:
        """True once the autopilot reports disarmed, False after ``seconds``."""
        ...

    async def resume_after_link_loss(
        self, loop: ControlLoop, origin_down: float, cancel: asyncio.Event, events: FlightEvents
    ) -> bool:
        """``--resume``: True once offboard is re-entered (the vehicle still airborne above
        ``origin_down``, NED m); False ends the flight. ``cancel`` set: stop waiting."""
        ...

    def link_silent(self, stale_for: float) -> bool:
        """True when nothing at all came from the autopilot while telemetry was stale
        (called on every stale tick): the link is gone, not only the telemetry."""
        ...

    def autopilot_label(self) -> str:
        """The report's ``autopilot``."""
        ...

    def loop_stats(self, loop: ControlLoop) -> LoopStats:
        """The loop's counters as the report gives them (a backend may time latency from
        an earlier point than the loop can see)."""
        ...

    def report_extra(self, loop: ControlLoop) -> dict[str, Any]:
        """Backend-specific keys of the report (link counters, the link watch)."""
        ...
