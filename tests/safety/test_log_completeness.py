"""The flight log survives the ways a flight ends early: SIGINT and SIGTERM
(hold, land, everything flushed), the autopilot process dying (link loss, everything
flushed) and mavdq itself being killed (a crash loses at most the last write interval).

``mavdq fly`` and ``mavdq sim`` run as processes over loopback; the fault relay between
them only watches here (no faults), so the test knows when the vehicle is airborne and
how many setpoints mavdq had sent when it was killed.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from link_harness import (
    airborne,
    check_logs,
    csv_rows,
    flight_dir,
    from_mavdq,
    read_report,
    relayed_sim,
    start_fly,
    tlog_messages,
    wait_for,
    write_config,
    write_hover,
)
from pymavlink.dialects.v20 import all as mavlink

from mavdq.config import load_controller_config
from mavdq.mission.schema import HOLD_PHASE
from mavdq.sim.faults import RelayThread

pytestmark = pytest.mark.realtime  # signals to `mavdq fly` and `mavdq sim` processes


def _mission(tmp_path: Path, hover_s: float = 6.0) -> Path:
    return write_hover(tmp_path, hover_s=hover_s, config=write_config(tmp_path))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_mid_flight_holds_lands_and_flushes(tmp_path: Path, signum: int) -> None:
    with relayed_sim(tmp_path) as sim:
        proc = start_fly(tmp_path, _mission(tmp_path), sim.url)
        try:
            wait_for(airborne(sim.relay.relay.monitor, proc), 40.0, "the vehicle to be armed")
            time.sleep(2.0)
            proc.send_signal(signum)
            _, err = proc.communicate(timeout=40)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 1, err
    name = signal.Signals(signum).name
    report = read_report(tmp_path)
    assert report["failsafes"] == [f"{name}: holding, then landing"]
    assert "landed and disarmed" in err and "Traceback" not in err
    rows, messages = check_logs(flight_dir(tmp_path), report)
    assert any(r["phase"] == HOLD_PHASE for r in rows)  # it held before landing
    # The last command is the land; a late HEARTBEAT may still be asked for after it
    # (MAV_CMD_REQUEST_MESSAGE, the link watch's), which commands nothing.
    commands = [m for m in messages if m.get_type() == "COMMAND_LONG" and from_mavdq(m)]
    lands = [i for i, m in enumerate(commands) if m.command == mavlink.MAV_CMD_NAV_LAND]
    assert lands, [m.command for m in commands]
    after = [(m.command, m.param1) for m in commands[lands[-1] + 1 :]]
    heartbeat = (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HEARTBEAT)
    assert all(asked == heartbeat for asked in after), after


def test_the_autopilot_process_dying_mid_flight_is_a_link_loss(tmp_path: Path) -> None:
    with relayed_sim(tmp_path) as sim:
        proc = start_fly(tmp_path, _mission(tmp_path, hover_s=10.0), sim.url)
        try:
            wait_for(airborne(sim.relay.relay.monitor, proc), 40.0, "the vehicle to be armed")
            time.sleep(2.0)
            sim.proc.kill()
            _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 1, err
    report = read_report(tmp_path)
    assert any(f.startswith("link lost: no HEARTBEAT") for f in report["failsafes"])
    assert "Traceback" not in err
    check_logs(flight_dir(tmp_path), report)


def test_killing_mavdq_loses_at_most_the_last_write_interval(tmp_path: Path) -> None:
    mission = _mission(tmp_path, hover_s=10.0)
    flush_s = load_controller_config(write_config(tmp_path)).flight.log_flush_period_s
    assert flush_s == load_controller_config(write_config(tmp_path)).link.tlog_flush_period_s
    with relayed_sim(tmp_path) as sim:
        monitor = sim.relay.relay.monitor
        proc = start_fly(tmp_path, mission, sim.url)
        try:
            wait_for(airborne(monitor, proc), 40.0, "the vehicle to be armed")
            time.sleep(2.3)
            relay = sim.relay.relay
            before = sim.relay.call(lambda: relay.sent("up") + relay.sent("down"))
            proc.kill()
            proc.communicate(timeout=10)
            # What mavdq had sent when it died, counted once the relay has taken the last
            # of it (however long the kill took on a loaded machine): the relay's counts
            # from before the kill would miss what went out in between.
            sent = _settled(sim.relay, lambda: monitor.setpoints)
            after = sim.relay.call(lambda: relay.sent("up") + relay.sent("down"))
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    folder = flight_dir(tmp_path)
    config = load_controller_config(write_config(tmp_path))
    rate = config.loop_rate_hz
    slack_s = 2 * flush_s + 0.2  # the last interval, and the write aiofiles had under way
    # One row per tick and one setpoint per tick: what the relay saw is what mavdq had
    # computed when it died.
    lines = (folder / "flight.csv").read_text().splitlines()
    header = lines[0].split(",")
    complete = [line for line in lines[1:] if len(line.split(",")) == len(header)]
    assert len(lines) - 1 - len(complete) <= 1  # at most the last line cut in half
    assert 0 <= sent - len(complete) <= rate * slack_s, (sent, len(complete))
    assert len(csv_rows(folder)) >= len(complete)  # and the file still parses as CSV
    # The tlog holds every packet in and out; at the loop rate three streams cross the
    # link (ATTITUDE, LOCAL_POSITION_NED, SET_ATTITUDE_TARGET) plus a few slow ones.
    # The autopilot's side still streams to the dead port: ``after`` counts more than
    # mavdq can have heard, ``before`` less than it had heard when it died.
    records = len(tlog_messages(folder))
    assert records <= after, (records, after)
    assert before - records <= (3 * rate + 50) * slack_s, (before, records)


def _settled(relay: RelayThread, count: Callable[[], int], quiet_s: float = 0.3) -> int:
    """``count()`` on the relay's loop once it has not changed for ``quiet_s``."""
    value, since = relay.call(count), time.monotonic()
    deadline = since + 10.0
    while time.monotonic() - since < quiet_s:
        assert time.monotonic() < deadline, "the relay kept counting after mavdq died"
        time.sleep(0.05)
        now = relay.call(count)
        if now != value:
            value, since = now, time.monotonic()
    return value
