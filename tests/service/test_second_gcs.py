"""What a companion computer meets: a second member on the link, in lockstep on the mock.

A real link is shared. QGroundControl (system 255, component 190, as mavdq itself) or a
companion computer under the vehicle's own system id (component 191) sends HEARTBEATs
with no mode in them (MAV_TYPE_GCS / MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID;
QGroundControl packs MAV_MODE_MANUAL_ARMED as base_mode), asks for its own stream rates
with MAV_CMD_SET_MESSAGE_INTERVAL, which the autopilot applies to the whole link, and may
switch the mode. :class:`SharedLink` puts such a member on the built-in mock's link, as a
router would: its HEARTBEATs reach the autopilot and mavdq, its commands the autopilot
alone, and the autopilot's answers (to whichever member asked) come down the one pipe.
"""

from __future__ import annotations

import asyncio
import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import all as mavlink

from lockstep_harness import X650, fly_lockstep, write_mock_config, write_short_hover
from mavdq.config import load_controller_config
from mavdq.link.transport import Receiver, Transport
from mavdq.mission import load_mission
from mavdq.service.flight import FlightPlan
from mavdq.service.link_watch import LinkWatch
from mavdq.service.runner import LinkChoice, fly
from mavdq.sim.autopilot import build_autopilot
from mavdq.sim.autopilot.config import Flavour
from mavdq.sim.faults import message_id

CONFIG = load_controller_config(X650)
RATE_HZ = CONFIG.loop_rate_hz
STREAMS = CONFIG.link.streams
QGC_RATE_HZ = 4.0
"""what the other ground station asks ATTITUDE and LOCAL_POSITION_NED down to"""
LOWER_AT_S = 3.0
"""after arming: the 2 s take-off is over, the vehicle hovers under mavdq"""
HOVER_S = 5.0
MEMBER_HEARTBEAT_S = 1.0  # MAVLink heartbeat protocol: 1 Hz
PX4_HOLD_MAIN, PX4_HOLD_SUB = 4, 3  # AUTO.LOITER (px4_custom_mode.h)
STREAM_IDS = (mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED)


@dataclass(frozen=True)
class Member:
    """Another member of the link and the HEARTBEAT it sends."""

    name: str
    system: int
    component: int
    mav_type: int


QGC = Member("QGroundControl", 255, mavlink.MAV_COMP_ID_MISSIONPLANNER, mavlink.MAV_TYPE_GCS)
COMPANION = Member(
    "companion on the vehicle's system id",
    1,
    mavlink.MAV_COMP_ID_ONBOARD_COMPUTER,
    mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
)
MEMBERS = [pytest.param(QGC, id="qgc-255"), pytest.param(COMPANION, id="companion-1-191")]

Action = Callable[["SharedLink", float], None]


