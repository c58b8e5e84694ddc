"""The fixed-rate control loop, phase-locked to the telemetry (DESIGN §4).

The tick fires as soon as the sample that completes the state arrives (ATTITUDE,
requested at the loop rate), synchronously in the link's reader: state →
reference → controller → ``SET_ATTITUDE_TARGET``, with no task switch in between.
A deadline timer fires it anyway when that sample is late (using the last
state, counted as a late tick). A tick that computes longer than one period is
an overrun; none is skipped silently.

The ticks keep to a grid of nominal times one period apart, anchored on a sample and
restarted after a gap: a sample ticks only from ``GRID_LEAD`` periods before the next
nominal time on, and at least ``EARLY_FRACTION`` of a period after the last tick. The
controllers are discretised for that period, so a stream faster than the loop rate
(another station on the link asked for ATTITUDE at 300 Hz) still gives one tick per
period, where the half period alone let the loop tick at 150 Hz. Python's garbage
collection runs just after the setpoint left (:class:`IdleCollector`), not in the middle
of a tick.

``latency_ms_*`` in the report (:attr:`LoopStats.latency_ns`) spans the loop's own
share: from the ATTITUDE handed to :meth:`ControlLoop.on_attitude` (the link has
read and parsed it) to the setpoint handed to the socket. The socket, the event
loop and the parser before it are not in it: benchmarks/bench_wire_latency.py
measures the whole span from outside, on the wire.

The loop knows nothing of MAVLink framing or of the mission's phases: the
flight gives it a reference function and a setpoint sink.
"""

from __future__ import annotations

import asyncio
import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING

from mavdq.control.base import Controller
from mavdq.control.types import RateSetpoint, Reference, Setpoint
from mavdq.service.state import StateAssembler

if TYPE_CHECKING:
    from mavdq.link.endpoint import Message
    from mavdq.link.mavsdk.messages import AttitudeSample, PositionSample

DEADLINE_PERIODS = 1.5
"""A tick is due this many periods after the last one even without fresh ATTITUDE."""
EARLY_FRACTION = 0.5
"""ATTITUDE that arrives sooner than this fraction of a period after a tick ticks nothing
(its state waits for the next tick)."""
GRID_LEAD = 0.75
"""A sample ticks no sooner than this many periods before the next tick's nominal time."""
GRID_LOST = 2.25
"""A tick this many periods after the last nominal time or later restarts the grid there
(the telemetry had a gap)."""
LATENCY_SPAN = (
    "ATTITUDE handed to the control loop (after the link's socket read and parse) -> "
    "SET_ATTITUDE_TARGET handed to the socket"
)
"""What ``latency_ns`` measures, in words, for the report."""


class LoopMode(StrEnum):
    """What the loop sends; the value is the flight log's ``phase`` outside the mission."""

    IDLE = "idle"
    """the controller's idle setpoint (PX4 needs a stream before OFFBOARD)"""
    FLYING = "flying"
    """the controller against the mission's reference"""
    RESUMING = "resuming"
    """flying while offboard is re-entered after a link loss: a non-offboard mode is not
    a takeover yet"""
    LANDING = "landing"
    """flying while mavdq itself hands over to the autopilot's landing: the mode change
    that follows is mavdq's own, not a pilot's"""
    STOPPED = "stopped"
    """nothing at all (pilot takeover, link loss, landing handed over)"""


@dataclass
class LoopStats:
    ticks: int = 0
    late_ticks: int = 0
    overruns: int = 0
    stale_ticks: int = 0
    refused_ticks: int = 0
    """ticks whose state or reference the controller refused as non-finite"""
    compute_ns: list[int] = field(default_factory=list)
    latency_ns: list[int] = field(default_factory=list)
    """per ATTITUDE-driven tick: the span :data:`LATENCY_SPAN` names"""
    latency_span: str = LATENCY_SPAN
    first_tick: float | None = None
    last_tick: float | None = None

    def achieved_rate_hz(self) -> float:
        if self.first_tick is None or self.last_tick is None or self.ticks < 2:
            return 0.0
        span = self.last_tick - self.first_tick
        return (self.ticks - 1) / span if span > 0 else 0.0


