"""Faulty links between mavdq and the mock: loss, duplication, reordering, a
freeze, a cut, a reboot and a mode switched away, each ending in its specified state
with a complete flight log.

The fault model and the relay are tested first on their own; then the link-loss
decisions fly in lockstep on the in-process mock (virtual time: a 5 s cut costs
milliseconds); then each fault flies over real loopback sockets, ``mavdq
fly`` and ``mavdq sim`` as processes with :class:`~mavdq.sim.faults.FaultRelay` between
them.
"""

from __future__ import annotations

import asyncio
import itertools
import math
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest
from link_harness import (
    GCS2,
    PX4_HOLD,
    PX4_OFFBOARD,
    PX4_POSCTL,
    REPO,
    WATCHDOG_RESET,
    ScriptedLink,
    airborne,
    check_logs,
    command_long,
    csv_rows,
    flight_dir,
    from_mavdq,
    read_report,
    relayed_sim,
    start_fly,
    wait_for,
    write_config,
    write_hover,
)
from pymavlink.dialects.v20 import all as mavlink

from mavdq.config import load_controller_config
from mavdq.errors import UserError
from mavdq.mission import load_mission
from mavdq.service.flight import FlightPlan
from mavdq.service.runner import LinkChoice, fly
from mavdq.sim.faults import FaultModel, FaultProfile, FaultRelay, FaultyLink, message_id

HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
PX4_LAND = (4 << 16) | (6 << 24)


def _packet(msg_id: int, seq: int) -> bytes:
    """A MAVLink 2-shaped datagram: only the header matters to the fault model."""
    return bytes([0xFD, 1, 0, 0, seq & 0xFF, 1, 1, msg_id & 0xFF, msg_id >> 8, 0, 0, 0])


# --- the fault model -------------------------------------------------------------------


def test_loss_duplication_and_reordering_happen_at_their_rates() -> None:
    model = FaultModel(seed=7)
    model.set_profile(FaultProfile(loss=0.2, duplicate=0.1, reorder=0.1, reorder_delay_s=0.05))
    n = 4000
    routed = [model.route("down", _packet(ATTITUDE, i), i * 0.01) for i in range(n)]
    stats = model.stats["down"]
    assert stats.received == n
    assert abs(stats.lost / n - 0.2) < 0.03
    kept = n - stats.lost
    assert abs(stats.duplicated / kept - 0.1) < 0.03
    assert abs(stats.reordered / kept - 0.1) < 0.03
    assert stats.delivered == kept + stats.duplicated
    late = [out for i, out in enumerate(routed) if out and out[0][0] > i * 0.01]
    assert len(late) == stats.reordered and all(len(o) in (1, 2) for o in routed if o)
    assert model.stats["up"].received == 0  # the other direction saw nothing


def test_fates_are_seeded_per_message_stream_not_by_interleaving() -> None:
    def heartbeat_fates(other_packets_between: int) -> list[bool]:
        model = FaultModel(seed=3)
        model.set_profile(FaultProfile(loss=0.5))
        fates = []
        for i in range(200):
            fates.append(bool(model.route("down", _packet(HEARTBEAT, i), float(i))))
            for j in range(other_packets_between):
                model.route("down", _packet(ATTITUDE, j), float(i))
        return fates

    assert heartbeat_fates(0) == heartbeat_fates(7)  # same seed, other streams interleaved
    other = FaultModel(seed=4)
    other.set_profile(FaultProfile(loss=0.5))
    assert heartbeat_fates(0) != [bool(other.route("down", _packet(0, i), i)) for i in range(200)]


def test_a_freeze_holds_then_delivers_in_order_and_a_cut_drops() -> None:
    model = FaultModel()
    model.freeze(now=10.0, seconds=0.2, direction="down")
    held = [model.route("down", _packet(ATTITUDE, i), 10.0 + i * 0.01) for i in range(30)]
    assert model.stats["down"].frozen == 20  # 10.00 .. 10.19
    due = [out[0][0] for out in held[:21]]  # and the one arriving as it thaws
    assert all(10.2 <= t < 10.201 for t in due)  # all at the end of the freeze...
    assert due == sorted(due) and len(set(due)) == 21  # ...in arrival order
    assert all(out[0][0] == 10.0 + i * 0.01 for i, out in enumerate(held) if i >= 21)
    assert model.route("up", _packet(ATTITUDE, 0), 10.05)[0][0] == 10.05  # "down" only
    model.cut(now=20.0, seconds=5.0)
    assert model.route("up", _packet(HEARTBEAT, 0), 24.9) == []
    assert model.route("down", _packet(HEARTBEAT, 0), 25.0) != []
    assert model.stats["up"].cut == 1


class _ManualClockLoop(asyncio.SelectorEventLoop):
    """An event loop whose clock moves only when the test sets ``now``: a loop that is
    late is one whose clock has moved on before it ran the timers that fell due."""

    now = 0.0

    def time(self) -> float:
        return self.now


class _Wire:
    """The far side of a carrier: what it sent, and the way back in."""

    def __init__(self) -> None:
        self.sent: list[int] = []  # sequence numbers, in the order they left
        self.receiver = None

    def send(self, data: bytes) -> None:
        self.sent.append(data[4])

    def set_receiver(self, callback) -> None:
        self.receiver = callback

    def close(self) -> None:
        pass


def _relay_carrier(loop: asyncio.AbstractEventLoop):
    """A FaultRelay without sockets: ``arrive`` is a datagram the autopilot sent, read by
    the relay's loop; the client's side records what the relay sent on."""
    relay = FaultRelay(monitor=False)
    relay._loop = loop
    wire = _Wire()

    class Socket:
        def sendto(self, data: bytes, addr: object) -> None:
            wire.send(data)

    relay._client_side.connection_made(Socket())  # type: ignore[arg-type]
    relay._client_side.peer = ("client", 1)
    return relay.model, wire, lambda data: relay._autopilot_side.datagram_received(data, ("ap", 1))


