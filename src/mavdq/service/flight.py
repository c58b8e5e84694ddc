"""The one flight sequence: connect, wait for the estimate, preflight, offboard, arm, fly
the mission, land, disarm — with the hold-then-land finish, failsafes, recording and
the outcome.

Whatever carries the MAVLink is a backend (:mod:`.backend`): mavdq's own link to SITL,
a vehicle or the built-in mock in lockstep (:mod:`.backends.mavlink`), or MAVSDK
(:mod:`.backends.mavsdk`). The sequence is written once, here.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, TypeVar

from mavdq.config.schema import ControllerConfig
from mavdq.control.base import Controller
from mavdq.control.registry import make_controller
from mavdq.control.types import Reference, Setpoint
from mavdq.errors import UserError
from mavdq.link.connection import ConnectionSpec
from mavdq.link.errors import CommandRejected, LinkError
from mavdq.link.profiles.base import ParamProblem
from mavdq.mission import CompiledMission, Mission, compile_mission
from mavdq.mission.schema import HOLD_PHASE
from mavdq.preflight.readiness import PREARM_FAILING
from mavdq.service.backend import FlightBackend
from mavdq.service.geofence import Fence, FenceGuard, Motion, fence_brake
from mavdq.service.loop import ControlLoop, LoopMode, LoopStats, TickRecord
from mavdq.service.recorder import FlightRecorder
from mavdq.service.report import ErrorLog, axis_results, build_report, judge
from mavdq.service.state import SAMPLE_FAILSAFES, StateAssembler
from mavdq.service.truth import TruthSource

_T = TypeVar("_T")
AxisErrors = tuple[float, float, float, float]
"""e_x, e_y, e_z (m) and e_ψ (degrees), as the progress line shows them"""
MONITOR_PERIOD_S = 0.1
"""The mission stage looks at lift-off, progress and failsafes this often."""
ESTIMATE_COUNTDOWN_S = 5.0
"""While waiting for the estimate, the countdown is shown at least this often."""


class FlightUi(Protocol):
    """What the flight tells the person watching (the CLI draws it; tests stay silent)."""

    def status(self, text: str) -> None: ...

    def progress(
        self, mission_t: float, duration: float, phase: str, errors: AxisErrors
    ) -> None: ...


class SilentUi:
    def status(self, text: str) -> None:
        pass

    def progress(self, mission_t: float, duration: float, phase: str, errors: AxisErrors) -> None:
        pass


@dataclass
class FlightPlan:
    """Everything one flight needs besides the link."""

    mission: Mission
    mission_path: str
    config: ControllerConfig
    config_path: str
    log_dir: Path
    arm_allowed: bool
    set_params: bool = False
    forced_autopilot: str | None = None
    builtin_mock: bool = False
    controller: str = "paper"
    """which registered controller flies (mavdq.control.registry)"""
    connection: ConnectionSpec | None = None
    """the parsed --connect string (a serial link adds the baud budget to preflight)"""
    resume: bool = False
    """--resume: after a link loss, re-enter offboard when the link returns (link_watch)"""
    param_sets: tuple[tuple[str, float], ...] = ()
    """--set-param NAME=VALUE: set (and confirm) before the parameter checks"""
    truth: TruthSource | None = None
    """the vehicle's true state, where it is known: set by the built-in mock's runner
    (:func:`mavdq.service.runner.fly`) from its plant, never by a caller. With it the
    report adds ``axes_true`` and flight.csv the truth columns (:mod:`.truth`)"""
    logs: bool = True
    """False: no flight.csv and no flight.tlog (a campaign keeps only the report); the
    report itself is computed exactly as with them"""
    controller_wrapper: Callable[[Controller, Callable[[], float]], Controller] | None = None
    """wraps the registered controller, given the mission clock (s since the mission
    began, -inf before): the identification flight's excitation (:mod:`mavdq.identify`)"""


@dataclass
class FlightOutcome:
    report: dict[str, Any]
    log_dir: Path
    failsafes: list[str] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return 0 if self.report["passed"] else 1