class SharedLink:
    """The mock's in-process link with ``member`` on it too.

    ``script`` runs at virtual times counted from the autopilot's first armed HEARTBEAT:
    ``[(seconds_after_arming, action(link, now))]``. What mavdq sends is kept
    (``commands``: time, command, param1 of each COMMAND_LONG; ``setpoints``: times).
    """

    def __init__(self, inner: Transport, member: Member, script: list[tuple[float, Action]]):
        self.inner = inner
        self.member = member
        self.script = script
        self.mav = mavlink.MAVLink(None, srcSystem=member.system, srcComponent=member.component)
        self._down = mavlink.MAVLink(None)
        self._up = mavlink.MAVLink(None)
        for parser in (self._down, self._up):
            parser.robust_parsing = True
        self._receiver: Receiver = lambda data: None
        self._loop = asyncio.get_running_loop()
        self._beat_handle: asyncio.TimerHandle | None = self._loop.call_soon(self._beat)
        self.armed_at: float | None = None
        self.autopilot_heartbeats_dropped = False
        self.cut_until = -math.inf
        """the vehicle's radio is gone until then: nothing between mavdq and the autopilot"""
        self.autopilot_heartbeats = 0
        """delivered to mavdq"""
        self.member_heartbeats = 0
        self.member_beat_first = False
        """the member's first HEARTBEAT reached mavdq before any of the autopilot's"""
        self.commands: list[tuple[float, int, float]] = []
        self.sources: set[tuple[int, int]] = set()
        """the (system, component) mavdq's COMMAND_LONGs came from"""
        self.heartbeat_types: set[int] = set()
        """the MAV_TYPE of mavdq's HEARTBEATs"""
        self.setpoints: list[float] = []
        self.events: dict[str, float] = {}
        inner.set_receiver(self._on_bytes)

    # --- the Transport mavdq sees ------------------------------------------------------

    def send(self, data: bytes) -> None:
        kind = message_id(data)
        if kind == mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
            self.setpoints.append(self._loop.time())
        elif kind == mavlink.MAVLINK_MSG_ID_COMMAND_LONG:
            for msg in self._up.parse_buffer(data) or ():
                if msg.get_type() == "COMMAND_LONG":
                    self.commands.append((self._loop.time(), msg.command, msg.param1))
                    self.sources.add((msg.get_srcSystem(), msg.get_srcComponent()))
        elif kind == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            for msg in self._up.parse_buffer(data) or ():
                if msg.get_type() == "HEARTBEAT":
                    self.heartbeat_types.add(msg.type)
        if self._loop.time() < self.cut_until:
            return
        self.inner.send(data)

    def set_receiver(self, callback: Receiver) -> None:
        self._receiver = callback

    def close(self) -> None:
        if self._beat_handle is not None:
            self._beat_handle.cancel()
            self._beat_handle = None
        self.inner.close()

    # --- the member --------------------------------------------------------------------

    def _beat(self) -> None:
        beat = mavlink.MAVLink_heartbeat_message(
            self.member.mav_type,
            mavlink.MAV_AUTOPILOT_INVALID,
            mavlink.MAV_MODE_MANUAL_ARMED,
            0,
            mavlink.MAV_STATE_ACTIVE,
            3,
        ).pack(self.mav)
        self.inner.send(beat)  # to the autopilot...
        self._receiver(beat)  # ...and to mavdq: a router forwards a broadcast to every end
        if self.member_heartbeats == 0:
            self.member_beat_first = self.autopilot_heartbeats == 0
        self.member_heartbeats += 1
        self._beat_handle = self._loop.call_later(MEMBER_HEARTBEAT_S, self._beat)

    def command(self, command: int, *params: float) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.inner.send(mavlink.MAVLink_command_long_message(1, 1, command, 0, *p).pack(self.mav))

    def _on_bytes(self, data: bytes) -> None:
        if self._loop.time() < self.cut_until:
            return
        if message_id(data) == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            for msg in self._down.parse_buffer(data) or ():
                if msg.get_srcSystem() == 1 and msg.get_srcComponent() == 1:
                    self._on_autopilot_heartbeat(msg)
                    if self.autopilot_heartbeats_dropped:
                        return
                    self.autopilot_heartbeats += 1
        self._receiver(data)

    def _on_autopilot_heartbeat(self, msg: Any) -> None:
        if self.armed_at is not None or not msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            return
        self.armed_at = self._loop.time()
        for after, action in self.script:
            self._loop.call_at(self.armed_at + after, lambda a=action: a(self, self._loop.time()))

    # --- what mavdq sent -----------------------------------------------------------------

    def interval_requests(self, after: float = -math.inf) -> list[tuple[float, int]]:
        """mavdq's MAV_CMD_SET_MESSAGE_INTERVAL after ``after``: (time, message id)."""
        return [
            (t, int(p1))
            for t, command, p1 in self.commands
            if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and t > after
        ]


# --- what the member does ------------------------------------------------------------------


def lower_streams(hz: float) -> Action:
    """QGroundControl's own rates: MAV_CMD_SET_MESSAGE_INTERVAL for both control streams."""

    def action(link: SharedLink, now: float) -> None:
        link.events.setdefault("lowered", now)
        for msg_id in STREAM_IDS:
            link.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    return action


def switch_to_hold(link: SharedLink, now: float) -> None:
    link.events["switched"] = now
    link.command(
        mavlink.MAV_CMD_DO_SET_MODE,
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        PX4_HOLD_MAIN,
        PX4_HOLD_SUB,
    )