def _link_carrier(loop: asyncio.AbstractEventLoop):
    """A FaultyLink: ``arrive`` is what its inner transport received from the autopilot."""
    inner, receiver = _Wire(), _Wire()
    link = FaultyLink(inner, FaultModel())  # type: ignore[arg-type]
    link.set_receiver(receiver.send)
    return link.model, receiver, inner.receiver


@pytest.mark.parametrize("carrier", [_relay_carrier, _link_carrier], ids=["relay", "link"])
def test_datagrams_after_a_freeze_queue_behind_the_held_ones_even_on_a_late_loop(
    carrier,
) -> None:
    """Frozen, then thawed by a loop that runs late: what arrives after the freeze waits
    behind the datagrams still held, so all of them leave in arrival order."""
    n, m = 10, 6
    loop = _ManualClockLoop()

    async def scenario() -> list[int]:
        model, wire, arrive = carrier(loop)
        stats = model.stats["down"]
        model.freeze(loop.time(), 0.5, "down")
        for seq in range(n):  # held by the freeze
            loop.now = seq * 0.01
            arrive(_packet(ATTITUDE, seq))
        await asyncio.sleep(0)
        assert wire.sent == [] and stats.frozen == n
        # The loop is late: its clock is past the thaw (and past every held one's due
        # time) before it has run their timers, and it reads new datagrams first.
        loop.now = 0.6
        for seq in range(n, n + m // 2):
            arrive(_packet(ATTITUDE, seq))
        for _ in range(5):  # now the loop runs what is due
            await asyncio.sleep(0)
        loop.now = 0.7
        for seq in range(n + m // 2, n + m):  # and on time again
            arrive(_packet(ATTITUDE, seq))
        for _ in range(5):
            await asyncio.sleep(0)
        assert stats.received == stats.delivered == n + m and stats.frozen == n
        return wire.sent

    try:
        got = loop.run_until_complete(scenario())
    finally:
        loop.close()
    assert got == list(range(n + m))  # all of them, none overtaken


@pytest.mark.parametrize("carrier", [_relay_carrier, _link_carrier], ids=["relay", "link"])
def test_a_deliberately_reordered_datagram_is_still_overtaken(carrier) -> None:
    loop = _ManualClockLoop()

    async def scenario() -> list[int]:
        model, wire, arrive = carrier(loop)
        model.set_profile(FaultProfile(reorder=1.0, reorder_delay_s=0.03), "down")
        arrive(_packet(ATTITUDE, 0))  # held 30 ms...
        model.set_profile(FaultProfile(), "down")
        for seq in (1, 2):
            loop.now += 0.01
            arrive(_packet(ATTITUDE, seq))  # ...so these overtake it
            await asyncio.sleep(0)
        assert wire.sent == [1, 2]
        loop.now = 0.05  # late: 0 is due, 3 arrives before its timer runs
        arrive(_packet(ATTITUDE, 3))
        for _ in range(5):
            await asyncio.sleep(0)
        assert model.stats["down"].reordered == 1
        return wire.sent

    try:
        got = loop.run_until_complete(scenario())
    finally:
        loop.close()
    assert got == [1, 2, 0, 3]  # overtaken while delayed, in its place once due


def test_message_ids_of_both_mavlink_versions() -> None:
    mav = mavlink.MAVLink(None, 1, 1)
    hb = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)
    assert message_id(hb.pack(mav)) == HEARTBEAT
    assert message_id(mavlink.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0).pack(mav)) == 30
    assert message_id(b"\xfe\x09\x00\x01\x01\x1e") == 30
    assert message_id(b"junk") == -1
    with pytest.raises(ValueError, match="probability"):
        FaultProfile(loss=1.5)


async def _until(condition, what: str, timeout_s: float = 10.0) -> None:
    """Wait on the running loop until ``condition()``; the timeout only guards a hang."""
    end = asyncio.get_running_loop().time() + timeout_s
    while not condition():
        if asyncio.get_running_loop().time() > end:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        await asyncio.sleep(0.001)


@pytest.mark.realtime
async def test_the_relay_carries_both_ways_over_loopback_with_its_faults() -> None:
    relay = await FaultRelay(seed=5).start()
    loop = asyncio.get_running_loop()
    got: dict[str, list[tuple[float, bytes]]] = {"autopilot": [], "client": []}
    up, down = relay.model.stats["up"], relay.model.stats["down"]

    class End(asyncio.DatagramProtocol):
        def __init__(self, name: str) -> None:
            self.name = name

        def datagram_received(self, data: bytes, addr: object) -> None:
            got[self.name].append((loop.time(), data))

    ap, _ = await loop.create_datagram_endpoint(
        lambda: End("autopilot"), remote_addr=("127.0.0.1", relay.autopilot_port)
    )
    client, _ = await loop.create_datagram_endpoint(
        lambda: End("client"), remote_addr=("127.0.0.1", relay.client_port)
    )

    def drained() -> bool:
        """Everything sent has reached the relay, and all it sent on has arrived."""
        return (
            up.received == sent["up"]
            and down.received == sent["down"]
            and len(got["autopilot"]) == relay.sent("up")
            and len(got["client"]) == relay.sent("down")
        )

    sent = {"up": 0, "down": 0}
    try:
        # The relay learns each side from its first datagram: the client's first one has
        # nowhere to go yet, the autopilot's and the client's second one are carried.
        client.sendto(_packet(0, 0))
        sent["up"] += 1
        await _until(lambda: up.received == 1, "the relay to hear the client")
        ap.sendto(_packet(0, 0))
        sent["down"] += 1
        await _until(lambda: len(got["client"]) == 1, "the first datagram down")
        client.sendto(_packet(0, 0))
        sent["up"] += 1
        await _until(lambda: len(got["autopilot"]) == 1, "the first datagram up")
        assert relay.sent("up") == 1 and relay.sent("down") == 1 and drained()

        relay.set_profile(FaultProfile(loss=0.25), "down")
        relay.set_profile(FaultProfile(duplicate=1.0), "up")
        # Paced in windows of 25 each way, each drained before the next: at most 75
        # datagrams wait in any socket buffer, far below what loopback holds, so the kernel
        # drops none and every count below is exact, loaded machine or not.
        for i in range(400):
            ap.sendto(_packet(ATTITUDE, i))
            client.sendto(_packet(82, i))
            sent["up"] += 1
            sent["down"] += 1
            if i % 25 == 24:
                await _until(drained, f"window {i // 25} to drain ({up}, {down})")
        assert up.received - 2 == 400 and up.duplicated == 400 and up.lost == 0
        assert relay.sent("up") - 1 == 800 and len(got["autopilot"]) - 1 == 800  # all doubled
        assert down.received - 1 == 400 and down.duplicated == 0 and down.cut == 0
        carried = len(got["client"]) - 1
        assert carried == 400 - down.lost == relay.sent("down") - 1
        assert 60 < down.lost < 140, down  # about 25 % lost
        seqs = [data[4] for _, data in got["autopilot"][1:]]
        assert seqs == [i & 0xFF for i in range(400) for _ in (0, 1)]  # in order, each twice

        relay.set_profile(FaultProfile())
        relay.cut(1.0)  # long enough that the datagram below arrives inside it, loaded or not
        ap.sendto(_packet(ATTITUDE, 0))
        sent["down"] += 1
        await _until(drained, "the relay to take the datagram sent into the cut")
        assert down.cut == 1 and len(got["client"]) - 1 == carried  # cut: gone
        await asyncio.sleep(1.0)  # the cut is over

        relay.freeze(0.15)
        sent_at = loop.time()
        ap.sendto(_packet(ATTITUDE, 1))
        sent["down"] += 1
        await _until(lambda: len(got["client"]) - 1 == carried + 1, "the frozen datagram")
        when, data = got["client"][-1]
        assert down.frozen == 1 and down.cut == 1  # held by the freeze, not cut...
        assert data[4] == 1 and when - sent_at >= 0.14  # ...and delivered at its end
    finally:
        ap.close()
        client.close()
        relay.close()


