"""Serial links: hover over a pseudo-terminal pair at 921600 baud, as over a USB
telemetry radio, against ``mavdq sim --listen pty``; at 57600 baud the loop's message
rates do not fit, and ``mavdq fly`` says so with the numbers before connecting and
refuses, as ``mavdq preflight`` calls the same link a no-go.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
from link_harness import check_logs, flight_dir, fly, read_report, start_sim, stop, write_hover

from mavdq.config import load_controller_config
from mavdq.link.connection import parse_connection
from mavdq.preflight import check_link_budget, load_preflight_settings

pytestmark = pytest.mark.realtime  # `mavdq fly` and `mavdq sim` over ptys

X650 = Path(__file__).resolve().parents[2] / "configs" / "x650.yaml"


def test_hover_over_a_pty_at_921600_baud(tmp_path: Path) -> None:
    proc, ready = start_sim(tmp_path, "pty")
    try:
        match = re.search(r"on serial (/dev/\S+)", ready)
        assert match, ready
        device = match.group(1)
        done = fly(tmp_path, write_hover(tmp_path), device, "--baud", "921600")
    finally:
        stop(proc)
    assert done.returncode == 0, done.stderr + done.stdout
    said = " ".join(done.stderr.split())  # the console wraps long status lines
    assert "serial link at 921600 baud: the 100 Hz loop needs 13142 B/s of 92160 B/s (14%" in said
    report = read_report(tmp_path)
    assert report["passed"] and report["failsafes"] == []
    assert report["link"]["parse_errors"] == 0
    check_logs(flight_dir(tmp_path), report)


@pytest.fixture
def pty_path() -> str:
    master, slave = os.openpty()
    yield os.ttyname(slave)
    os.close(master)
    os.close(slave)


def test_57600_baud_cannot_carry_the_loop_and_fly_refuses_with_the_numbers(
    tmp_path: Path, pty_path: str
) -> None:
    done = fly(tmp_path, write_hover(tmp_path), pty_path, "--baud", "57600", timeout=30)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    line = lines[0]
    assert "serial link at 57600 baud: the 100 Hz loop needs 13142 B/s of 5760 B/s (228%" in line
    assert "does not fit, not flying" in line
    # The same verdict and fix as mavdq preflight's no-go for this link.
    config = load_controller_config(X650)
    result = check_link_budget(parse_connection(pty_path, 57600), config, load_preflight_settings())
    assert not result.ok and result.fix in line
    assert "--baud 230400" in line
    assert not (tmp_path / "flights").exists()  # refused before connecting: nothing flown


def test_signing_adds_its_bytes_to_the_budget(tmp_path: Path, pty_path: str) -> None:
    key = tmp_path / "key"
    key.write_text("passphrase\n")
    done = fly(
        tmp_path,
        write_hover(tmp_path),
        pty_path,
        "--baud",
        "115200",
        "--signing-key",
        str(key),
        timeout=30,
    )
    assert done.returncode == 2
    assert "the 100 Hz loop needs 17068 B/s signed of 11520 B/s" in done.stderr