def cut_the_vehicle_radio(seconds: float) -> Action:
    """The vehicle's radio goes quiet both ways; the member, on the ground side of the
    router, goes on beating to mavdq."""

    def action(link: SharedLink, now: float) -> None:
        link.events["cut"] = now
        link.cut_until = now + seconds

    return action


def stop_member_heartbeats(link: SharedLink, now: float) -> None:
    """The member goes (its radio, its laptop): no more HEARTBEATs from it."""
    link.events["member_gone"] = now
    if link._beat_handle is not None:
        link._beat_handle.cancel()
        link._beat_handle = None


def silence_autopilot_heartbeats(link: SharedLink, now: float) -> None:
    """The autopilot's HEARTBEATs stop reaching mavdq; the member's keep coming."""
    link.events["silenced"] = now
    link.autopilot_heartbeats_dropped = True


# --- flying --------------------------------------------------------------------------------


class _Said:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def status(self, text: str) -> None:
        self.lines.append(text)

    def progress(self, *_args: object) -> None:
        pass


@dataclass
class Flown:
    report: dict[str, Any]
    link: SharedLink
    said: list[str]
    autopilot: Any
    """the mock autopilot after the flight"""


def _fly(
    tmp_path: Path,
    member: Member,
    script: list[tuple[float, Action]],
    *,
    hover_s: float = HOVER_S,
    name: str = "flight",
    flavour: Flavour = "px4",
    resume: bool = False,
    source: tuple[int, int] | None = None,
    mock_config: Path | None = None,
) -> Flown:
    mission_path = write_short_hover(tmp_path, hover_s=hover_s)
    plan = FlightPlan(
        mission=load_mission(mission_path),
        mission_path=str(mission_path),
        config=CONFIG,
        config_path=str(X650),
        log_dir=tmp_path / name,
        arm_allowed=True,
        builtin_mock=True,
        set_params=True,  # ArduPilot's GUID_OPTIONS and GUID_TIMEOUT
        resume=resume,
    )
    links: list[SharedLink] = []

    def wrap(inner: Transport) -> Transport:
        links.append(SharedLink(inner, member, script))
        return links[-1]

    said = _Said()
    system, component = source if source is not None else (None, None)
    builder = None
    if mock_config is not None:
        config = mock_config
        builder = lambda: build_autopilot(flavour, autopilot_config=config)  # noqa: E731
    link_choice = LinkChoice(
        url=None,
        mock_autopilot=flavour,
        mock_link=wrap,
        source_system=system,
        source_component=component,
        mock_builder=builder,
    )
    outcome = fly(plan, link_choice, said)
    (link,) = links
    assert link.armed_at is not None, "the flight never armed"
    autopilot = link.inner.mock.autopilot  # type: ignore[attr-defined]
    return Flown(outcome.report, link, said.lines, autopilot)


def _takeovers(report: dict[str, Any]) -> list[str]:
    return [f for f in report["failsafes"] if "takeover" in f]


# --- the tests -----------------------------------------------------------------------------


def test_the_mock_lowers_its_streams_for_the_whole_link_when_another_member_asks(
    tmp_path: Path,
) -> None:
    """Without mavdq's re-assert this is what it would fly on: 4 Hz telemetry."""
    seen: dict[str, float] = {}

    def look(link: SharedLink, now: float) -> None:
        rates = link.inner.mock.autopilot.describe_stream_rates()  # type: ignore[attr-defined]
        seen.update({name: rates[name] for name in ("ATTITUDE", "LOCAL_POSITION_NED")})

    script = [(LOWER_AT_S, lower_streams(QGC_RATE_HZ)), (LOWER_AT_S + 0.01, look)]
    flown = _fly(tmp_path, QGC, script)
    assert seen == {"ATTITUDE": QGC_RATE_HZ, "LOCAL_POSITION_NED": QGC_RATE_HZ}
    final = flown.autopilot.describe_stream_rates()
    assert final["ATTITUDE"] == final["LOCAL_POSITION_NED"] == RATE_HZ  # mavdq's, re-asserted