@pytest.mark.realtime
async def test_a_late_loop_at_the_end_of_a_freeze_still_delivers_in_arrival_order() -> None:
    relay = await FaultRelay().start()
    loop = asyncio.get_running_loop()
    got: list[int] = []

    class End(asyncio.DatagramProtocol):
        def datagram_received(self, data: bytes, addr: object) -> None:
            got.append(data[4])

    ap, _ = await loop.create_datagram_endpoint(
        asyncio.DatagramProtocol, remote_addr=("127.0.0.1", relay.autopilot_port)
    )
    client, _ = await loop.create_datagram_endpoint(
        End, remote_addr=("127.0.0.1", relay.client_port)
    )
    down = relay.model.stats["down"]
    try:
        client.sendto(_packet(0, 0))  # the relay learns both sides
        await _until(lambda: relay.model.stats["up"].received == 1, "the client's datagram")
        ap.sendto(_packet(ATTITUDE, 0))
        await _until(lambda: got == [0], "the first datagram down")
        relay.freeze(0.5)
        thaw = loop.time() + 0.5
        for seq in range(1, 11):
            ap.sendto(_packet(ATTITUDE, seq))
            await _until(lambda n=seq + 1: down.received == n, f"datagram {seq} at the relay")
        assert down.frozen == 10 and got == [0]
        ap.sendto(_packet(ATTITUDE, 11))  # arrives during the freeze, read after it...
        time.sleep(max(thaw - loop.time(), 0.0) + 0.05)  # ...by a loop that is late
        await _until(lambda: len(got) == 12, "everything to be delivered")
        assert got == list(range(12))
    finally:
        ap.close()
        client.close()
        relay.close()


# --- the mock's reboot -----------------------------------------------------------------


def _mock_client(autopilot: str = "px4"):
    from mavdq.sim.autopilot import build_autopilot
    from mavdq.sim.lockstep import LockstepMock

    mock = LockstepMock(build_autopilot(autopilot))
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    mav.robust_parsing = True

    def run(seconds: float) -> list[tuple[float, object]]:
        end, got = mock.now + seconds, []
        while (item := mock.next_packet(end)) is not None:
            got.extend((item[0], m) for m in mav.parse_buffer(item[1]) or ())
        return got

    def command(cmd: int, *params: float) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        mock.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p).pack(mav))

    return mock, run, command


@pytest.mark.parametrize(
    ("autopilot", "refused"),
    [("px4", mavlink.MAV_RESULT_DENIED), ("ardupilot", mavlink.MAV_RESULT_FAILED)],
)
def test_the_mock_reboots_when_disarmed_and_refuses_when_armed(
    autopilot: str, refused: int
) -> None:
    mock, run, command = _mock_client(autopilot)
    ap = mock.autopilot
    reboot_s = ap.fcfg.reboot_s
    run(2.0)
    t0 = mock.now
    command(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1.0)
    got = run(ap.reboot_delay_s + reboot_s - 0.1)
    acks = [m for _, m in got if m.get_type() == "COMMAND_ACK"]
    assert [a.result for a in acks] == [mavlink.MAV_RESULT_ACCEPTED]
    reset = t0 + ap.reboot_delay_s  # the ack first, the reset after it
    assert any(t < reset - 0.05 for t, _ in got)  # it spoke until then...
    assert not any(reset + 0.05 < t for t, _ in got)  # ...and was silent since
    beats = [(t, m) for t, m in run(1.5) if m.get_type() == "HEARTBEAT"]
    assert beats and ap.reboots == 1 and ap.uptime < 1.6  # booted afresh: time from 0
    ap.armed = True  # as if flying: a commanded reboot is refused
    command(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1.0)
    got = run(0.2)
    assert [m.result for _, m in got if m.get_type() == "COMMAND_ACK"] == [refused]
    assert ap.reboots == 1


