"""Bad telemetry samples never reach the controller: NaN/inf, absurd values,
time going backwards, duplicated packets, a reboot, a second system on the link.

The state assembly gets real MAVLink packets, framed by pymavlink and decoded by
mavdq's codec; the flight test puts the faults between mavdq and the in-process mock.
"""

from __future__ import annotations

import asyncio
import csv
import math
from pathlib import Path
from typing import Any

import pytest
import yaml
from pymavlink.dialects.v20 import all as mavlink

from mavdq.config import load_controller_config
from mavdq.link import MavlinkCodec
from mavdq.mission import load_mission
from mavdq.service.flight import FlightPlan
from mavdq.service.runner import LinkChoice, fly
from mavdq.service.state import (
    DUPLICATE,
    FOREIGN_SYSTEM,
    OUT_OF_ORDER,
    SAMPLE_FAILSAFES,
    StateAssembler,
)

REPO = Path(__file__).resolve().parents[2]
X650 = load_controller_config(REPO / "configs/x650.yaml")
LIMITS = X650.samples


def _decoded(msg: Any, system: int = 1, component: int = 1, seq: int = 0) -> Any:
    """``msg`` as it arrives: framed by pymavlink, decoded by mavdq's codec."""
    framer = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    framer.seq = seq
    (decoded,) = MavlinkCodec().decode(msg.pack(framer))
    return decoded


def attitude(t_ms: int, *values: float, **kw: int) -> Any:
    values = values or (0.01, -0.02, 0.3, 0.0, 0.1, -0.1)
    return _decoded(mavlink.MAVLink_attitude_message(t_ms, *values), **kw)


def position(t_ms: int, *values: float, **kw: int) -> Any:
    values = values or (1.0, 2.0, -0.6, 0.1, 0.0, 0.0)
    return _decoded(mavlink.MAVLink_local_position_ned_message(t_ms, *values), **kw)


def _assembler() -> StateAssembler:
    state = StateAssembler(1, LIMITS, target_component=1)
    assert state.on_attitude(attitude(1000), 1.0)
    assert state.on_local_position(position(1000), 1.0)
    return state


ATTITUDE_BAD = [
    ("nan roll", (math.nan, 0, 0, 0, 0, 0), "non-finite"),
    ("inf yaw rate", (0, 0, 0, 0, 0, math.inf), "non-finite"),
    ("-inf pitch", (0, -math.inf, 0, 0, 0, 0), "non-finite"),
    ("roll beyond 180°", (3.2, 0, 0, 0, 0, 0), "absurd"),
    ("yaw beyond 180°", (0, 0, -3.2, 0, 0, 0), "absurd"),
    ("pitch rate 40 rad/s", (0, 0, 0, 0, 40.0, 0), "absurd"),
]
POSITION_BAD = [
    ("nan x", (math.nan, 0, 0, 0, 0, 0), "non-finite"),
    ("inf vz", (0, 0, 0, 0, 0, -math.inf), "non-finite"),
    ("11 km north", (11_000.0, 0, 0, 0, 0, 0), "absurd"),
    ("11 km down", (0, 0, 11_000.0, 0, 0, 0), "absurd"),
    ("150 m/s east", (0, 0, 0, 0, 150.0, 0), "absurd"),
]


@pytest.mark.parametrize(
    ("case", "values", "reason"), ATTITUDE_BAD, ids=[c[0] for c in ATTITUDE_BAD]
)
def test_a_bad_attitude_is_refused_and_the_held_one_stays(
    case: str, values: tuple[float, ...], reason: str
) -> None:
    state = _assembler()
    held = state.vehicle_state()
    assert not state.on_attitude(attitude(1010, *values), 1.01)
    assert state.vehicle_state() == held and state.attitude.time_boot_ms == 1000
    assert state.rejections[reason] == 1 and state.rejected == 1
    assert reason in SAMPLE_FAILSAFES  # a failsafe line when it happens in flight


@pytest.mark.parametrize(
    ("case", "values", "reason"), POSITION_BAD, ids=[c[0] for c in POSITION_BAD]
)
def test_a_bad_position_is_refused_and_the_held_one_stays(
    case: str, values: tuple[float, ...], reason: str
) -> None:
    state = _assembler()
    held = state.vehicle_state()
    assert not state.on_local_position(position(1010, *values), 1.01)
    assert state.vehicle_state() == held and state.position.time_boot_ms == 1000
    assert state.rejections[reason] == 1