@pytest.mark.parametrize(
    ("flavour", "member"),
    [
        pytest.param("px4", QGC, id="px4-qgc-255"),
        pytest.param("px4", COMPANION, id="px4-companion-1-191"),
        # ArduPilot streams only what was asked for: nothing else shows the autopilot
        # sending on, so mavdq asks for a HEARTBEAT to tell a lowered rate from a loss
        pytest.param("ardupilot", QGC, id="ardupilot-qgc-255"),
    ],
)
def test_rates_lowered_by_another_member_are_reasserted_and_the_flight_passes(
    tmp_path: Path, flavour: Flavour, member: Member
) -> None:
    baseline = _fly(tmp_path, member, [], name="baseline", flavour=flavour)
    flown = _fly(tmp_path, member, [(LOWER_AT_S, lower_streams(QGC_RATE_HZ))], flavour=flavour)
    report, link = flown.report, flown.link
    assert report["passed"], (report["failsafes"], report.get("criteria_missed"))
    assert report["failsafes"] == []
    # Re-asserted once, early enough to beat the stale-telemetry failsafe (0.2 s).
    assert report["link"]["rate_reasserts"] == 1, report["link"]
    assert report["link"]["rate_reassert_failures"] == 0
    assert baseline.report["link"]["rate_reasserts"] == 0
    lowered = link.events["lowered"]
    asked = link.interval_requests(after=lowered)
    assert [msg_id for _, msg_id in asked] == list(STREAM_IDS), asked
    silent_s = STREAMS.silence_share * CONFIG.failsafe.telemetry_timeout_s
    assert silent_s <= asked[0][0] - lowered < CONFIG.failsafe.telemetry_timeout_s
    warnings = [line for line in flown.said if line.startswith("warning: ")]
    assert len(warnings) == 1 and "another ground station may have lowered" in warnings[0]
    assert "ATTITUDE silent" in warnings[0], warnings
    # The loop kept its rate: a handful of late ticks over the silence, nothing stale.
    loop, calm = report["loop"], baseline.report["loop"]
    assert loop["stale_ticks"] == 0
    assert loop["achieved_rate_hz"] == pytest.approx(RATE_HZ, rel=0.01)
    assert abs(loop["ticks"] - calm["ticks"]) <= 0.01 * calm["ticks"], (loop, calm)
    silence_ticks = math.ceil(CONFIG.failsafe.telemetry_timeout_s * RATE_HZ)
    assert loop["late_ticks"] - calm["late_ticks"] <= silence_ticks, (loop, calm)
    assert flown.autopilot.describe_stream_rates()["ATTITUDE"] == RATE_HZ
    # The member's HEARTBEATs reached mavdq (the first before the autopilot's) and never
    # counted as the autopilot's.
    assert link.member_beat_first and f"connected: {flavour} system 1" in flown.said
    assert link.member_heartbeats >= HOVER_S
    assert report["link_watch"]["heartbeats"] <= link.autopilot_heartbeats
    assert _takeovers(report) == []


def test_a_member_that_keeps_lowering_the_rates_is_answered_at_most_once_a_period(
    tmp_path: Path,
) -> None:
    """A ground station that fights back: mavdq asks again, but never more often than
    ``link.streams.reassert_period_s``."""
    every_s, until_s = 0.3, LOWER_AT_S + HOVER_S - 0.5
    script = [
        (LOWER_AT_S + i * every_s, lower_streams(QGC_RATE_HZ))
        for i in range(int((until_s - LOWER_AT_S) / every_s))
    ]
    flown = _fly(tmp_path, QGC, script)
    link, report = flown.link, flown.report
    asked = link.interval_requests(link.events["lowered"])
    firsts = [t for t, msg_id in asked if msg_id == STREAM_IDS[0]]
    assert report["link"]["rate_reasserts"] == len(firsts) >= 2
    assert all(b - a >= STREAMS.reassert_period_s - 1e-6 for a, b in itertools.pairwise(firsts))
    span = link.setpoints[-1] - link.events["lowered"]
    assert len(firsts) <= math.floor(span / STREAMS.reassert_period_s) + 1