def test_the_watchdog_test_resets_even_an_armed_mock_at_once() -> None:
    mock, run, command = _mock_client()
    run(2.0)
    ap = mock.autopilot
    ap.arm()
    boot_before = ap.uptime
    command(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, *WATCHDOG_RESET)
    got = run(ap.fcfg.reboot_s + 0.5)
    assert not any(m.get_type() == "COMMAND_ACK" for _, m in got)  # it locked up
    assert ap.reboots == 1 and not ap.armed and ap.uptime < boot_before
    attitude = [m.time_boot_ms for _, m in got if m.get_type() == "ATTITUDE"]
    assert attitude and max(attitude) < 600  # the new time base


# --- link-loss decisions, in lockstep ----------------------------------------------------


class _Quiet:
    def status(self, text: str) -> None:
        pass

    def progress(self, *args: object) -> None:
        pass


def _fly_lockstep(
    tmp_path: Path,
    script: list,
    *,
    resume: bool = False,
    autopilot: str = "px4",
    hover_s: float = 8.0,
    height_m: float = 0.6,
    set_params: bool = True,
    controller: str = "paper",
    scenario: str = "default",
) -> tuple[dict, ScriptedLink, list]:
    mission_path = write_hover(tmp_path, hover_s=hover_s, height_m=height_m)
    plan = _plan(
        tmp_path, mission_path, set_params=set_params, resume=resume, controller=controller
    )
    links: list[ScriptedLink] = []

    def wrap(inner: object) -> ScriptedLink:
        links.append(ScriptedLink(inner, script))
        return links[-1]

    link = LinkChoice(url=None, mock_autopilot=autopilot, mock_scenario=scenario, mock_link=wrap)
    outcome = fly(plan, link, _Quiet())
    _, messages = check_logs(outcome.log_dir, outcome.report)
    return outcome.report, links[0], messages


def _cut(seconds: float):
    def action(link: ScriptedLink, now: float) -> None:
        link.model.cut(now, seconds)

    return action


def _has(report: dict, text: str) -> bool:
    return any(text in f for f in report["failsafes"])