def test_values_at_the_limits_are_taken() -> None:
    """Also after float32 rounding: PX4's yaw of π arrives as 3.1415927 > math.pi."""
    state = _assembler()
    edge = math.radians(LIMITS.max_angle_deg)
    rate = math.radians(LIMITS.max_body_rate_dps)
    assert state.on_attitude(attitude(1010, edge, -edge / 2, -edge, rate, -rate, 0.0), 1.01)
    far, fast = LIMITS.max_position_m, LIMITS.max_speed_m_s
    assert state.on_local_position(position(1010, far, -far, -far, fast, -fast, 0.0), 1.01)
    assert state.rejected == 0


def test_a_duplicated_packet_is_taken_once() -> None:
    state = _assembler()
    packet = attitude(1010, seq=7)
    assert state.on_attitude(packet, 1.01)
    assert not state.on_attitude(packet, 1.012)  # the same bytes again
    assert not state.on_attitude(attitude(1010, seq=7), 1.013)  # decoded anew
    again = position(1000)
    assert not state.on_local_position(again, 1.02)
    assert state.rejections[DUPLICATE] == 3
    assert state.attitude.arrival == 1.01  # the first copy's arrival: its age is honest


def test_the_same_time_with_new_values_is_a_new_sample() -> None:
    """MAVSDK's positions carry the newest ATTITUDE stamp (link/mavsdk/messages.py): two
    different positions may share it, and the newer values must be taken."""
    state = _assembler()
    assert state.on_local_position(position(1000, 1.5, 2.0, -0.6, 0.0, 0.0, 0.0), 1.01)
    assert state.position.values[0] == 1.5 and state.rejected == 0


def test_time_going_backwards_a_little_is_a_reordered_packet() -> None:
    state = _assembler()
    assert state.on_attitude(attitude(1500), 1.5)
    assert not state.on_attitude(attitude(1490), 1.51)
    assert not state.on_local_position(position(600), 1.52)  # 0.4 s back: still reordering
    assert state.rejections[OUT_OF_ORDER] == 2 and state.reboots == 0
    assert state.attitude.time_boot_ms == 1500


def test_a_reboot_resets_the_held_samples_and_is_counted() -> None:
    """time_boot_ms falling by more than samples.reboot_time_drop_s: a new time base.
    Both held samples are dropped (no state until both arrive again), the new sample is
    taken, and what follows on the new time base is taken too: never "time going
    backwards forever"."""
    state = StateAssembler(1, LIMITS, target_component=1)
    for k in range(50):
        t = 60_000 + 10 * k
        assert state.on_attitude(attitude(t), t / 1000)
        assert state.on_local_position(position(t), t / 1000)
    assert state.on_attitude(attitude(120), 61.0)
    assert state.reboots == 1
    assert state.position is None and not state.complete
    with pytest.raises(RuntimeError):
        state.vehicle_state()
    assert state.on_local_position(position(125), 61.01)
    assert state.on_attitude(attitude(130), 61.02)
    assert state.complete and state.rejected == 0 and state.reboots == 1


def test_a_drop_below_the_configured_reboot_threshold_is_not_a_reboot() -> None:
    state = StateAssembler(1, LIMITS, target_component=1)
    assert state.on_attitude(attitude(5000), 5.0)
    drop_ms = int(LIMITS.reboot_time_drop_s * 1000)
    assert not state.on_attitude(attitude(5000 - drop_ms), 5.01)
    assert state.on_attitude(attitude(5000 - drop_ms - 1), 5.02)
    assert state.reboots == 1


def test_a_second_system_and_a_foreign_component_are_refused() -> None:
    state = _assembler()
    held = state.vehicle_state()
    assert not state.on_attitude(attitude(1010, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, system=2), 1.01)
    assert not state.on_local_position(position(1010, 9.0, 9.0, -9.0, 1, 1, 1, system=2), 1.01)
    assert not state.on_attitude(attitude(1020, component=191), 1.02)  # a companion computer
    assert state.vehicle_state() == held
    assert state.rejections[FOREIGN_SYSTEM] == 3


# --- in flight -------------------------------------------------------------------------