def test_a_moderate_lowering_is_caught_by_the_rate_over_a_period(tmp_path: Path) -> None:
    """20 Hz never leaves a stream silent long enough; the rate over
    ``reassert_period_s`` shows it, and the streams are asked for again after one period."""
    flown = _fly(tmp_path, QGC, [(LOWER_AT_S, lower_streams(20.0))])
    report, link = flown.report, flown.link
    assert report["passed"] and report["failsafes"] == []
    assert report["link"]["rate_reasserts"] == 1
    asked = link.interval_requests(link.events["lowered"])
    waited = asked[0][0] - link.events["lowered"]
    assert waited <= 2 * STREAMS.reassert_period_s + 0.05, waited
    (warning,) = [line for line in flown.said if line.startswith("warning: ")]
    assert "ATTITUDE at " in warning and f"over {STREAMS.reassert_period_s:.1f} s" in warning
    assert flown.autopilot.describe_stream_rates()["ATTITUDE"] == RATE_HZ


@pytest.mark.parametrize("member", MEMBERS)
def test_autopilot_heartbeat_loss_fires_while_the_member_keeps_beating(
    tmp_path: Path, member: Member
) -> None:
    flown = _fly(tmp_path, member, [(LOWER_AT_S, silence_autopilot_heartbeats)], hover_s=8.0)
    report, link = flown.report, flown.link
    loss = CONFIG.failsafe.link_loss_s
    assert f"no HEARTBEAT from the autopilot for {loss:g} s" in " ".join(report["failsafes"])
    assert _takeovers(report) == [], report["failsafes"]
    assert report["link_watch"]["losses"] == 1
    assert not report["passed"]
    beats_after = link.member_heartbeats
    assert beats_after >= LOWER_AT_S + loss  # the member went on beating all along
    # Commanding stopped at the loss, link_loss_s after the autopilot's last HEARTBEAT.
    stopped = link.setpoints[-1] - link.events["silenced"]
    assert loss - 1.0 <= stopped <= loss + 0.05, stopped


def test_a_radio_loss_is_a_link_loss_while_the_member_keeps_beating(tmp_path: Path) -> None:
    """QGroundControl behind the same router is still heard when the vehicle's radio is
    gone: that is no sign of the autopilot. Stale telemetry with the autopilot silent is a
    link loss, not a reason to land (which would end the flight before --resume could
    fly it on)."""
    flown = _fly(tmp_path, QGC, [(LOWER_AT_S, cut_the_vehicle_radio(5.0))], resume=True)
    report = flown.report
    assert flown.link.member_heartbeats >= LOWER_AT_S + 5.0  # beating all along
    assert any("a link loss, not landing" in f for f in report["failsafes"]), report["failsafes"]
    assert not any("stale for more than" in f for f in report["failsafes"]), report["failsafes"]
    assert report["link_watch"]["losses"] == 1 and report["link_watch"]["resumes"] == 1
    assert "mission not completed" not in report["criteria_missed"]


@pytest.mark.parametrize(
    "stream_hz",  # (tests/service/test_loop.py holds the rule at every rate, cheaply)
    [
        pytest.param(150.0, marks=pytest.mark.slow),
        pytest.param(200.0, marks=pytest.mark.slow),
        300.0,
    ],
)
def test_a_faster_stream_than_asked_for_still_ticks_at_the_loop_rate(
    tmp_path: Path, stream_hz: float
) -> None:
    """The member asks for ATTITUDE faster than mavdq's loop: the controllers are
    discretised for the loop's period, so the loop must keep to it (at 300 Hz a tick on
    every sample half a period after the last ticked at 150 Hz)."""

    def raise_attitude(link: SharedLink, now: float) -> None:
        link.events["raised"] = now
        link.command(
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, 1e6 / stream_hz
        )

    flown = _fly(tmp_path, QGC, [(LOWER_AT_S, raise_attitude)], hover_s=8.0)
    assert flown.autopilot.describe_stream_rates()["ATTITUDE"] == pytest.approx(stream_hz)
    raised = flown.link.events["raised"]
    ticks = [t for t in flown.link.setpoints if t > raised + 0.5]
    window = ticks[-1] - ticks[0]
    assert window > 4.0
    rate = (len(ticks) - 1) / window
    assert rate == pytest.approx(RATE_HZ, rel=0.02), rate
    spacing = sorted(b - a for a, b in itertools.pairwise(ticks))
    assert spacing[0] >= 0.5 / RATE_HZ - 1e-6  # never two ticks within half a period
    assert flown.report["passed"], flown.report["criteria_missed"]


