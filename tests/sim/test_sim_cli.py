"""``mavdq sim`` as a process: what it prints, that it serves MAVLink, and how it stops."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from mavdq.cli import main
from mavdq.errors import UserError
from mavdq.sim.server import DEFAULT_URLS, ListenAddress, parse_listen_address

REPO = Path(__file__).resolve().parents[2]


def start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "mavdq", "sim", *args],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def first_line(proc: subprocess.Popen[str], timeout: float = 15.0) -> str:
    """The one line ``mavdq sim`` prints once it is serving."""
    assert proc.stdout is not None
    end = time.monotonic() + timeout
    line = ""
    while time.monotonic() < end and proc.poll() is None:
        line = proc.stdout.readline()
        if line:
            return line.strip()
    raise AssertionError(f"no output from mavdq sim (rc={proc.poll()})")


def stop(proc: subprocess.Popen[str], sig: signal.Signals) -> tuple[int, str]:
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=10.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError(f"mavdq sim ignored {sig.name}") from None
    return proc.returncode, err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_ardupilot_sim_serves_tcp_and_stops_cleanly(sig: signal.Signals) -> None:
    proc = start("--autopilot", "ardupilot", "--listen", "tcp:127.0.0.1:0", "--seed", "3")
    try:
        line = first_line(proc)
        match = re.fullmatch(
            r"mavdq sim: ArduPilot Copter mock \(scenario default, seed 3\) "
            r"listening on tcp 127\.0\.0\.1:(\d+) \(one client at a time\)",
            line,
        )
        assert match, line
        conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{match.group(1)}", source_system=255)
        try:
            hb = conn.wait_heartbeat(timeout=5)
            assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        finally:
            conn.close()
    finally:
        code, err = stop(proc, sig)
    assert code == 0, err
    assert "Traceback" not in err


def test_px4_sim_sends_to_the_given_udp_port() -> None:
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    port = conn.port.getsockname()[1]
    proc = start("--listen", f"udpout:127.0.0.1:{port}", "--scenario", "calm", "--speed", "2")
    try:
        line = first_line(proc)
        assert line.startswith("mavdq sim: PX4 mock (scenario calm, seed 0, 2x real time) ")
        assert f"sending to udp 127.0.0.1:{port} from " in line
        hb = conn.wait_heartbeat(timeout=5)
        assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
    finally:
        conn.close()
        code, err = stop(proc, signal.SIGTERM)
    assert code == 0, err


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--listen", "serial:/dev/ttyS0"], "--listen 'serial:/dev/ttyS0': expected serial:"),
        (["--listen", "tty:/dev/ttyS0"], "--listen 'tty:/dev/ttyS0': expected udpout:"),
        (["--listen", "udpout:127.0.0.1:x"], "port 'x' is not a number"),
        (["--scenario", "no_such"], "mock-x650.yaml: scenarios: no scenario 'no_such'"),
        (["--speed", "0"], "--speed 0.0: expected a positive factor"),
        (["--config", "nowhere.yaml"], "nowhere.yaml: no such file"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    args: list[str],
    expected: str,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(REPO)
    assert main(["sim", *args]) == 2  # the same entry point as the console script
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mavdq: error: "), captured.err
    assert expected in lines[0]
    assert captured.out == ""


def test_listen_address_strings() -> None:
    parse, at = parse_listen_address, ListenAddress
    assert parse(DEFAULT_URLS["px4"]) == at("udpout", "127.0.0.1", 14540)
    assert parse(DEFAULT_URLS["ardupilot"]) == at("tcp", "127.0.0.1", 5760)
    assert parse("tcpin:0.0.0.0:5760") == at("tcp", "0.0.0.0", 5760)
    assert parse("udpin:[::1]:14550") == at("udpin", "::1", 14550)
    for bad in ("udpout:127.0.0.1:0", "udp:1.2.3.4:5", "tcp:5760", "udpin:host:99999"):
        with pytest.raises(UserError):
            parse(bad)