@dataclass(frozen=True, slots=True)
class TickRecord:
    """One tick, as the recorder writes it."""

    t: float
    mission_t: float
    phase: str
    late: bool
    stale: bool
    reference: Reference | None
    setpoint: Setpoint


ReferenceSource = Callable[[float], tuple[str, Reference]]
SetpointSink = Callable[[Setpoint], None]


class IdleCollector:
    """Python's cyclic garbage collection, moved to the slot just after a setpoint left.

    Left alone, the collector starts inside whichever allocation crosses its threshold:
    in flight, often between an ATTITUDE and the setpoint that answers it (about 70 µs
    for the youngest generation, some 15 times a second, measured). After the send the
    next ATTITUDE is most of a period away, so a collection that is half due runs there,
    of the generation CPython would pick. While flying, the objects of the set-up are
    frozen (``gc.freeze``): a full collection then skips them instead of taking 13 ms.
    """

    def __init__(self) -> None:
        self._frozen = False

    def start(self) -> None:
        if not self._frozen:
            gc.freeze()
            self._frozen = True

    def stop(self) -> None:
        if self._frozen:
            gc.unfreeze()
            self._frozen = False

    def __call__(self) -> None:
        count0, count1, count2 = gc.get_count()
        threshold0, threshold1, threshold2 = gc.get_threshold()
        if count0 < threshold0 // 2 or not gc.isenabled():
            return
        if count2 > threshold2 and self._frozen:
            gc.collect(2)
        else:
            gc.collect(1 if count1 > threshold1 else 0)