def test_a_mode_switched_by_the_member_is_a_takeover_and_nothing_follows_it(
    tmp_path: Path,
) -> None:
    """Rates lowered, then the mode switched: the takeover acts as before, and no rate
    request follows it (mavdq no longer flies the vehicle)."""
    flown = _fly(
        tmp_path,
        QGC,
        [(LOWER_AT_S, lower_streams(QGC_RATE_HZ)), (LOWER_AT_S + 0.05, switch_to_hold)],
    )
    report, link = flown.report, flown.link
    assert report["failsafes"] == [
        "pilot takeover: autopilot switched to AUTO.LOITER; mavdq stopped sending setpoints"
    ]
    switched = link.events["switched"]
    assert link.setpoints[-1] - switched <= 0.05  # CURRENT_MODE comes at once, at 4 Hz or not
    assert [c for c in link.commands if c[0] > switched] == []
    assert report["link"]["rate_reasserts"] == 0


def test_a_lossy_link_is_not_taken_for_a_lowered_rate(tmp_path: Path) -> None:
    """30 % loss each way: the sequence numbers say the link, not the autopilot, lost
    the samples, so nothing is re-asserted."""
    flown = fly_lockstep(write_short_hover(tmp_path, hover_s=HOVER_S), 0.3, 1, tmp_path / "log")
    assert flown.outcome is not None, flown.refusal
    assert flown.outcome.report["link"]["rate_reasserts"] == 0
    assert not any(line.startswith("warning: ") and "lowered" in line for line in flown.said)


def test_the_link_watch_takes_no_member_heartbeat_for_the_autopilot_s() -> None:
    """Not even one under the autopilot's own system and component ids: a HEARTBEAT with
    no autopilot in it neither re-arms the watchdog nor reads as a disarm."""

    def beat(mav_type: int, autopilot: int, base_mode: int) -> Any:
        framer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        data = mavlink.MAVLink_heartbeat_message(
            mav_type, autopilot, base_mode, 0, mavlink.MAV_STATE_ACTIVE, 3
        ).pack(framer)
        (msg,) = mavlink.MAVLink(None).parse_buffer(data)
        return msg

    async def watch() -> tuple[int, int, list[str]]:
        tripped: list[str] = []
        watch = LinkWatch(
            1,
            1,
            link_loss_s=CONFIG.failsafe.link_loss_s,
            reboot_drop_s=CONFIG.samples.reboot_time_drop_s,
            on_lost=tripped.append,
            commanding=lambda: True,
        )
        watch.start()
        now = asyncio.get_running_loop().time()
        for member in (QGC, COMPANION):
            watch.on_heartbeat(beat(member.mav_type, mavlink.MAV_AUTOPILOT_INVALID, 0), now)
        watch.on_heartbeat(beat(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_PX4, 0), now)
        counted = watch.stats.heartbeats
        armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        watch.on_heartbeat(beat(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, armed), now)
        watch.stop()
        return counted, watch.stats.heartbeats, tripped

    counted, with_autopilot, tripped = asyncio.run(watch())
    assert (counted, with_autopilot, tripped) == (0, 1, [])


def test_re_asserting_stops_once_it_keeps_failing(tmp_path: Path) -> None:
    """A member that lowers the rates again after every re-assert, for longer than
    ``max_fruitless_reasserts`` periods: mavdq stops asking and says so once."""
    hover_s = STREAMS.max_fruitless_reasserts * STREAMS.reassert_period_s + 4.0
    every_s, until_s = 0.3, LOWER_AT_S + hover_s - 0.5
    script = [
        (LOWER_AT_S + i * every_s, lower_streams(QGC_RATE_HZ))
        for i in range(int((until_s - LOWER_AT_S) / every_s))
    ]
    flown = _fly(tmp_path, QGC, script, hover_s=hover_s)
    assert flown.report["link"]["rate_reasserts"] == STREAMS.max_fruitless_reasserts
    gave_up = [line for line in flown.said if "not asking again" in line]
    assert len(gave_up) == 1