class Flight:
    """One flight of ``plan`` through ``backend``; ``abort()`` asks for a controlled landing."""

    def __init__(
        self, plan: FlightPlan, backend: FlightBackend, ui: FlightUi | None = None
    ) -> None:
        self.plan = plan
        self.backend = backend
        self.ui = ui or SilentUi()
        self.failsafes: list[str] = []
        self.errors = ErrorLog()
        self.true_errors: ErrorLog | None = ErrorLog() if plan.truth is not None else None
        """true position and yaw minus the same reference, tick by tick (None: no truth)"""
        self.flown_to: float | None = None
        """the mission time of the last tick that flew the reference (late ticks too, which
        ``errors`` skips): how far the mission got"""
        self.compiled: CompiledMission | None = None
        self.loop: ControlLoop | None = None
        self.flown = False
        """True from arming on: a signal then lands the vehicle instead of cancelling"""
        self._arm_sent = False
        """the arm command has gone out: from here an unflown end disarms (:meth:`_finish`)"""
        self.finishing = False
        """the flight's end has begun (:meth:`_finish`: the landing, or the disarm of an
        unflown arm): a signal no longer cancels anything"""
        self._abort = asyncio.Event()
        self._abort_reason = ""
        self._takeover = asyncio.Event()
        self._land_now = asyncio.Event()
        self._link_down = asyncio.Event()
        """set while the link is lost or after the autopilot rebooted (:mod:`.link_watch`)"""
        self.fence: FenceGuard | None = None
        """the mission's reference inside the geofence, once the mission stage began"""
        self._brake = fence_brake(plan.config)
        """the geofence brake's figures, derived before anything flies (tens of ms)"""
        self._rejected_before: dict[str, int] = {}
        """the state assembly's refusals when the mission stage began"""
        self._noted: set[str] = set()
        self._resets_told = 0
        """estimator resets already shown as a status line"""

    # --- the sequence -------------------------------------------------------------------

    async def run(self) -> FlightOutcome:
        plan, backend = self.plan, self.backend
        self.ui.status(f"waiting for an autopilot on {backend.name}")
        target = await backend.connect()
        self.ui.status(f"connected: {target.profile} system {target.system}")
        await self._check_params()
        await backend.request_streams(plan.config.loop_rate_hz)

        controller = make_controller(
            plan.controller,
            plan.config,
            tilt_compensation=backend.tilt_compensation_by_controller,
        )
        if plan.controller_wrapper is not None:
            controller = plan.controller_wrapper(controller, self._mission_clock)
        state = StateAssembler(
            target.system,
            plan.config.samples,
            target_component=target.component,
            estimate=plan.config.estimate if backend.positions_timed_by_autopilot else None,
        )
        recorder = FlightRecorder(
            plan.log_dir / "flight.csv" if plan.logs else None,
            controller,
            plan.config.flight.log_flush_period_s,
            truth=plan.truth is not None,
        )
        recorder.on_write_error = self.log_write_failed
        await recorder.start()
        loop = self._make_loop(controller, state, backend.setpoint_sink(), recorder)
        unsubscribe = backend.attach(loop, self)
        try:
            await self._wait_for_estimate(state)
            await backend.preflight(self)
            self._compile_from(state)
            loop.start()
            self.ui.status(f"streaming setpoints; entering {target.offboard_mode}")
            self._stop_if_interrupted()
            await backend.enter_offboard(loop)
            self._stop_if_interrupted()
            self.ui.status("arming")
            self._arm_sent = True
            try:
                await backend.arm()
            except CommandRejected:
                self._arm_sent = False  # refused outright: it did not arm
                raise
            # A signal while the arm command waited, its cancel swallowed: still unflown,
            # so the vehicle is disarmed, not held armed on the ground and landed.
            self._stop_if_interrupted()
            self.flown = True
            backend.watch_link(True)
            await self._fly_mission(loop, state)
        finally:
            try:
                await self._finish(loop)
            finally:
                backend.watch_link(False)
                for cancel in unsubscribe:
                    cancel()
                await recorder.close()
        return self._outcome(
            controller,
            backend.autopilot_label(),
            backend.loop_stats(loop),
            backend.report_extra(loop),
        )

    async def _check_params(self) -> None:
        if self.plan.param_sets:  # --set-param: what the pilot asked for, before mavdq's own
            asked = [ParamProblem(n, math.nan, v, "--set-param") for n, v in self.plan.param_sets]
            self.ui.status("setting " + ", ".join(f"{p.name}={p.fix_value:g}" for p in asked))
            await self.backend.fix_params(asked)
        problems = await self.backend.param_problems(resume=self.plan.resume)
        if not problems:
            return
        if not self.plan.set_params:
            text = "; ".join(problem.message for problem in problems)
            if "--set-params" not in text:
                text += " (or pass --set-params to let mavdq set it)"
            raise UserError(text)
        self.ui.status("setting " + ", ".join(f"{p.name}={p.fix_value:g}" for p in problems))
        await self.backend.fix_params(problems)

    # --- outside requests -------------------------------------------------------------

    def _mission_clock(self) -> float:
        """Mission time while the mission is flown; -inf before, after, and from an abort
        or a landing failsafe on (the hold that follows is not the mission's)."""
        loop = self.loop
        if loop is None or not loop.commanding or self._abort.is_set() or self._land_now.is_set():
            return -math.inf
        return loop.mission_time()

    @property
    def aborting(self) -> bool:
        """A signal asked the flight to stop (:meth:`abort`)."""
        return self._abort.is_set()

    def abort(self, reason: str) -> None:
        """Ctrl-C / SIGTERM / SIGHUP: hold, then land (never an abrupt cut); before arming,
        stop (:meth:`_stop_if_interrupted`)."""
        if not self._abort.is_set():
            self._abort_reason = reason
            self._abort.set()

    def _stop_if_interrupted(self) -> None:
        """A signal before arming cancels the flight's task; where an await swallowed that
        cancellation, the flight stops here, before it commands the next stage."""
        if self._abort.is_set() and not self.flown:
            raise asyncio.CancelledError

    def log_write_failed(self, error: str) -> None:
        """A log file stopped being written in flight (a full disk, a pulled card): a
        failsafe line; the flight goes on to its landing and its report."""
        self.failsafe(f"log write failed: {error}; flying on without it")

    def failsafe(self, text: str) -> None:
        if text not in self.failsafes:
            self.failsafes.append(text)
            self.ui.status(f"failsafe: {text}")

    def status(self, text: str) -> None:
        self.ui.status(text)

    # --- the stages -------------------------------------------------------------------

    def _make_loop(
        self,
        controller: Controller,
        state: StateAssembler,
        sink: Callable[[Setpoint], None],
        recorder: FlightRecorder,
    ) -> ControlLoop:
        loop = ControlLoop(
            controller,
            state,
            sink,
            telemetry_timeout_s=self.plan.config.failsafe.telemetry_timeout_s,
            record=self._recording(recorder, state),
        )
        loop.on_stale = self._on_stale
        self.loop = loop
        return loop

    async def _wait_for_estimate(self, state: StateAssembler) -> None:
        limit = self.plan.config.flight.estimate_timeout_s
        clock = asyncio.get_running_loop()
        deadline = clock.time() + limit
        shown, shown_at = "", -math.inf
        while missing := self.backend.estimate_missing(state):
            self._stop_if_interrupted()
            remaining = deadline - clock.time()
            if remaining <= 0:
                if missing == PREARM_FAILING:
                    # not the estimate: a check of the autopilot's own (a ground station
                    # PX4 requires with NAV_DLL_ACT set, a calibration, a switch)
                    raise UserError(
                        f"the autopilot's pre-arm checks still fail after {limit:g} s "
                        "(SYS_STATUS), though its estimate is valid: fix what it reports "
                        "(`mavdq preflight`, QGroundControl's arming checks, MAVProxy's "
                        "PreArm messages) (flight.estimate_timeout_s)"
                    )
                raise UserError(
                    f"no valid position estimate within {limit:g} s ({missing}); "
                    "is the autopilot's estimator running? (flight.estimate_timeout_s)"
                )
            if missing != shown or clock.time() - shown_at >= ESTIMATE_COUNTDOWN_S:
                self.ui.status(f"waiting for position estimate: {missing} ({remaining:.0f} s left)")
                shown, shown_at = missing, clock.time()
            await asyncio.sleep(min(0.5, remaining))

    def _compile_from(self, state: StateAssembler) -> None:
        """The mission, placed where the vehicle stands now; refuses to go further unarmed."""
        origin = state.vehicle_state()
        self.compiled = compile_mission(self.plan.mission, origin.position_ned, origin.euler[2])
        if not self.plan.arm_allowed:
            raise UserError("refusing to arm a vehicle that is not the built-in mock: pass --arm")

    async def _fly_mission(self, loop: ControlLoop, state: StateAssembler) -> None:
        """Fly the timeline until it ends, an abort, a takeover or a landing failsafe."""
        compiled = self.compiled
        assert compiled is not None
        origin = compiled.timeline.sample(0.0)[1].position
        origin_height = -origin[2]

        def motion() -> Motion | None:
            sample = state.position
            return None if sample is None else (sample.values[:3], sample.values[3:6])

        self.fence = FenceGuard(
            Fence(self.plan.mission.geofence or self.plan.config.geofence, origin),
            compiled.timeline.sample,
            motion,
            self._brake,
        )
        self._rejected_before = dict(state.rejections)
        loop.fly(self.fence)  # compensators held until lift-off
        airborne = False
        liftoff = self.plan.config.flight.liftoff_height_m
        self.ui.status(f"flying {self.plan.mission.name} ({compiled.duration:.0f} s)")
        while loop.mission_time() < compiled.duration:
            if self._abort.is_set() or self._takeover.is_set() or self._land_now.is_set():
                return
            if self._link_down.is_set() and not await self._resume_after_link_loss(loop):
                return
            self._watch_samples(state)
            if self._fenced_too_long(loop):
                return
            height = -state.position.values[2] if state.position is not None else -math.inf
            if not airborne and height - origin_height > liftoff:
                airborne = True
                loop.ground_hold = False
            self._progress(loop)
            await asyncio.sleep(MONITOR_PERIOD_S)

    def _watch_samples(self, state: StateAssembler) -> None:
        """Telemetry refused in flight: a failsafe line when it says something is wrong
        with the vehicle or the link's members, a status line for duplicates and
        reordered packets (a lossy link's normal, counted in the report)."""
        for reason, count in state.rejections.items():
            if count > self._rejected_before.get(reason, 0):
                text = SAMPLE_FAILSAFES.get(reason)
                if text is not None:
                    self.failsafe(text)
                elif reason not in self._noted:
                    self._noted.add(reason)
                    self.ui.status(f"telemetry: dropping {reason} samples (counted in the report)")
        guard = state.estimate
        if guard is not None:
            for reset in guard.resets[self._resets_told :]:
                north, east, down = reset.step_ned
                self.ui.status(
                    f"estimator reset: the position estimate jumped {north:+.2f} m north, "
                    f"{east:+.2f} m east, {-down:+.2f} m up; the mission's frame moves with "
                    "it (in the report)"
                )
            self._resets_told = len(guard.resets)

    def _fenced_too_long(self, loop: ControlLoop) -> bool:
        """Each geofence breach as a failsafe line; True (landing) once the mission has
        pushed out of the fence for longer than ``land_after_s``."""
        guard = self.fence
        if guard is None:
            return False
        for line in guard.stats.events:
            self.failsafe(line)
        limit = guard.fence.config.land_after_s
        if guard.pushing_for(loop.mission_time()) <= limit:
            return False
        self.failsafe(f"geofence: the mission kept pushing out for more than {limit:g} s: landing")
        self._land_now.set()
        return True

    def _progress(self, loop: ControlLoop) -> None:
        compiled = self.compiled
        if compiled is None or not self.errors.errors:
            return
        t = loop.mission_time()
        window = next((w for w in compiled.windows if t < w.end), compiled.windows[-1])
        self.ui.progress(t, compiled.duration, window.name, self.errors.errors[-1])

    async def _finish(self, loop: ControlLoop) -> None:
        """Takeover or never flown: stop at once (disarming if the arm command went out).
        Abort: hold, then land. Else land."""
        self.finishing = True
        if self._takeover.is_set() or not self.flown or self._link_down.is_set():
            loop.stop()  # the pilot or the autopilot's failsafe has it, or we never flew
            if not self.flown and self._arm_sent and not self._link_down.is_set():
                await self._disarm_unflown()
            return
        self._hold_here(loop)
        if self._abort.is_set():
            self.failsafe(f"{self._abort_reason}: holding, then landing")
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(
                    self._takeover.wait(), self.plan.config.flight.hold_before_land_s
                )
            if self._takeover.is_set():
                loop.stop()
                return
        self.ui.status("landing")
        loop.land()  # our own mode change: not a pilot takeover
        try:
            landing = await self._while_linked(self.backend.land(), "landing")
        finally:
            loop.stop()
        if landing is None:
            return
        limit = self.plan.config.flight.land_timeout_s
        disarmed = await self._while_linked(self.backend.disarmed_within(limit), "landing")
        if disarmed is None:
            return
        if disarmed[0]:
            self.ui.status("landed and disarmed")
        else:
            self.failsafe(f"not disarmed within {limit:g} s of landing")

    async def _disarm_unflown(self) -> None:
        """Stopped between the arm command and the armed state (a signal, an arming error
        after the autopilot took the command): it may be armed or about to be, idling on
        the ground with mavdq gone, so disarm it and say so either way."""
        self.ui.status("stopped while arming: disarming")
        try:
            await self.backend.disarm()
        except (UserError, TimeoutError) as exc:
            self.failsafe(
                f"stopped while arming, and disarming failed ({exc}): the autopilot's "
                "auto-disarm is all that is left; disarm it yourself"
            )
        else:
            self.ui.status("disarmed")

    async def _while_linked(self, work: Awaitable[_T], what: str) -> tuple[_T] | None:
        """``(result,)`` of ``work``, or None when the link is lost (or the autopilot
        rebooted) first or the command fails: through a dead link nothing can be
        commanded, so the autopilot's own failsafe has the vehicle."""
        task = asyncio.ensure_future(work)
        lost = asyncio.ensure_future(self._link_down.wait())
        try:
            await asyncio.wait({task, lost}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            lost.cancel()
            if not task.done():
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
        if task.cancelled():
            return None  # the link went first; its failsafe is listed already
        try:
            return (task.result(),)
        except LinkError as exc:
            self.failsafe(f"{what} failed: {exc}; mavdq stopped commanding")
            return None

    def _hold_here(self, loop: ControlLoop) -> None:
        state = loop.state
        if state.position is None or state.attitude is None or loop.mode is not LoopMode.FLYING:
            return
        position = state.vehicle_state().position_ned
        if self.fence is not None:  # never hold outside the geofence
            position, _ = self.fence.fence.clamp(position, self.fence.fence.config.margin_m)
        here = Reference(position=position, yaw=state.attitude.values[2])
        loop.reference = lambda t: (HOLD_PHASE, here)

    # --- what the backend reports (:class:`~.backend.FlightEvents`) ----------------------

    def link_lost(self, text: str) -> None:
        """No HEARTBEAT for link_loss_s, or the autopilot rebooted: stop commanding at once."""
        self.failsafe(text)
        if self.loop is not None:
            self.loop.stop()
        self._link_down.set()

    async def _resume_after_link_loss(self, loop: ControlLoop) -> bool:
        """True once offboard is re-entered after a link loss (``--resume``); False ends
        the flight."""
        if not self.plan.resume or self.compiled is None:
            return False
        origin_down = self.compiled.timeline.sample(0.0)[1].position[2]
        resumed = await self.backend.resume_after_link_loss(loop, origin_down, self._abort, self)
        if resumed:
            self._link_down.clear()
        return resumed

    def taken_over(self, mode_name: str) -> None:
        """The autopilot left the offboard mode while we flew: hands off, at once."""
        loop = self.loop
        if loop is None or loop.mode is not LoopMode.FLYING:
            return
        self.failsafe(
            f"pilot takeover: autopilot switched to {mode_name}; mavdq stopped sending setpoints"
        )
        loop.stop()
        self._takeover.set()

    # --- callbacks ----------------------------------------------------------------------

    def _recording(
        self, recorder: FlightRecorder, state: StateAssembler
    ) -> Callable[[TickRecord], None]:
        errors = self.errors
        truth, true_errors = self.plan.truth, self.true_errors

        def record(tick: TickRecord) -> None:
            vehicle = state.vehicle_state() if state.complete else None
            recorder.observe_state(vehicle)
            true = truth() if truth is not None else None
            recorder.observe_truth(true)
            recorder(tick)
            reference = tick.reference
            if reference is None or self._abort.is_set() or self._land_now.is_set():
                # After a signal or a landing failsafe the mission is over: the hold and
                # the hand-over that follow are the flight's end, not the mission's, and
                # are neither judged against its windows nor flown time (flight.csv keeps
                # their rows). A landing the autopilot confirms only after a HEARTBEAT
                # (ArduPilot, MAVSDK) would otherwise put its descent in a steady window.
                return
            self.flown_to = tick.mission_t
            # A late tick has no new sample: the held one against this tick's reference
            # is not a measurement of anything (the vehicle moved on since), so the
            # estimate's errors skip it; flight.csv keeps its row, flagged late. The
            # truth is measured on every tick: what the vehicle did during the gap counts.
            if vehicle is not None and not tick.late:
                errors.add(
                    tick.mission_t,
                    vehicle.position_ned,
                    reference.position,
                    vehicle.euler[2],
                    reference.yaw,
                )
            if true is not None and true_errors is not None:
                true_errors.add(
                    tick.mission_t,
                    true.position_ned,
                    reference.position,
                    true.yaw,
                    reference.yaw,
                )

        return record

    def _on_stale(self, stale_for: float) -> None:
        failsafe = self.plan.config.failsafe
        self.failsafe(
            f"stale telemetry (> {failsafe.telemetry_timeout_s:g} s): compensators held, "
            "levelling at the thrust that hovered"
        )
        silent = self.backend.link_silent(stale_for)
        if stale_for > failsafe.stale_land_after_s and not self._land_now.is_set():
            if silent:
                self.failsafe(
                    "telemetry stale and nothing heard from the autopilot: a link loss, "
                    f"not landing (link-loss failsafe after {failsafe.link_loss_s:g} s)"
                )
                return
            self.failsafe(
                f"telemetry stale for more than {failsafe.stale_land_after_s:g} s: landing"
            )
            self._land_now.set()

    # --- the outcome ----------------------------------------------------------------------

    def _safety_report(self) -> dict[str, Any]:
        """What the sample checks and the geofence did, for the report."""
        extra: dict[str, Any] = {}
        if self.loop is not None:
            refused = self.loop.stats.refused_ticks
            extra["samples"] = {**self.loop.state.counts(), "controller_refused_ticks": refused}
        if self.fence is not None:
            extra["geofence"] = self.fence.report()
        return extra

    def _outcome(
        self,
        controller: Controller,
        autopilot: str,
        loop_stats: LoopStats,
        extra: dict[str, Any],
    ) -> FlightOutcome:
        compiled = self.compiled
        assert compiled is not None
        results = axis_results(self.errors, compiled)
        true_results = (
            axis_results(self.true_errors, compiled) if self.true_errors is not None else None
        )
        misses = judge(results, compiled)
        flown_to = self.flown_to
        if flown_to is None or flown_to < compiled.duration - 2 * controller.dt:
            misses.append("mission not completed")
        report = build_report(
            mission=self.plan.mission.name,
            config=self.plan.config.name,
            autopilot=autopilot,
            passed=not misses and not self.failsafes,
            duration_s=flown_to if flown_to is not None else 0.0,
            results=results,
            true_results=true_results,
            loop_stats=loop_stats,
            rate_hz=self.plan.config.loop_rate_hz,
            failsafes=self.failsafes,
            misses=misses,
            extra={
                **extra,
                **self._safety_report(),
                **_mission_layout(compiled),
                "log_dir": str(self.plan.log_dir) if self.plan.logs else None,
            },
        )
        return FlightOutcome(report, self.plan.log_dir, self.failsafes)


def _mission_layout(compiled: CompiledMission) -> dict[str, Any]:
    """The phases' windows and the pass criteria, for whoever reads the report without the
    mission file (``mavdq report`` shades the phases and draws the bands from them)."""
    kinds = ["takeoff", *(phase.kind for phase in compiled.mission.phases)]
    windows = [
        {
            "name": w.name,
            "kind": kind,
            "start_s": w.start,
            "steady_from_s": w.steady_from,
            "end_s": w.end,
        }
        for w, kind in zip(compiled.windows, kinds, strict=True)
    ]
    return {"windows": windows, "criteria": compiled.mission.criteria.model_dump()}