class ControlLoop:
    """Runs the controller on each completed state; sends what it computes.

    The mode (:class:`LoopMode`) changes only through the loop's own methods: ``fly``
    (from idle), ``land``, ``stop``, and ``resume`` / ``resumed`` around re-entering
    offboard after a link loss.
    """

    def __init__(
        self,
        controller: Controller,
        state: StateAssembler,
        sink: SetpointSink,
        *,
        telemetry_timeout_s: float,
        record: Callable[[TickRecord], None] | None = None,
    ) -> None:
        self.controller = controller
        self.state = state
        self.sink = sink
        self.period = controller.dt
        self.telemetry_timeout_s = telemetry_timeout_s
        self.record = record
        self.stats = LoopStats()
        self._mode = LoopMode.IDLE
        self.reference: ReferenceSource | None = None
        self.mission_start = 0.0
        self._stopped_at = 0.0
        """loop time the mission was last flown on fresh telemetry before a stop(): a
        resume's mission clock goes on from there"""
        self.stale_since: float | None = None
        self._tilt = (0.0, 0.0)
        """while stale: the tilt (roll, pitch, rad) the level setpoint pulls back from"""
        self._tilt_t = 0.0
        self._tilt_rates = (0.0, 0.0)
        """the roll and pitch rates the last stale setpoint commanded (rad/s)"""
        self._ground_hold = False
        self.on_stale: Callable[[float], None] | None = None
        """Called with the stale duration on each stale tick (the flight's failsafe)."""
        self.streaming = asyncio.Event()
        """Set once setpoints have been sent for a while (PX4's OFFBOARD precondition)."""
        self._loop = asyncio.get_running_loop()
        self._deadline: asyncio.TimerHandle | None = None
        self._last_tick = -math.inf
        self._nominal = -math.inf
        """the grid's time of the last tick (module docstring)"""
        self._stream_ticks_needed = max(1, round(0.5 / self.period))
        self._idle = controller.idle_setpoint()
        self._early_s = EARLY_FRACTION * self.period
        self._grid_open_s = (1.0 - GRID_LEAD) * self.period
        self._grid_lost_s = GRID_LOST * self.period
        self._overrun_ns = self.period * 1e9
        self._collect = IdleCollector()

    # --- wiring -----------------------------------------------------------------

    def on_attitude(self, msg: Message | AttitudeSample, arrival: float) -> None:
        arrived_ns = time.perf_counter_ns()
        if not self.state.on_attitude(msg, arrival):
            return
        now = self._loop.time()
        if now - self._last_tick >= self._early_s and now >= self._nominal + self._grid_open_s:
            self._tick(now, arrived_ns, late=False)

    def on_local_position(self, msg: Message | PositionSample, arrival: float) -> None:
        self.state.on_local_position(msg, arrival)

    def start(self) -> None:
        self._collect.start()
        self._schedule_deadline(self._loop.time())

    @property
    def mode(self) -> LoopMode:
        return self._mode

    @property
    def commanding(self) -> bool:
        """mavdq flies the vehicle right now (a disarm is a failsafe, not a landing's end)."""
        return self._mode in (LoopMode.FLYING, LoopMode.RESUMING)

    def stop(self) -> None:
        """Send nothing more (the autopilot's own logic takes over)."""
        if self._mode is not LoopMode.STOPPED:
            stale = self.stale_since
            self._stopped_at = self._loop.time() if stale is None else stale
        self._mode = LoopMode.STOPPED
        self._collect.stop()
        if self._deadline is not None:
            self._deadline.cancel()
            self._deadline = None

    def fly(self, reference: ReferenceSource) -> None:
        """Start flying ``reference`` (mission time 0 is now), compensators at steady state."""
        self.reference = reference
        self.mission_start = self._loop.time()
        if self.state.complete:
            self.controller.reset(self.state.vehicle_state(), reference(0.0)[1])
        self.ground_hold = True
        self._mode = LoopMode.FLYING

    def land(self) -> None:
        """Keep flying while mavdq hands the vehicle to the autopilot's landing."""
        if self._mode is not LoopMode.STOPPED:
            self._mode = LoopMode.LANDING

    def resume(self) -> None:
        """After a link loss (the loop stopped): fly the same reference again from the
        current state, the controller resumed (no transient, what it had learned of the
        disturbances kept), while offboard is re-entered.

        The mission's clock goes on from where the loss stopped it (from the first stale
        tick, when telemetry went first): the autopilot's failsafe held the vehicle
        meanwhile, and a reference that had run on through the outage (3 s to call the
        loss, up to ``link_resume_wait_s`` more) was a jump, a moving one, at the resume.
        Until offboard is back the autopilot ignores the setpoints, so the compensators are
        held: that missing response is no disturbance. (Both together took a shaped 5 m
        step resumed after a 5 s cut to 29° of pitch; now 2.5°, as flown without the cut.)
        """
        assert self.reference is not None, "resume() before fly()"
        self.mission_start += self._loop.time() - self._stopped_at
        self.controller.resume(self.state.vehicle_state(), self.reference(self.mission_time())[1])
        self._mode = LoopMode.RESUMING
        self.controller.set_frozen(True)
        self.start()

    def resumed(self) -> bool:
        """Offboard is back: flying as before. False when something stopped the loop (or
        took it out of resuming) meanwhile."""
        if self._mode is not LoopMode.RESUMING:
            return False
        self._mode = LoopMode.FLYING
        if self.stale_since is None:
            self.controller.set_frozen(self._compensators_held())
        return True

    @property
    def ground_hold(self) -> bool:
        """True holds the compensators until lift-off (on the ground every input looks
        like a disturbance and would wind them up)."""
        return self._ground_hold

    @ground_hold.setter
    def ground_hold(self, hold: bool) -> None:
        self._ground_hold = hold
        if self.stale_since is None:
            self.controller.set_frozen(self._compensators_held())

    def _compensators_held(self) -> bool:
        """Whether the compensators are held with the telemetry fresh: offboard being
        re-entered (:meth:`resume`), or the ground hold of a controller that
        ``holds_on_ground``."""
        if self._mode is LoopMode.RESUMING:
            return True
        return self._ground_hold and self.controller.holds_on_ground

    def mission_time(self) -> float:
        return self._loop.time() - self.mission_start

    # --- the tick ---------------------------------------------------------------

    def _schedule_deadline(self, now: float) -> None:
        if self._deadline is not None:
            self._deadline.cancel()
        self._deadline = self._loop.call_at(now + DEADLINE_PERIODS * self.period, self._late_tick)

    def _late_tick(self) -> None:
        self._deadline = None
        if self._mode is not LoopMode.STOPPED:
            self._tick(self._loop.time(), time.perf_counter_ns(), late=True)

    def _tick(self, now: float, arrived_ns: int, *, late: bool) -> None:
        mode = self._mode
        if mode is LoopMode.STOPPED:
            return
        stats = self.stats
        started_ns = time.perf_counter_ns()
        stale = mode is not LoopMode.IDLE and self.state.age(now) > self.telemetry_timeout_s
        reference: Reference | None = None
        phase: str = mode.value
        mission_t = now - self.mission_start
        if mode is LoopMode.IDLE:
            setpoint = self._idle
        elif stale:
            setpoint = self._stale_setpoint(now)
        else:
            if self.stale_since is not None:
                self.stale_since = None
                self.controller.set_frozen(self._compensators_held())
            assert self.reference is not None
            phase, reference = self.reference(mission_t)
            try:
                setpoint = self.controller.update(self.state.vehicle_state(), reference)
            except ValueError:
                # A non-finite input the controller refused (the state assembly should
                # never let one through): treated as no usable telemetry, never sent.
                stats.refused_ticks += 1
                stale = True
                setpoint = self._stale_setpoint(now)
        self.sink(setpoint)
        done_ns = time.perf_counter_ns()

        compute = done_ns - started_ns
        stats.ticks += 1
        stats.late_ticks += late
        stats.stale_ticks += stale
        stats.overruns += compute > self._overrun_ns
        stats.compute_ns.append(compute)
        if not late:
            stats.latency_ns.append(done_ns - arrived_ns)
        if stats.first_tick is None:
            stats.first_tick = now
        stats.last_tick = now
        self._last_tick = now
        if now < self._nominal + self._grid_lost_s:
            self._nominal += self.period
        else:
            self._nominal = now
        if stats.ticks == self._stream_ticks_needed:
            self.streaming.set()
        self._schedule_deadline(now)
        if self.record is not None:
            self.record(TickRecord(now, mission_t, phase, late, stale, reference, setpoint))
        self._collect()

    # --- failsafe setpoints -------------------------------------------------------

    def _stale_setpoint(self, now: float) -> Setpoint:
        """Stale telemetry: hold the compensators, level the vehicle at the thrust that hovered.

        The tilt levelled is the last ATTITUDE's, turned on by the rates the stale setpoints
        have commanded since (dead reckoning, :func:`turned`), so the pull fades as the
        vehicle comes level. Levelling on the held angle alone commanded the same rate for
        as long as telemetry stayed away: with the uplink still working, a vehicle tilted
        3° against wind was turned through level and on, to 34° in 2.7 s.
        """
        if self.stale_since is None:
            self.stale_since = now
            self.controller.set_frozen(True)
            attitude = self.state.attitude
            # No attitude at all (dropped at an autopilot reboot): level means zero rates,
            # and never the idle setpoint's zero thrust in the air.
            self._tilt = (
                (attitude.values[0], attitude.values[1]) if attitude is not None else (0.0, 0.0)
            )
        else:
            self._tilt = turned(self._tilt, self._tilt_rates, now - self._tilt_t)
        self._tilt_t = now
        if self.on_stale is not None:
            self.on_stale(now - self.stale_since)
        setpoint = self.controller.level_setpoint(*self._tilt)
        rates = setpoint.body_rates if isinstance(setpoint, RateSetpoint) else (0.0, 0.0)
        self._tilt_rates = (rates[0], rates[1])
        return setpoint


def turned(tilt: tuple[float, float], rates: tuple[float, float], dt: float) -> tuple[float, float]:
    """Roll and pitch (rad) after ``dt`` s of the body rates ``p, q`` (rad/s) and no yaw
    rate, as an autopilot's rate loop that tracks them would turn the vehicle:
    φ̇ = p + q·sin φ·tan θ, θ̇ = q·cos φ (the Euler-rate kinematics at r = 0)."""
    roll, pitch = tilt
    p, q = rates
    return (
        roll + (p + q * math.sin(roll) * math.tan(pitch)) * dt,
        pitch + q * math.cos(roll) * dt,
    )