def test_a_member_sending_as_mavdq_is_warned_of_and_an_id_of_its_own_clears_it(
    tmp_path: Path,
) -> None:
    """QGroundControl's 255/190 is mavdq's default too: each would take the autopilot's
    answers to the other for its own. The flight goes on (a caveat, not a no-go). The rule
    is the same on either autopilot (tests/service/test_source_identity.py flies
    ArduPilot's SYSID_ENFORCE)."""
    shared = _fly(tmp_path / "shared", QGC, [], hover_s=3.0)
    warned = [t for t in shared.said if t.startswith("preflight warning: MAVLink identity")]
    assert len(warned) == 1, shared.said
    assert "mavdq is system 255 component 190" in warned[0]
    assert "--source-system" in warned[0]
    assert shared.report["passed"], shared.report
    assert shared.link.sources == {(255, 190)}
    own = _fly(tmp_path / "own", QGC, [], hover_s=3.0, source=(1, 191))
    assert not [t for t in own.said if "MAVLink identity" in t], own.said
    assert own.report["passed"], own.report
    assert own.link.sources == {(1, 191)}  # and the autopilot answered it there
    # a companion's HEARTBEAT: PX4 does not take it for a ground station
    assert own.link.heartbeat_types == {mavlink.MAV_TYPE_ONBOARD_CONTROLLER}
    assert shared.link.heartbeat_types == {mavlink.MAV_TYPE_GCS}


def test_on_ardupilot_another_system_id_is_no_ground_station_whatever_it_beats_as(
    tmp_path: Path,
) -> None:
    """ArduPilot counts the HEARTBEATs of its ground station's system id alone (255 here,
    SYSID_MYGCS): mavdq at 254/190 beats as MAV_TYPE_GCS beside QGroundControl and hides
    nothing, so preflight does not warn (on PX4 it would: the test below)."""
    flown = _fly(tmp_path, QGC, [], hover_s=3.0, flavour="ardupilot", source=(254, 190))
    assert not [t for t in flown.said if "MAVLink identity" in t], flown.said
    assert flown.report["passed"], flown.report


def test_on_ardupilot_a_shared_system_id_that_is_not_sysid_mygcs_hides_nothing(
    tmp_path: Path,
) -> None:
    """With SYSID_MYGCS 254, ArduPilot's failsafe watches system 254: mavdq at 255/191 beside
    QGroundControl (255/190) keeps nothing alive, and preflight, which reads SYSID_MYGCS
    once it hears a ground station, does not warn. With 255 it does
    (ardupilot-gcs-system-id below)."""
    flown = _fly(
        tmp_path,
        QGC,
        [],
        hover_s=3.0,
        flavour="ardupilot",
        source=(255, 191),
        mock_config=write_mock_config(tmp_path, "ardupilot", params={"SYSID_MYGCS": 254}),
    )
    assert not [t for t in flown.said if "MAVLink identity" in t], flown.said
    assert flown.report["passed"], flown.report


def test_on_ardupilot_a_ground_station_id_that_cannot_be_read_keeps_the_warning(
    tmp_path: Path,
) -> None:
    """Reported as 4.7, the mock has no MAV_GCS_SYSID (it keeps 4.5's names here): preflight
    cannot tell whether the shared system id is the ground station's, so it warns, and
    says why it could not tell."""
    config = write_mock_config(tmp_path, "ardupilot", version=ARDUPILOT_4_7)
    flown = _fly(
        tmp_path, QGC, [], hover_s=3.0, flavour="ardupilot", source=(255, 191), mock_config=config
    )
    warned = [t for t in flown.said if t.startswith("preflight warning: MAVLink identity")]
    assert len(warned) == 1, flown.said
    assert "if it is its ground station's" in warned[0] and "MAV_GCS_SYSID" in warned[0]
    assert flown.report["passed"], flown.report


ARDUPILOT_4_7 = {"major": 4, "minor": 7, "patch": 0}


