"""``mavdq relay`` as a process: it says where it listens, carries datagrams both ways,
stops cleanly on SIGINT or SIGTERM, and refuses bad options in one line."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys

import pytest

from mavdq.cli import main


def _start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "mavdq", "relay", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _udp() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(5.0)
    return sock


@pytest.mark.realtime
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_the_relay_carries_datagrams_both_ways_and_stops_cleanly(sig: signal.Signals) -> None:
    proc = _start("--autopilot-port", "0", "--client-port", "0", "--seed", "4")
    autopilot, client = _udp(), _udp()
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().strip()
        match = re.fullmatch(
            r"mavdq relay: autopilot side udp 127\.0\.0\.1:(\d+), client side udp "
            r"127\.0\.0\.1:(\d+) \(FaultProfile\(loss=0\.0, .*\)\)",
            line,
        )
        assert match, line
        to_autopilot_side = ("127.0.0.1", int(match.group(1)))
        to_client_side = ("127.0.0.1", int(match.group(2)))
        autopilot.sendto(b"heartbeat", to_autopilot_side)  # the relay learns its peer
        client.sendto(b"setpoint", to_client_side)
        assert autopilot.recvfrom(64)[0] == b"setpoint"
        autopilot.sendto(b"attitude", to_autopilot_side)
        assert client.recvfrom(64)[0] == b"attitude"
    finally:
        autopilot.close()
        client.close()
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=10.0)
    assert proc.returncode == 0, err
    assert "mavdq relay: stopped (up: 1 received, 0 lost" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--loss", "1.5"], "--loss 1.5: expected a probability in [0, 1]"),
        (["--reorder", "nan"], "--reorder nan: expected a probability"),
        (["--autopilot-port", "70000"], "--autopilot-port 70000: expected 0..65535"),
        (["--seed", "-1"], "--seed -1: expected a whole number >= 0"),
    ],
)
def test_a_bad_relay_option_is_one_line_and_exit_2(
    args: list[str], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    # argparse keeps the last of a repeated option: the bad port below overrides the 0
    argv = ["relay", "--autopilot-port", "0", "--client-port", "0", *args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mavdq: error: ") and words in err, err