def test_link_loss_stops_commanding_and_ends_the_flight(tmp_path: Path) -> None:
    report, link, messages = _fly_lockstep(tmp_path, [(3.0, _cut(5.0))])
    assert report["passed"] is False and "mission not completed" in report["criteria_missed"]
    assert _has(report, "link lost: no HEARTBEAT from the autopilot for 3 s")
    assert _has(report, "nothing heard from the autopilot: a link loss, not landing")
    assert not _has(report, "landing failed") and not _has(report, "stale for more than")
    assert report["link_watch"]["losses"] == 1 and report["link_watch"]["resumes"] == 0
    # Commanding stopped at the loss: link_loss_s after the last HEARTBEAT before the cut.
    beats = [m._timestamp for m in messages if m.get_type() == "HEARTBEAT" and not from_mavdq(m)]
    setpoints = [m._timestamp for m in messages if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert setpoints[-1] - beats[-1] == pytest.approx(3.0, abs=0.02)
    # After the last HEARTBEAT mavdq only asked for one (MAV_CMD_REQUEST_MESSAGE), and
    # stopped asking at the loss.
    late = [m for m in messages if m.get_type() == "COMMAND_LONG" and m._timestamp > beats[-1]]
    assert late and all(
        (m.command, m.param1) == (mavlink.MAV_CMD_REQUEST_MESSAGE, HEARTBEAT) for m in late
    )
    assert all(m._timestamp <= setpoints[-1] for m in late)
    # The mock's own failsafe took over: PX4 left OFFBOARD for its Position fallback
    # (COM_OBL_RC_ACT 0, the default).
    assert link.monitor.custom_mode == PX4_POSCTL and link.monitor.armed


def test_resume_on_px4_needs_its_hold_fallback_or_set_params(tmp_path: Path) -> None:
    """COM_OBL_RC_ACT's default, Position, falls back to POSCTL, which looks exactly like
    a pilot's: --resume would never resume. Refused before arming, with the fix."""
    with pytest.raises(UserError, match=r"--resume: COM_OBL_RC_ACT is 0.*COM_OBL_RC_ACT=5"):
        _fly_lockstep(tmp_path, [], resume=True, set_params=False)


def test_resume_re_enters_offboard_when_the_link_returns(tmp_path: Path) -> None:
    report, link, messages = _fly_lockstep(tmp_path, [(3.0, _cut(5.0))], resume=True)
    asked = [m for m in messages if m.get_type() == "PARAM_SET" and from_mavdq(m)]
    assert "COM_OBL_RC_ACT" in {m.param_id for m in asked}  # --set-params set Hold
    assert _has(report, "link lost") and _has(report, "link returned after 5.0 s: re-entered")
    assert report["link_watch"] == {**report["link_watch"], "losses": 1, "resumes": 1}
    assert "mission not completed" not in report["criteria_missed"]
    assert report["passed"] is False  # a failsafe fired: the flight counts as failed
    assert not link.monitor.armed  # it landed and disarmed at the end


@pytest.mark.parametrize(
    ("controller", "scenario", "axis", "most"),
    [
        ("paper", "mass_error", "z", 0.27),  # 0.18 m·s; 0.39 when its u_R started at zero
        pytest.param("cascade", "mass_error", "z", 0.6, marks=pytest.mark.slow),  # 0.30; 1.13
        pytest.param("extended", "wind", "x", 0.6, marks=pytest.mark.slow),  # 0.45; 0.79
    ],
)
def test_a_resumed_flight_keeps_what_its_controller_had_learned(
    tmp_path: Path, controller: str, scenario: str, axis: str, most: float
) -> None:
    """Offboard re-entered in the air after a 4 s outage: the weight (mass_error) and the
    wind are still there, so each controller resumes with the disturbance it had learned
    (the compensators' u_R, extended's a_R, the cascade's velocity integrators, which PX4
    keeps in the air) instead of from zero, which dropped the heavy vehicle or let the
    wind blow it off again. The measure: the true error integrated over the 4 s after
    the resume, m·s."""
    report, _, _ = _fly_lockstep(
        tmp_path, [(6.0, _cut(4.0))], resume=True, controller=controller,
        scenario=scenario, hover_s=12.0, height_m=1.0,
    )  # fmt: skip
    assert report["link_watch"]["resumes"] == 1, report["failsafes"]
    rows = csv_rows(tmp_path / "log")
    back = [r for r in rows if float(r["mission_t"]) > 6.5 and r["stale"] == "0"]
    resumed = float(back[0]["mission_t"])
    window = [r for r in back if float(r["mission_t"]) <= resumed + 4.0]
    error = sum(abs(float(r[f"true_{axis}"]) - float(r[f"ref_{axis}"])) for r in window) * 0.01
    assert error < most, (controller, scenario, axis, error)


def test_a_step_resumed_after_a_cut_goes_on_from_where_the_loss_stopped_it(
    tmp_path: Path,
) -> None:
    """A link cut at the start of a shaped 5 m step, resumed: the mission's clock goes on
    from the loss, and the compensators wait for offboard. When the reference had run on
    through the outage (to 1.5 m ahead, moving) and the compensators had wound up against
    the autopilot's Hold, the vehicle pitched to 29° at 2.65 m/s (2.4° and 1.0 m/s uncut)."""
    from short_missions import write_mission

    config = write_config(tmp_path, "x650-wall-clock.yaml")
    mission = {
        "name": "resumed_step",
        "config": str(config),
        "takeoff": {"height_m": 1.0, "duration_s": 2.0, "settle_s": 1.0},
        "phases": [
            {"name": "h1", "kind": "hover", "at": {"north": 0, "east": 0, "height": 1.0},
             "duration_s": 3.0, "settle_s": 1.0},
            {"name": "go", "kind": "step", "to": {"north": 5.0, "east": 0, "height": 1.0},
             "shape_s": 12.0, "duration_s": 16.0, "settle_s": 6.0},
        ],
        "criteria": {"steady_max_abs": {"x": 1.0, "y": 1.0, "z": 1.0}},
    }  # fmt: skip
    plan = _plan(tmp_path, write_mission(tmp_path, mission), set_params=True, resume=True)
    link = LinkChoice(url=None, mock_link=lambda inner: ScriptedLink(inner, [(5.0, _cut(5.0))]))
    report = fly(plan, link, _Quiet()).report
    assert report["link_watch"]["resumes"] == 1, report["failsafes"]
    flown = [r for r in csv_rows(tmp_path / "log") if r["phase"] == "go" and r["stale"] == "0"]
    assert max(abs(float(r["pitch"])) for r in flown) < math.radians(6.0)
    assert max(float(r["vx"]) for r in flown) < 1.3
    assert max(float(r["true_x"]) for r in flown) == pytest.approx(5.0, abs=0.1)


def test_resume_refuses_when_someone_else_changed_the_mode(tmp_path: Path) -> None:
    def gcs_lands_it(link: ScriptedLink, now: float) -> None:
        link.inject(command_long(mavlink.MAV_CMD_NAV_LAND))

    report, link, _ = _fly_lockstep(tmp_path, [(3.0, _cut(5.0)), (6.0, gcs_lands_it)], resume=True)
    assert _has(report, "not resuming: the autopilot is in AUTO.LAND")
    assert report["link_watch"]["resumes"] == 0
    assert link.monitor.custom_mode == PX4_LAND  # left as the other station set it


@pytest.mark.parametrize("after_return_s", [0.2, pytest.param(0.45, marks=pytest.mark.slow)])
def test_a_mode_change_while_offboard_is_re_entered_is_a_takeover(
    tmp_path: Path, after_return_s: float
) -> None:
    """The link is back and mavdq streams its half second of setpoints before asking for
    OFFBOARD; another station lands the vehicle meanwhile. mavdq must not switch it back."""
    returned_s = 3.0 + 5.0

    def gcs_lands_it(link: ScriptedLink, now: float) -> None:
        link.inject(command_long(mavlink.MAV_CMD_NAV_LAND))

    report, _, messages = _fly_lockstep(
        tmp_path,
        [(3.0, _cut(5.0)), (returned_s + after_return_s, gcs_lands_it)],
        resume=True,
    )
    assert _has(report, "from AUTO.LOITER to AUTO.LAND while offboard was re-entered"), report[
        "failsafes"
    ]
    assert report["link_watch"]["resumes"] == 0
    modes = [
        (m._timestamp, m.custom_mode)
        for m in messages
        if m.get_type() in ("HEARTBEAT", "CURRENT_MODE") and not from_mavdq(m)
    ]
    landing = next(t for t, mode in modes if mode == PX4_LAND)
    assert all(mode == PX4_LAND for t, mode in modes if t >= landing)  # left as it was set
    asked = [
        m
        for m in messages
        if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_DO_SET_MODE
    ]
    assert all(m._timestamp < landing for m in asked)
    setpoints = [m._timestamp for m in messages if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert setpoints[-1] <= landing + 0.011  # at most the tick that was under way


def test_resume_on_ardupilot_after_guid_timeout(tmp_path: Path) -> None:
    """ArduPilot flies on the last setpoint for GUID_TIMEOUT (1 s once mavdq has set it),
    then levels and holds altitude in GUIDED: the link returns to a hovering vehicle."""
    report, _, _ = _fly_lockstep(
        tmp_path, [(4.0, _cut(5.0))], resume=True, autopilot="ardupilot", height_m=2.0
    )
    assert _has(report, "re-entered ardupilot offboard"), report["failsafes"]
    assert "mission not completed" not in report["criteria_missed"]


def test_a_bounded_guided_timeout_keeps_a_low_hover_in_the_air(tmp_path: Path) -> None:
    """At 0.6 m, ArduPilot's default GUID_TIMEOUT (3 s of the last body rates) let the mock
    come down during this outage; with mavdq's bound (1 s, set by --set-params) GUIDED
    levels and holds altitude in time, and the flight resumes. (Each reason not to
    resume, "not airborne" among them, is tested in test_resume_refusal.py.)"""
    report, _, messages = _fly_lockstep(
        tmp_path, [(4.0, _cut(5.0))], resume=True, autopilot="ardupilot"
    )

    def guid_timeout(kind: str) -> list[float]:
        of_kind = (m for m in messages if m.get_type() == kind)
        return [m.param_value for m in of_kind if m.param_id == "GUID_TIMEOUT"]

    assert guid_timeout("PARAM_SET") == [1.0]  # --set-params asked for the bound...
    assert guid_timeout("PARAM_VALUE")[-1] == 1.0  # ...and the autopilot confirmed it
    assert _has(report, "re-entered ardupilot offboard"), report["failsafes"]
    assert not _has(report, "not resuming")
    assert report["link_watch"]["resumes"] == 1


def test_a_takeover_stops_the_setpoints_at_once_not_at_the_next_heartbeat(
    tmp_path: Path,
) -> None:
    """PX4 sends CURRENT_MODE on every mode change: mavdq stops within a tick of it."""

    def gcs_holds(link: ScriptedLink, now: float) -> None:
        link.inject(
            command_long(
                mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3
            )
        )

    report, _, messages = _fly_lockstep(tmp_path, [(4.5, gcs_holds)])
    assert _has(report, "pilot takeover: autopilot switched to AUTO.LOITER")
    autopilot = [m for m in messages if m.get_srcSystem() == 1]
    modes = [m for m in autopilot if m.get_type() == "CURRENT_MODE"]
    offboard = next(i for i, m in enumerate(modes) if m.custom_mode == PX4_OFFBOARD)
    switch = next(m._timestamp for m in modes[offboard:] if m.custom_mode == PX4_HOLD)
    beats = [m._timestamp for m in autopilot if m.get_type() == "HEARTBEAT"]
    next_beat = max(t for t in beats if t <= switch) + 1.0  # HEARTBEAT is 1 Hz
    setpoints = [
        m._timestamp for m in messages if m.get_type() == "SET_ATTITUDE_TARGET" and from_mavdq(m)
    ]
    assert next_beat - switch > 0.2  # HEARTBEAT alone would show the switch this much later
    # flying up to the switch, and not one setpoint more than ~2 ticks after CURRENT_MODE
    assert -0.025 <= setpoints[-1] - switch <= 0.025


class _TelemetryGap(ScriptedLink):
    """Drops ATTITUDE and LOCAL_POSITION_NED from ``gap_from`` for ``gap_s``; HEARTBEATs
    and everything else go on (a busy radio, an estimator that stopped publishing)."""

    gap_from = math.inf
    gap_s = math.inf

    def _on_bytes(self, data: bytes) -> None:
        now = asyncio.get_running_loop().time()
        if self.gap_from <= now < self.gap_from + self.gap_s and message_id(data) in (ATTITUDE, 32):
            return
        super()._on_bytes(data)


def _gap(seconds: float):
    def action(link: ScriptedLink, now: float) -> None:
        link.gap_from, link.gap_s = now, seconds  # type: ignore[attr-defined]

    return action


def _plan(tmp_path: Path, mission_path: Path, **choices: Any) -> FlightPlan:
    """A lockstep flight of ``mission_path`` on the shipped x650 config."""
    return FlightPlan(
        mission=load_mission(mission_path),
        mission_path=str(mission_path),
        config=load_controller_config(REPO / "configs/x650.yaml"),
        config_path="configs/x650.yaml",
        log_dir=tmp_path / "log",
        arm_allowed=True,
        builtin_mock=True,
        **choices,
    )


def test_telemetry_loss_with_a_live_link_still_lands(tmp_path: Path) -> None:
    """The link-loss rule must not swallow the stale-telemetry landing: with HEARTBEATs
    still arriving, stale telemetry for 1 s lands the vehicle."""
    plan = _plan(tmp_path, write_hover(tmp_path, hover_s=8.0))
    link = LinkChoice(
        url=None, mock_link=lambda inner: _TelemetryGap(inner, [(3.0, _gap(math.inf))])
    )
    report = fly(plan, link, _Quiet()).report
    assert _has(report, "telemetry stale for more than 1 s: landing"), report["failsafes"]
    assert not _has(report, "link lost") and not _has(report, "a link loss")


@pytest.mark.parametrize("controller", ["paper", "cascade"])
def test_stale_telemetry_keeps_a_heavy_vehicle_at_its_height(
    tmp_path: Path, controller: str
) -> None:
    """While telemetry is stale the level setpoint's thrust is what hovered: the hover
    thrust plus what the height compensator (the cascade: its vertical integrator) had
    learned, not the config's hover thrust, which dropped this 20 % heavy vehicle from
    2.0 m to 1.28 m."""

    plan = _plan(tmp_path, write_hover(tmp_path, hover_s=8.0, height_m=2.0), controller=controller)
    link = LinkChoice(
        url=None,
        mock_scenario="mass_error",
        mock_link=lambda inner: _TelemetryGap(inner, [(6.0, _gap(0.9))]),  # (under 1 s: no landing)
    )
    outcome = fly(plan, link, _Quiet())
    assert _has(outcome.report, "stale telemetry"), outcome.report["failsafes"]
    rows = csv_rows(outcome.log_dir)
    first = next(i for i, row in enumerate(rows) if row["stale"] == "1")
    heights = [-float(row["true_z"]) for row in rows[first : first + 300]]  # the gap and 2 s
    assert heights[0] == pytest.approx(2.0, abs=0.1)
    assert min(heights) > heights[0] - 0.1, (heights[0], min(heights))


def test_a_downlink_cut_while_tilted_against_wind_levels_the_vehicle_and_no_further(
    tmp_path: Path,
) -> None:
    """With the uplink alive the stale level setpoints reach the vehicle: their pull fades
    as the tilt they turn comes level (dead reckoning from the last ATTITUDE). On the held
    angle alone they turned a vehicle leaning 3° into the wind through level to 34°."""
    from mavdq.sim.autopilot import build_autopilot

    autopilots = []
    tilts: list[float] = []

    def build() -> object:
        autopilots.append(build_autopilot("px4", "wind"))
        return autopilots[-1]

    def sample_tilt(link: ScriptedLink, now: float) -> None:
        loop = asyncio.get_running_loop()

        def sample() -> None:
            roll, pitch, _ = autopilots[0].plant.true_state().euler
            tilts.append(math.degrees(math.acos(math.cos(roll) * math.cos(pitch))))
            if loop.time() < now + 4.0:
                loop.call_later(0.05, sample)

        sample()

    def cut_down(link: ScriptedLink, now: float) -> None:
        link.model.cut(now, 2.8, "down")  # (under the 3 s link loss: commanding goes on)

    plan = _plan(tmp_path, write_hover(tmp_path, hover_s=12.0, height_m=3.0))
    link = LinkChoice(
        url=None,
        mock_builder=build,  # type: ignore[arg-type]
        mock_link=lambda inner: ScriptedLink(inner, [(6.0, sample_tilt), (6.5, cut_down)]),
    )
    outcome = fly(plan, link, _Quiet())
    assert _has(outcome.report, "stale telemetry"), outcome.report["failsafes"]
    before = max(tilts[:10])  # the half second before the cut: leaning into the wind
    assert 1.0 < before < 6.0, tilts[:10]
    assert max(tilts) < before + 1.0, max(tilts)


def test_a_reboot_mid_flight_is_detected_before_the_loop_sees_its_samples(
    tmp_path: Path,
) -> None:
    def watchdog_reset(link: ScriptedLink, now: float) -> None:
        link.inject(command_long(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, *WATCHDOG_RESET))

    report, _, messages = _fly_lockstep(tmp_path, [(3.0, watchdog_reset)])
    assert report["link_watch"]["reboots"] == 1
    assert _has(report, "autopilot rebooted") or _has(report, "disarmed mid-flight")
    assert report["passed"] is False and "mission not completed" in report["criteria_missed"]
    attitude = [(i, m.time_boot_ms) for i, m in enumerate(messages) if m.get_type() == "ATTITUDE"]
    first_new = next(
        i for (_, before), (i, boot) in itertools.pairwise(attitude) if boot + 1000 < before
    )
    assert not any(
        m.get_type() == "SET_ATTITUDE_TARGET" and from_mavdq(m) for m in messages[first_new:]
    ), "a setpoint went out after the rebooted autopilot's first sample"


# --- each fault, over real sockets -------------------------------------------------------


def _fly_with(
    tmp_path: Path,
    fault,
    *,
    hover_s: float = 3.0,
    config: Path | None = None,
    extra=(),
    height_m: float = 0.6,
    settle_s: float = 1.5,
) -> tuple[subprocess.CompletedProcess[str], dict, FaultRelay]:
    """Fly a short hover through the relay; ``fault(relay)`` runs ``settle_s`` after arming
    (1.5 s: up and climbing; the take-off takes 2 s)."""
    mission = write_hover(
        tmp_path,
        hover_s=hover_s,
        height_m=height_m,
        config=config or write_config(tmp_path),
        bounds={"x": 0.3, "y": 0.3, "z": 0.15, "yaw_deg": 5.0},
    )
    with relayed_sim(tmp_path) as sim:
        relay = sim.relay
        proc = start_fly(tmp_path, mission, sim.url, *extra)
        try:
            wait_for(airborne(relay.relay.monitor, proc), 40.0, "the vehicle to be armed")
            time.sleep(settle_s)
            relay.call(fault, relay.relay)
            out, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        done = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
        return done, read_report(tmp_path), relay.relay


@pytest.mark.realtime
def test_hover_flies_through_20_percent_loss_duplication_and_reordering(tmp_path: Path) -> None:
    before: dict[str, int] = {}

    def bad_link(relay: FaultRelay) -> None:
        before.update({d: relay.model.stats[d].received for d in ("up", "down")})
        relay.set_profile(FaultProfile(loss=0.2, duplicate=0.05, reorder=0.05))

    done, report, relay = _fly_with(tmp_path, bad_link, hover_s=4.0)
    assert done.returncode == 0, done.stderr + done.stdout
    assert report["passed"] and report["failsafes"] == []
    for direction in ("up", "down"):
        stats = relay.model.stats[direction]
        faulty = stats.received - before[direction]
        assert faulty > 300 and 0.14 < stats.lost / faulty < 0.26, (faulty, stats)
        assert stats.duplicated > 0 and stats.reordered > 0
    link = report["link"]
    assert link["seq_drops"] > 0 and link["seq_duplicates"] > 0
    check_logs(flight_dir(tmp_path), report)


@pytest.mark.realtime
def test_a_200_ms_freeze_holds_the_compensators_and_the_flight_goes_on(tmp_path: Path) -> None:
    # The timeout sits below the freeze by more than a sample period and a deadline tick
    # (10 ms + 15 ms), so the freeze trips it every time; at the shipped 0.2 s a 200 ms
    # freeze trips it only when the freeze starts just after a sample.
    config = write_config(tmp_path, failsafe={"telemetry_timeout_s": 0.15})

    def freeze(relay: FaultRelay) -> None:
        relay.freeze(0.2)

    done, report, relay = _fly_with(tmp_path, freeze, config=config)
    assert done.returncode == 1, done.stderr + done.stdout
    assert report["failsafes"] == [
        "stale telemetry (> 0.15 s): compensators held, levelling at the thrust that hovered"
    ]
    assert "mission not completed" not in report["criteria_missed"]
    down = relay.model.stats["down"]
    assert down.frozen > 10
    # Held, then delivered: the relay lost and reordered nothing, and mavdq saw no gap in
    # the sequence numbers (a datagram sent on ahead of the held ones would make one).
    assert down.lost == down.cut == down.reordered == down.duplicated == 0
    assert down.delivered == down.received
    assert report["link"]["seq_drops"] == 0
    rows, _ = check_logs(flight_dir(tmp_path), report)
    stale = [r for r in rows if r["stale"] == "1"]
    assert 1 <= len(stale) <= 20
    # levelled at the thrust that hovered: the hover thrust and the height compensator's
    # u_R held from the tick before (over a tilt's cosine of a degree or so)
    first_stale = next(i for i, r in enumerate(rows) if r["stale"] == "1")
    hovers = load_controller_config(config).channels.z.model.hover_thrust + float(
        rows[first_stale - 1]["uR_z"]
    )
    assert all(float(r["sp_thrust"]) == pytest.approx(hovers, rel=2e-3) for r in stale)
    assert all(float(r["sp_r"]) == 0.0 for r in stale)
    last_stale = max(i for i, r in enumerate(rows) if r["stale"] == "1")
    assert len(rows) - last_stale > 100 and rows[-1]["stale"] == "0"  # it flew on
    assert "landed and disarmed" in done.stderr


@pytest.mark.realtime
def test_a_5_s_cut_hands_the_vehicle_to_the_px4_fallback(tmp_path: Path) -> None:
    def cut(relay: FaultRelay) -> None:
        relay.cut(5.0)

    # At 1.5 m in hover, not mid-climb: PX4 keeps the last setpoint for COM_OF_LOSS_T
    # before its Hold, and low in the climb (wall-clock timing under load) that second
    # could set the vehicle down, to be disarmed on the ground.
    done, report, relay = _fly_with(tmp_path, cut, hover_s=8.0, height_m=1.5, settle_s=3.0)
    assert done.returncode == 1, done.stderr + done.stdout
    assert _has(report, "link lost: no HEARTBEAT from the autopilot for 3 s")
    assert not _has(report, "landing failed")
    _, messages = check_logs(flight_dir(tmp_path), report)
    # Commanding stopped link_loss_s (3 s) after the autopilot's last HEARTBEAT before the
    # cut, not before it (the watchdog times from that beat, which can be up to a 1 Hz
    # period older than the last ATTITUDE), and nothing else was commanded: no land, no
    # mode change (only the late HEARTBEAT was asked for, MAV_CMD_REQUEST_MESSAGE).
    heard = [m._timestamp for m in messages if m.get_type() == "ATTITUDE"]
    beats = [
        m._timestamp
        for m in messages
        if m.get_type() == "HEARTBEAT" and not from_mavdq(m) and m._timestamp <= heard[-1] + 1.5
    ]
    sent = [m._timestamp for m in messages if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert 2.9 < sent[-1] - beats[-1] < 3.8, (sent[-1] - beats[-1], sent[-1] - heard[-1])
    late = [m for m in messages if m.get_type() == "COMMAND_LONG" and m._timestamp > heard[-1]]
    assert all((m.command, m.param1) == (mavlink.MAV_CMD_REQUEST_MESSAGE, HEARTBEAT) for m in late)
    assert mavlink.MAV_CMD_NAV_LAND not in relay.monitor.commands
    time.sleep(0.3)  # the cut is over by now (mavdq ends 2-3 s into it)
    wait_for(lambda: relay.monitor.custom_mode == PX4_POSCTL, 5.0, "PX4's Position fallback")
    assert relay.monitor.armed  # holding in the air: the autopilot's failsafe has it


@pytest.mark.realtime
def test_an_autopilot_reboot_mid_flight_ends_the_flight_without_a_crash(tmp_path: Path) -> None:
    def reboot(relay: FaultRelay) -> None:
        relay.inject("up", command_long(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, *WATCHDOG_RESET))

    done, report, _ = _fly_with(tmp_path, reboot, hover_s=6.0)
    assert done.returncode == 1, done.stderr + done.stdout
    assert "Traceback" not in done.stderr
    assert report["link_watch"]["reboots"] == 1
    assert _has(report, "autopilot rebooted") or _has(report, "disarmed mid-flight")
    _, messages = check_logs(flight_dir(tmp_path), report)
    boots = [m.time_boot_ms for m in messages if m.get_type() == "ATTITUDE"]
    restart = next(i for i in range(1, len(boots)) if boots[i] + 1000 < boots[i - 1])
    assert boots[restart] < 1000  # the reboot is in the tlog
    first_new = [i for i, m in enumerate(messages) if m.get_type() == "ATTITUDE"][restart]
    assert not any(
        m.get_type() == "SET_ATTITUDE_TARGET" and from_mavdq(m) for m in messages[first_new:]
    )


@pytest.mark.realtime
def test_a_mode_switched_away_is_a_takeover_over_the_relay(tmp_path: Path) -> None:
    def gcs_holds(relay: FaultRelay) -> None:
        relay.inject(
            "up",
            command_long(
                mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3
            ),
        )

    done, report, relay = _fly_with(tmp_path, gcs_holds, hover_s=6.0)
    assert done.returncode == 1, done.stderr + done.stdout
    assert report["failsafes"] == [
        "pilot takeover: autopilot switched to AUTO.LOITER; mavdq stopped sending setpoints"
    ]
    _, messages = check_logs(flight_dir(tmp_path), report)
    beats = [
        (i, m) for i, m in enumerate(messages) if m.get_type() == "HEARTBEAT" and not from_mavdq(m)
    ]
    flying = next(i for i, m in beats if m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    modes = (  # PX4 reports the switch in CURRENT_MODE at once, and in the next HEARTBEAT
        i
        for i, m in enumerate(messages)
        if m.get_type() in ("HEARTBEAT", "CURRENT_MODE") and m.get_srcSystem() == 1
    )
    hold = next(i for i in modes if i > flying and messages[i].custom_mode == PX4_HOLD)
    after = messages[hold:]
    assert not any(m.get_type() == "SET_ATTITUDE_TARGET" and from_mavdq(m) for m in after)
    assert not any(m.get_type() == "COMMAND_LONG" and from_mavdq(m) for m in after)
    later = [m for m in after if m.get_type() in ("HEARTBEAT", "CURRENT_MODE")]
    assert all(m.custom_mode == PX4_HOLD for m in later if m.get_srcSystem() == 1)  # stays
    assert relay.monitor.armed  # in the autopilot's hands, still flying
    assert any(m.get_type() == "COMMAND_ACK" and m.target_system == GCS2 for m in messages)
