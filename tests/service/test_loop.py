"""The control loop's timing rules (DESIGN §4) and its modes, on the mock's virtual clock.

The event loop is the one ``mavdq fly`` uses on the built-in mock
(:class:`VirtualTimeEventLoop`): waiting advances the simulation, so every time below
is exact and nothing depends on the machine's load. The telemetry is fed by hand at
chosen virtual times; the mock's own packets go nowhere.
"""

from __future__ import annotations

import asyncio
import itertools
import math
from pathlib import Path
from typing import Any

import pytest
from virtual_time import on_virtual_time

from mavdq.config import ControllerConfig, load_controller_config
from mavdq.control.registry import make_controller
from mavdq.control.types import RateSetpoint, Reference, Setpoint
from mavdq.link.codec import MavlinkCodec, mavlink
from mavdq.service.loop import DEADLINE_PERIODS, EARLY_FRACTION, ControlLoop, LoopMode
from mavdq.service.state import StateAssembler

REPO = Path(__file__).resolve().parents[2]
X650: ControllerConfig = load_controller_config(REPO / "configs/x650.yaml")
PERIOD = 1.0 / X650.loop_rate_hz
HERE = Reference(position=(0.0, 0.0, -1.0))


def _decoded(msg: Any) -> Any:
    framer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    (decoded,) = MavlinkCodec().decode(msg.pack(framer))
    return decoded


def attitude(t: float, roll: float = 0.0, pitch: float = 0.0) -> Any:
    return _decoded(
        mavlink.MAVLink_attitude_message(round(t * 1000), roll, pitch, 0.0, 0.0, 0.0, 0.0)
    )


def position(t: float) -> Any:
    return _decoded(
        mavlink.MAVLink_local_position_ned_message(round(t * 1000), 0.0, 0.0, -1.0, 0, 0, 0)
    )


class Harness:
    """A loop around the real controller; every setpoint sent, with its virtual time."""

    def __init__(self) -> None:
        self.clock = asyncio.get_running_loop()
        self.sent: list[tuple[float, Setpoint]] = []
        self.stale_calls: list[float] = []
        state = StateAssembler(1, X650.samples, target_component=1)
        self.loop = ControlLoop(
            make_controller("paper", X650),
            state,
            lambda sp: self.sent.append((self.clock.time(), sp)),
            telemetry_timeout_s=X650.failsafe.telemetry_timeout_s,
        )
        self.loop.on_stale = self.stale_calls.append

    def now(self) -> float:
        return self.clock.time()

    def sample(self, roll: float = 0.0, pitch: float = 0.0) -> None:
        """LOCAL_POSITION_NED, then the ATTITUDE that completes the state."""
        now = self.now()
        self.loop.on_local_position(position(now), now)
        self.loop.on_attitude(attitude(now, roll, pitch), now)

    async def until(self, t: float) -> None:
        await asyncio.sleep(t - self.now())


def test_an_attitude_that_completes_the_state_ticks_inside_its_callback() -> None:
    async def test() -> None:
        h = Harness()
        h.loop.start()
        await h.until(h.now() + PERIOD)  # before the first deadline
        before = h.loop.stats.ticks
        h.sample()
        # no await in between: the tick ran synchronously in on_attitude
        assert h.loop.stats.ticks == before + 1
        assert h.sent[-1][0] == h.now()
        assert h.loop.stats.latency_ns  # a telemetry-driven tick is timed
        h.loop.stop()

    on_virtual_time(test)


def test_without_attitude_the_deadline_ticks_every_one_and_a_half_periods_counted_late() -> None:
    async def test() -> None:
        h = Harness()
        h.sample()
        h.loop.start()
        start = h.now()
        await h.until(start + 20.5 * PERIOD)
        times = [t for t, _ in h.sent]
        gaps = [b - a for a, b in itertools.pairwise(times)]
        assert len(gaps) >= 10
        assert all(gap == pytest.approx(DEADLINE_PERIODS * PERIOD, abs=1e-9) for gap in gaps)
        # the sample ticked once at once; every tick since came from the deadline, and a
        # late tick has no telemetry to time its latency from
        assert h.loop.stats.late_ticks == h.loop.stats.ticks - 1
        assert len(h.loop.stats.latency_ns) == 1
        h.loop.stop()

    on_virtual_time(test)


def test_an_early_attitude_waits_and_the_next_tick_flies_it() -> None:
    async def test() -> None:
        h = Harness()
        h.loop.start()
        await h.until(h.now() + PERIOD)  # before the first deadline
        h.sample()
        ticked_at = h.now()
        ticks = h.loop.stats.ticks
        await h.until(ticked_at + 0.4 * EARLY_FRACTION * PERIOD)
        h.sample(roll=0.1)  # before half a period: no tick now
        assert h.loop.stats.ticks == ticks
        held = h.loop.state.attitude
        assert held is not None and held.values[0] == pytest.approx(0.1)
        await h.until(ticked_at + 1.01 * DEADLINE_PERIODS * PERIOD)
        assert h.loop.stats.ticks == ticks + 1  # the deadline took it
        h.loop.stop()

    on_virtual_time(test)


@pytest.mark.parametrize("stream_hz", [150.0, 300.0, 1000.0])
def test_a_stream_faster_than_the_loop_ticks_once_a_period(stream_hz: float) -> None:
    """The controller is discretised for the period: samples every period / 1.5, / 3 or
    / 10 still give one tick per period (the half period alone let 150 or 300 Hz tick at
    150 Hz), and never two within half a period."""

    async def test() -> None:
        h = Harness()
        h.loop.start()
        await h.until(h.now() + PERIOD)
        first = len(h.sent)
        start = h.now()
        for k in range(round(2.0 * stream_hz)):  # two seconds of samples
            await h.until(start + k / stream_hz)
            h.sample()
        times = [t for t, _ in h.sent[first:]]
        assert h.loop.stats.late_ticks == 0
        assert (len(times) - 1) / (times[-1] - times[0]) == pytest.approx(1.0 / PERIOD, rel=0.01)
        assert min(b - a for a, b in itertools.pairwise(times)) >= EARLY_FRACTION * PERIOD
        h.loop.stop()

    on_virtual_time(test)