class BadSamples:
    """Between mavdq's endpoint and the in-process mock: once the vehicle has been armed
    a second, the genuine telemetry gets company. After every Nth ATTITUDE: a NaN copy,
    a copy from system 2, a replay of the one before (reordered), the same packet again
    6 ms later (duplicated: a whole half-period, so an undetected duplicate would tick
    the loop again); after every Nth LOCAL_POSITION_NED: a copy 20 km away."""

    EVERY = 10

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.receiver: Any = None
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.intruder = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
        self.armed_at: float | None = None
        self.count = {"ATTITUDE": 0, "LOCAL_POSITION_NED": 0}
        self.injected = {"nan": 0, "foreign": 0, "replay": 0, "duplicate": 0, "far": 0}
        self.previous: Any = None
        inner.set_receiver(self._from_mock)

    def send(self, data: bytes) -> None:
        self.inner.send(data)

    def set_receiver(self, callback: Any) -> None:
        self.receiver = callback

    def close(self) -> None:
        self.inner.close()

    def _deliver(self, data: bytes) -> None:
        if self.receiver is not None:
            self.receiver(data)

    def _from_mock(self, data: bytes) -> None:
        self._deliver(data)
        loop = asyncio.get_running_loop()
        for msg in self.parser.parse_buffer(data) or []:
            kind = msg.get_type()
            if (
                kind == "HEARTBEAT"
                and self.armed_at is None
                and msg.get_srcSystem() == 1
                and msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            ):
                self.armed_at = loop.time()
            if kind not in self.count or self.armed_at is None:
                continue
            if loop.time() < self.armed_at + 1.0:
                continue
            self.count[kind] += 1
            if self.count[kind] % self.EVERY:
                if kind == "ATTITUDE":
                    self.previous = msg
                continue
            if kind == "ATTITUDE":
                self._attitude_faults(msg, data, loop)
            else:
                far = mavlink.MAVLink_local_position_ned_message(
                    msg.time_boot_ms, 20_000.0, msg.y, msg.z, msg.vx, msg.vy, msg.vz
                )
                self._deliver(far.pack(self.autopilot))
                self.injected["far"] += 1

    def _attitude_faults(self, msg: Any, data: bytes, loop: asyncio.AbstractEventLoop) -> None:
        t = msg.time_boot_ms
        nan = mavlink.MAVLink_attitude_message(t, math.nan, *_attitude_values(msg)[1:])
        self._deliver(nan.pack(self.autopilot))
        wild = mavlink.MAVLink_attitude_message(t + 1, 1.0, -1.0, 2.0, 5.0, 5.0, 5.0)
        self._deliver(wild.pack(self.intruder))
        self.injected["nan"] += 1
        self.injected["foreign"] += 1
        if self.previous is not None:
            self._deliver(bytes(self.previous.get_msgbuf()))  # older than the one held
            self.injected["replay"] += 1
        if len(data) == len(msg.get_msgbuf()):  # the datagram is this packet alone
            loop.call_later(0.006, self._deliver, data)
            self.injected["duplicate"] += 1


def _attitude_values(msg: Any) -> tuple[float, ...]:
    return (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)


def _hover_plan(tmp_path: Path, name: str) -> FlightPlan:
    mission = {
        "name": "hover_short",
        "config": str(REPO / "configs/x650.yaml"),
        "takeoff": {"height_m": 0.6, "duration_s": 2.0, "settle_s": 1.0},
        "phases": [
            {
                "kind": "hover",
                "at": {"north": 0.0, "east": 0.0, "height": 0.6},
                "duration_s": 4.0,
                "settle_s": 1.5,
            }
        ],
        "criteria": {"steady_max_abs": {"x": 0.15, "y": 0.10, "z": 0.05, "yaw_deg": 2.0}},
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(mission))
    return FlightPlan(
        mission=load_mission(path),
        mission_path=str(path),
        config=X650,
        config_path=str(REPO / "configs/x650.yaml"),
        log_dir=tmp_path / name,
        arm_allowed=True,
        builtin_mock=True,
    )


class _Quiet:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def status(self, text: str) -> None:
        self.lines.append(text)

    def progress(self, *args: object) -> None:
        pass