@pytest.mark.parametrize(("high", "warned"), [(255, True), (0, False)], ids=["range", "one-id"])
def test_on_ardupilot_4_7_a_ground_station_range_holding_mavdq_too_is_warned_of(
    tmp_path: Path, high: int, warned: bool
) -> None:
    """ArduPilot 4.7 (MAV_GCS_SYSID, MAV_GCS_SYSID_HI): with the range 250..255,
    QGroundControl at 250 and mavdq at its default 255 are both its ground station, so
    mavdq's HEARTBEATs keep the failsafe from seeing QGroundControl go. MAV_GCS_SYSID_HI
    0 leaves 250 alone, and nothing to warn of."""
    config = write_mock_config(
        tmp_path,
        "ardupilot",
        renamed={"SYSID_MYGCS": "MAV_GCS_SYSID", "SYSID_ENFORCE": "MAV_OPTIONS"},
        added={"MAV_GCS_SYSID_HI": ("INT16", high)},
        params={"MAV_GCS_SYSID": 250},
        version=ARDUPILOT_4_7,
    )
    qgc = dataclasses.replace(QGC, system=250)
    flown = _fly(tmp_path, qgc, [], hover_s=3.0, flavour="ardupilot", mock_config=config)
    said = [t for t in flown.said if t.startswith("preflight warning: MAVLink identity")]
    assert len(said) == int(warned), flown.said
    if warned:
        assert "systems 250..255 (MAV_GCS_SYSID..MAV_GCS_SYSID_HI)" in said[0], said
        assert "beside the ground station system 250" in said[0]
    assert flown.report["passed"], flown.report


GCS_LOSS_S = 5.0
"""PX4's COM_DL_LOSS_T (its least; default 10 s), ArduPilot's FS_GCS_TIMEOUT (its default)"""
GCS_LOSS_PARAMS: dict[str, dict[str, float]] = {
    "px4": {"NAV_DLL_ACT": 1, "COM_DL_LOSS_T": GCS_LOSS_S},  # Hold
    "ardupilot": {"FS_GCS_ENABLE": 5, "FS_GCS_TIMEOUT": GCS_LOSS_S},  # Land
}


@pytest.mark.parametrize(
    ("flavour", "source", "failsafe"),
    [
        pytest.param("px4", (1, 191), "AUTO.LOITER", id="px4-companion"),
        pytest.param("px4", (254, 190), None, id="px4-as-a-gcs"),
        pytest.param("ardupilot", (1, 191), "LAND", id="ardupilot-companion"),
        pytest.param("ardupilot", (255, 191), None, id="ardupilot-gcs-system-id"),
    ],
)
def test_as_a_companion_mavdq_leaves_the_autopilot_its_ground_station_loss_failsafe(
    tmp_path: Path, flavour: Flavour, source: tuple[int, int], failsafe: str | None
) -> None:
    """QGroundControl (255/190) goes 3 s into the hover. As a companion (the vehicle's system
    id, component 191) mavdq leaves the autopilot to see it go: PX4's NAV_DLL_ACT (Hold)
    and ArduPilot's FS_GCS_ENABLE (Land) take over after their timeouts, and mavdq reports
    it. Counted as a ground station (PX4: it beats as MAV_TYPE_GCS; ArduPilot: it has the
    ground station's system id), its own HEARTBEATs keep that link alive: no failsafe, and
    preflight warned of it."""
    flown = _fly(
        tmp_path,
        QGC,
        [(LOWER_AT_S, stop_member_heartbeats)],
        hover_s=LOWER_AT_S + GCS_LOSS_S + 4.0,
        flavour=flavour,
        source=source,
        mock_config=write_mock_config(tmp_path, flavour, params=GCS_LOSS_PARAMS[flavour]),
    )
    assert "member_gone" in flown.link.events
    warned = [t for t in flown.said if t.startswith("preflight warning: MAVLink identity")]
    taken = _takeovers(flown.report)
    if failsafe is not None:
        assert warned == [], warned
        assert taken and f"switched to {failsafe}" in taken[0], flown.report["failsafes"]
        assert not flown.report["passed"]
        return
    assert len(warned) == 1, flown.said
    assert "beside the ground station system 255 component 190" in warned[0]
    counted_by = "NAV_DLL_ACT" if flavour == "px4" else "FS_GCS_ENABLE"
    assert counted_by in warned[0] and "component 191" in warned[0]
    assert flown.report["failsafes"] == [], flown.report["failsafes"]
    assert flown.report["passed"], flown.report