def test_idle_streams_the_controllers_idle_setpoint_and_flags_streaming() -> None:
    async def test() -> None:
        h = Harness()
        h.loop.start()
        assert h.loop.mode is LoopMode.IDLE
        for _ in range(80):
            await h.until(h.now() + PERIOD)
            h.sample()
        assert h.loop.streaming.is_set()
        assert all(sp == RateSetpoint((0.0, 0.0, 0.0), 0.0) for _, sp in h.sent)
        h.loop.stop()

    on_virtual_time(test)


def test_stale_telemetry_levels_at_the_thrust_that_hovers_and_reports_how_long() -> None:
    async def test() -> None:
        h = Harness()
        h.sample(roll=0.2, pitch=-0.1)
        h.loop.start()
        h.loop.fly(lambda t: ("hold", HERE))
        start = h.now()
        await h.until(start + X650.failsafe.telemetry_timeout_s + 3.0)
        stale = [(t, sp) for t, sp in h.sent if t - start > X650.failsafe.telemetry_timeout_s]
        assert stale and h.loop.stats.stale_ticks == len(stale)
        hover = X650.channels.z.model.hover_thrust
        gain = X650.limits.tilt_rate_gain
        rates, thrusts = [], []
        for _, sp in stale:
            assert isinstance(sp, RateSetpoint)
            rates.append(sp.body_rates)
            thrusts.append(sp.thrust)
        # the hover thrust, what the height compensator had learned, over the tilt's cosine
        hovers = hover + h.loop.controller.height_limit_shift
        assert thrusts[0] == pytest.approx(hovers / (math.cos(0.2) * math.cos(0.1)))
        assert thrusts[-1] == pytest.approx(hovers, abs=1e-4)  # level again
        assert thrusts == sorted(thrusts, reverse=True)
        p, q, r = rates[0]
        assert p == pytest.approx(-gain * 0.2) and q == pytest.approx(gain * 0.1) and r == 0
        # the pull fades as the tilt it turns comes level: the rates the stale setpoints
        # commanded add up to the held tilt (within the Euler kinematics' few percent
        # between body and Euler rates), never turning on past level
        assert all(
            abs(b[0]) < abs(a[0]) and abs(b[1]) < abs(a[1]) for a, b in itertools.pairwise(rates)
        )
        assert all(p <= 0.0 <= q and r == 0.0 for p, q, r in rates)
        steps = [b - a for a, b in itertools.pairwise(t for t, _ in stale)]
        roll_turned = sum(rate[0] * dt for rate, dt in zip(rates, steps, strict=False))
        pitch_turned = sum(rate[1] * dt for rate, dt in zip(rates, steps, strict=False))
        assert roll_turned == pytest.approx(-0.2, abs=0.004)
        assert pitch_turned == pytest.approx(0.1, abs=0.002)
        assert h.stale_calls == sorted(h.stale_calls) and h.stale_calls[0] >= 0.0
        # fresh telemetry: the controller flies again, frozen compensators released (at
        # the next tick: the sample may come just after a deadline's)
        h.sample()
        await h.until(h.now() + DEADLINE_PERIODS * PERIOD)
        assert h.loop.stale_since is None
        h.loop.stop()

    on_virtual_time(test)


def test_modes_change_only_through_the_loops_methods() -> None:
    async def test() -> None:
        h = Harness()
        h.sample()
        h.loop.start()
        assert h.loop.mode is LoopMode.IDLE and not h.loop.commanding
        h.loop.fly(lambda t: ("hold", HERE))
        assert h.loop.mode is LoopMode.FLYING and h.loop.commanding
        h.loop.land()
        assert h.loop.mode is LoopMode.LANDING and not h.loop.commanding
        h.loop.stop()
        assert h.loop.mode is LoopMode.STOPPED
        h.loop.land()  # a landing cannot restart a stopped loop
        assert h.loop.mode is LoopMode.STOPPED
        ticks = h.loop.stats.ticks
        await h.until(h.now() + 5 * PERIOD)
        h.sample()
        assert h.loop.stats.ticks == ticks  # stopped sends nothing, timer or telemetry
        h.loop.resume()
        assert h.loop.mode is LoopMode.RESUMING and h.loop.commanding
        await h.until(h.now() + 3 * PERIOD)
        assert h.loop.stats.ticks > ticks  # resuming streams setpoints again
        assert h.loop.resumed() and h.loop.mode is LoopMode.FLYING
        assert not h.loop.resumed()  # only once, and only from resuming
        h.loop.stop()

    on_virtual_time(test)


def test_a_tick_computes_within_the_period_on_this_machine_or_is_counted() -> None:
    """Overruns are counted, never skipped: every tick is in the stats."""

    async def test() -> None:
        h = Harness()
        h.sample()
        h.loop.start()
        h.loop.fly(lambda t: ("hold", HERE))
        for _ in range(50):
            await h.until(h.now() + PERIOD)
            h.sample()
        stats = h.loop.stats
        assert stats.ticks == len(h.sent) == len(stats.compute_ns)
        assert stats.overruns == sum(ns > PERIOD * 1e9 for ns in stats.compute_ns)
        assert all(math.isfinite(v) for _, sp in h.sent for v in (*sp.body_rates, sp.thrust))
        h.loop.stop()

    on_virtual_time(test)