def test_bad_samples_in_flight_are_refused_counted_and_listed(tmp_path: Path) -> None:
    clean = fly(_hover_plan(tmp_path, "clean"), LinkChoice(url=None), _Quiet()).report
    links: list[BadSamples] = []

    def wrap(inner: Any) -> BadSamples:
        links.append(BadSamples(inner))
        return links[-1]

    ui = _Quiet()
    outcome = fly(_hover_plan(tmp_path, "dirty"), LinkChoice(url=None, mock_link=wrap), ui)
    report = outcome.report
    injected = links[0].injected
    assert min(injected.values()) >= 20, injected

    # Each refusal is counted by reason, at least as often as it was injected ...
    rejected = report["samples"]["rejected"]
    assert rejected["non-finite"] >= injected["nan"]
    assert rejected["absurd"] >= injected["far"]
    assert rejected["foreign system"] >= injected["foreign"]
    assert rejected["out of order"] >= injected["replay"]
    assert rejected["duplicate"] >= injected["duplicate"]
    assert report["samples"]["reboots"] == 0
    # ... the ones that say something is wrong are failsafes, the lossy link's are not.
    assert sorted(report["failsafes"]) == sorted(SAMPLE_FAILSAFES.values())
    assert any("dropping duplicate samples" in line for line in ui.lines)

    # Never fed to the controller: the flight is the clean one, tick for tick.
    assert report["criteria_missed"] == []
    assert report["loop"]["ticks"] == clean["loop"]["ticks"]
    assert report["axes"] == clean["axes"]  # lockstep: bit for bit
    with (outcome.log_dir / "flight.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == report["loop"]["ticks"]
    flown = [row for row in rows if row["phase"] != "idle"]
    assert flown
    for row in flown:
        values = [float(row[k]) for k in (*STATE_COLUMNS, "sp_p", "sp_q", "sp_r", "sp_thrust")]
        assert all(math.isfinite(v) and abs(v) < 1000.0 for v in values), row


STATE_COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r")


# --- the loop never sends what it should not ---------------------------------------------


async def _flying_loop(reference: Any) -> tuple[Any, StateAssembler, list]:
    from mavdq.control.decoupled import DecoupledController
    from mavdq.service.loop import ControlLoop

    state = StateAssembler(1, LIMITS, target_component=1)
    sent: list = []
    loop = ControlLoop(
        DecoupledController(X650),
        state,
        sent.append,
        telemetry_timeout_s=X650.failsafe.telemetry_timeout_s,
    )
    now = asyncio.get_running_loop().time
    loop.on_local_position(position(60_000, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0), now())
    loop.on_attitude(attitude(60_000, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), now())
    loop.fly(reference)
    loop.start()
    await _until(lambda: loop.stats.ticks >= 1, "a deadline tick on the fresh state")
    return loop, state, sent


async def _until(condition: Any, what: str, timeout_s: float = 5.0) -> None:
    """Wait on the real event loop for what the loop itself counts (a loaded machine may be
    slow to run its timers); the timeout only guards a hang."""
    end = asyncio.get_running_loop().time() + timeout_s
    while not condition():
        if asyncio.get_running_loop().time() > end:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        await asyncio.sleep(0.002)


@pytest.mark.realtime
async def test_a_reboot_seen_on_the_position_first_levels_at_the_thrust_that_hovered() -> None:
    """The reboot drops the held ATTITUDE too: until one arrives on the new time base the
    loop has no attitude, and it must level at the thrust that hovered, not send idle's
    zero thrust."""
    from mavdq.control.types import RateSetpoint, Reference

    here = Reference(position=(0.0, 0.0, -1.0))
    loop, state, sent = await _flying_loop(lambda t: ("hold", here))
    try:
        assert sent and isinstance(sent[-1], RateSetpoint) and loop.stats.stale_ticks == 0
        now = asyncio.get_running_loop().time()
        loop.on_local_position(position(150, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0), now)
        assert state.reboots == 1 and state.attitude is None
        before = len(sent)
        await _until(lambda: len(sent) >= before + 3, "the deadline timer to keep ticking")
        after = sent[before:]
        assert after, "the deadline timer kept ticking"
        hovers = X650.channels.z.model.hover_thrust + loop.controller.height_limit_shift
        assert all(sp.thrust == pytest.approx(hovers) for sp in after), after
        assert all(sp.body_rates == (0.0, 0.0, 0.0) for sp in after), after
    finally:
        loop.stop()


@pytest.mark.realtime
async def test_a_reference_the_controller_refuses_is_never_sent() -> None:
    from mavdq.control.types import Reference

    here, bad = Reference(position=(0.0, 0.0, -1.0)), Reference(position=(math.nan, 0.0, -1.0))
    loop, _, sent = await _flying_loop(lambda t: ("hold", bad if t > 0.0 else here))
    try:
        await _until(lambda: loop.stats.refused_ticks >= 2, "two refused ticks")
        values = [v for sp in sent for v in (*sp.body_rates, sp.thrust)]
        assert values and all(math.isfinite(v) for v in values)
        hovers = X650.channels.z.model.hover_thrust + loop.controller.height_limit_shift
        assert sent[-1].thrust == pytest.approx(hovers)  # level, at the thrust that hovered
    finally:
        loop.stop()
