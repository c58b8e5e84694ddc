"""Hover over real loopback sockets against ``mavdq sim`` running as its own process:
PX4 flavour over UDP (as PX4 SITL's offboard link), ArduPilot flavour over TCP (as
ArduPilot SITL's SERIAL0), both on the wall clock."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest

from sim_process import fly, free_port, start_sim, stop, write_short_hover

pytestmark = pytest.mark.realtime  # `mavdq fly` and `mavdq sim` as processes


def _fly_and_check(tmp_path: Path, url: str, *extra: str) -> dict:
    report_path = tmp_path / "report.json"
    result = fly(
        str(write_short_hover(tmp_path)),
        "--connect",
        url,
        "--arm",
        "--quiet",
        "--report",
        str(report_path),
        "--log-dir",
        str(tmp_path / "flights"),
        *extra,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(report_path.read_text())
    assert report["passed"] is True and report["failsafes"] == []
    loop = report["loop"]
    assert loop["ticks"] >= 0.8 * 8.0 * loop["rate_hz"]
    assert loop["late_ticks"] < 0.2 * loop["ticks"]
    assert 0.0 < loop["latency_ms_p50"] <= loop["latency_ms_p99"]
    (flight,) = (tmp_path / "flights").iterdir()
    assert (flight / "flight.tlog").stat().st_size > 10_000
    return report


def test_hover_over_udp_against_px4_flavour(tmp_path: Path) -> None:
    port = free_port(socket.SOCK_DGRAM)
    proc = start_sim(tmp_path, "px4", f"udpout:127.0.0.1:{port}")
    try:
        report = _fly_and_check(tmp_path, f"udpin:127.0.0.1:{port}")
    finally:
        stop(proc)
    assert report["autopilot"] == "px4"


def test_hover_over_tcp_against_ardupilot_flavour(tmp_path: Path) -> None:
    port = free_port(socket.SOCK_STREAM)
    proc = start_sim(tmp_path, "ardupilot", f"tcp:127.0.0.1:{port}")
    try:
        report = _fly_and_check(tmp_path, f"tcp:127.0.0.1:{port}", "--set-params")
    finally:
        stop(proc)
    assert report["autopilot"] == "ardupilot"
