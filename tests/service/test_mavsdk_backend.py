"""``mavdq fly --backend mavsdk``: the same flight through MAVSDK's native binding.

The flight test runs the product as a user does: ``mavdq sim --autopilot px4`` (the mock
in real time on loopback UDP) and ``mavdq fly ... --backend mavsdk`` as two processes.
The rest holds the MAVSDK adapters (units, frames, connection strings) against real
MAVSDK types and the service's own StateAssembler.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import math
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from mavsdk.plugins.telemetry import (
    AngularVelocityBody,
    EulerAngle,
    PositionNed,
    PositionVelocityNed,
    VelocityNed,
)

from mavdq.config import load_controller_config
from mavdq.control.types import RateSetpoint
from mavdq.errors import UserError
from mavdq.link.codec import SigningKey
from mavdq.link.errors import LinkError
from mavdq.link.mavsdk.messages import attitude_rate, attitude_sample, position_sample
from mavdq.link.mavsdk.vehicle import MavsdkVehicle, Watched, mavsdk_configuration, mavsdk_url
from mavdq.mission import load_mission
from mavdq.service.flight import FlightPlan
from mavdq.service.runner import LinkChoice, check_link
from mavdq.service.state import StateAssembler
from sim_process import fly, free_port, start_sim, stop, write_short_hover

REPO = Path(__file__).resolve().parents[2]
X650 = REPO / "configs" / "x650.yaml"
PAPER = REPO / "configs" / "paper-table1.yaml"

REPORT_KEYS = {"mission", "config", "autopilot", "passed", "duration_s", "axes", "loop"}
LOOP_KEYS = {
    "rate_hz",
    "ticks",
    "overruns",
    "tick_compute_us_p50",
    "latency_ms_p50",
    "latency_ms_p99",
}


# --- processes: tests/sim_process.py ------------------------------------------------


@pytest.fixture
def px4_sim(tmp_path: Path) -> Iterator[int]:
    """The PX4 mock sending to a free loopback UDP port, as PX4 SITL sends to 14540."""
    port = free_port(socket.SOCK_DGRAM)
    proc = start_sim(tmp_path, "px4", f"udpout:127.0.0.1:{port}")
    try:
        yield port
    finally:
        stop(proc)


# --- the flight ---------------------------------------------------------------------------


@pytest.mark.realtime
def test_ctrl_c_while_arming_through_mavsdk_disarms_before_it_stops(
    px4_sim: int, tmp_path: Path
) -> None:
    """The flight sequence's stop between the arm command and the armed state, through
    MAVSDK's Action.disarm: SIGINT the moment ``mavdq fly`` says "arming"."""
    mission = write_short_hover(tmp_path)
    proc = subprocess.Popen(
        [sys.executable, "-m", "mavdq", "fly", str(mission), "--backend", "mavsdk",
         "--connect", f"udpin:127.0.0.1:{px4_sim}", "--arm", "--log-dir",
         str(tmp_path / "flights")],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stderr is not None
    lines: list[str] = []
    try:
        for line in proc.stderr:
            lines.append(line.rstrip())
            if line.rstrip().endswith(" arming"):
                proc.send_signal(signal.SIGINT)
                break
        lines += proc.communicate(timeout=60)[1].splitlines()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, lines
    text = "\n".join(lines)
    assert "stopped while arming: disarming" in text and text.rstrip().endswith(
        "mavdq: interrupted"
    ), text
    assert any(line.endswith(" disarmed") for line in lines), text
    assert "landing" not in text


@pytest.mark.realtime
def test_hover_through_mavsdk_against_mavdq_sim(px4_sim: int, tmp_path: Path) -> None:
    mission = write_short_hover(tmp_path)
    report_path = tmp_path / "F.json"
    result = fly(
        str(mission),
        "--backend",
        "mavsdk",
        "--connect",
        f"udpin:127.0.0.1:{px4_sim}",
        "--arm",
        "--quiet",
        "--report",
        str(report_path),
        "--log-dir",
        str(tmp_path / "flights"),
        "--source-system",  # MAVSDK speaks as mavdq's own ids, not its ground-station 245
        "42",
    )
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(report_path.read_text())

    # DESIGN §5 schema, the same as the pymavlink backend's
    assert report.keys() >= REPORT_KEYS and "failsafes" in report
    assert (report["mission"], report["config"], report["autopilot"]) == (
        "hover_short",
        "x650",
        "px4",
    )
    assert report["backend"] == "mavsdk"
    assert report["passed"] is True and report["failsafes"] == []
    assert set(report["axes"]) == {"x", "y", "z", "yaw"}
    for values in report["axes"].values():
        assert {"rms", "max_abs", "steady_max_abs"} <= values.keys()
    loop = report["loop"]
    assert loop.keys() >= LOOP_KEYS
    assert isinstance(loop["ticks"], int) and isinstance(loop["overruns"], int)

    # the whole mission flown, at the loop rate, the tick driven by ATTITUDE (were it the
    # deadline timer, every tick would be late and no latency would be measured)
    mission_s = 2.0 + 6.0
    assert report["duration_s"] >= mission_s - 0.1
    assert loop["rate_hz"] == 100.0
    assert loop["ticks"] >= 0.8 * mission_s * loop["rate_hz"]
    assert loop["late_ticks"] < 0.5 * loop["ticks"]
    assert 0.0 < loop["latency_ms_p50"] <= loop["latency_ms_p99"]
    assert report["mavsdk"]["send_errors"] == 0

    # steady errors within the mission's own criteria
    bounds = {"x": 0.15, "y": 0.10, "z": 0.05, "yaw": 2.0}
    for axis, bound in bounds.items():
        steady = report["axes"][axis]["steady_max_abs"]
        assert math.isfinite(steady) and steady <= bound, (axis, steady)

    # the flight log beside it: the same report, and one CSV row per tick
    log_dir = Path(report["log_dir"])
    assert json.loads((log_dir / "report.json").read_text()) == report
    rows = (log_dir / "flight.csv").read_text().splitlines()
    assert rows[0].startswith("t,mission_t,phase")
    assert len(rows) - 1 == loop["ticks"]


@pytest.mark.realtime
def test_through_mavsdk_a_failing_pre_arm_check_is_not_called_a_missing_estimate(
    tmp_path: Path,
) -> None:
    """PX4 with NAV_DLL_ACT 1 arms only while it hears a ground station. mavdq as a
    companion (component 191, which MAVSDK beats as MAV_TYPE_GENERIC) is none, so the
    pre-arm bit MAVSDK's is_armable reads stays false while the estimate is valid: ``fly``
    says that, as the pymavlink backend does (tests/service/test_source_identity.py)."""
    port = free_port(socket.SOCK_DGRAM)
    proc = start_sim(tmp_path, "px4", f"udpout:127.0.0.1:{port}", params={"NAV_DLL_ACT": 1})
    try:
        result = fly(
            str(write_short_hover(tmp_path, estimate_timeout_s=4.0)),
            "--backend",
            "mavsdk",
            "--connect",
            f"udpin:127.0.0.1:{port}",
            "--arm",
            "--source-system",
            "1",
            "--source-component",
            "191",
            "--log-dir",
            str(tmp_path / "flights"),
        )
    finally:
        stop(proc)
    assert result.returncode != 0
    said = result.stdout + result.stderr
    assert "pre-arm checks still fail after 4 s (SYS_STATUS), though its estimate is valid" in (
        said
    ), said
    assert "no valid position estimate" not in said


# --- refusals -----------------------------------------------------------------------------


@pytest.mark.realtime
@pytest.mark.parametrize("connect", [True, False], ids=["connect", "builtin"])
def test_ardupilot_is_refused_in_one_line(tmp_path: Path, connect: bool) -> None:
    mission = write_short_hover(tmp_path)
    link = ["--connect", f"udpin:127.0.0.1:{free_port(socket.SOCK_DGRAM)}"] if connect else []
    result = fly(str(mission), "--backend", "mavsdk", "--autopilot", "ardupilot", *link)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "PX4 only" in lines[0], result.stderr


@pytest.mark.realtime
def test_builtin_mock_is_refused_in_one_line(tmp_path: Path) -> None:
    result = fly(str(write_short_hover(tmp_path)), "--backend", "mavsdk")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--connect" in lines[0], result.stderr


@pytest.mark.realtime
def test_an_ardupilot_heard_on_the_link_is_refused(tmp_path: Path) -> None:
    port = free_port(socket.SOCK_STREAM)
    proc = start_sim(tmp_path, "ardupilot", f"tcp:127.0.0.1:{port}")
    try:
        result = fly(
            str(write_short_hover(tmp_path)),
            "--backend",
            "mavsdk",
            "--connect",
            f"tcp:127.0.0.1:{port}",
            "--arm",
            "--log-dir",
            str(tmp_path / "flights"),
        )
    finally:
        stop(proc)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "mavdq: error: --backend mavsdk flies PX4 only" in result.stderr
    assert "ARDUPILOT" in result.stderr


def test_torque_configs_are_refused(tmp_path: Path) -> None:
    mission_path = write_short_hover(tmp_path)
    plan = FlightPlan(
        mission=load_mission(mission_path),
        mission_path=str(mission_path),
        config=load_controller_config(PAPER),
        config_path=str(PAPER),
        log_dir=tmp_path / "flights",
        arm_allowed=True,
    )
    with pytest.raises(UserError, match="input: torque"):
        check_link(plan, LinkChoice(url="udpin:127.0.0.1:14540", backend="mavsdk"))


@pytest.mark.parametrize(
    ("option", "reason"),
    [("--resume", "HEARTBEATs"), ("--signing-key", "cannot sign")],
)
def test_what_the_flight_offers_and_mavsdk_cannot_carry_is_refused_with_its_reason(
    tmp_path: Path, option: str, reason: str
) -> None:
    mission_path = write_short_hover(tmp_path)
    plan = FlightPlan(
        mission=load_mission(mission_path),
        mission_path=str(mission_path),
        config=load_controller_config(X650),
        config_path=str(X650),
        log_dir=tmp_path / "flights",
        arm_allowed=True,
        resume=option == "--resume",
    )
    link = LinkChoice(
        url="udpin:127.0.0.1:14540",
        backend="mavsdk",
        signing=SigningKey(bytes(32)) if option == "--signing-key" else None,
    )
    with pytest.raises(UserError, match=f"{option} needs --backend pymavlink: .*{reason}"):
        check_link(plan, link)
    check_link(plan, dataclasses.replace(link, backend="pymavlink"))  # mavdq's link carries it


@pytest.mark.realtime
async def test_connect_gives_up_after_the_target_timeout() -> None:
    settings = load_controller_config(X650).link.model_copy(update={"target_timeout_s": 0.5})
    port = free_port(socket.SOCK_DGRAM)
    with pytest.raises(LinkError, match=r"no autopilot heard on udpin://127\.0\.0\.1"):
        await MavsdkVehicle.connect(f"udpin:127.0.0.1:{port}", settings)
    with pytest.raises(LinkError, match=r"mavsdk: no system 5 heard on udpin://"):
        await MavsdkVehicle.connect(f"udpin:127.0.0.1:{port}", settings, sysid=5)


# --- adapters -----------------------------------------------------------------------------


def test_mavsdk_speaks_as_the_configs_ids_or_the_ones_given() -> None:
    settings = load_controller_config(X650).link
    default = mavsdk_configuration(settings)
    assert (default.system_id, default.component_id) == (settings.system_id, settings.component_id)
    given = mavsdk_configuration(settings, (42, 191))
    assert (given.system_id, given.component_id) == (42, 191)


def test_rate_setpoint_becomes_body_rates_in_deg_per_s() -> None:
    rate = attitude_rate(RateSetpoint((0.1, -0.2, math.pi / 4), 0.55))
    assert rate.roll_deg_s == pytest.approx(5.729578, rel=1e-6)
    assert rate.pitch_deg_s == pytest.approx(-11.459156, rel=1e-6)
    assert rate.yaw_deg_s == pytest.approx(45.0)
    assert rate.thrust_value == pytest.approx(0.55)
    assert attitude_rate(RateSetpoint((0.0, 0.0, 0.0), 1.3)).thrust_value == 1.0
    assert attitude_rate(RateSetpoint((0.0, 0.0, 0.0), -0.1)).thrust_value == 0.0
    with pytest.raises(ValueError, match="finite"):
        attitude_rate(RateSetpoint((math.nan, 0.0, 0.0), 0.5))


def test_mavsdk_telemetry_assembles_the_same_state_as_attitude_and_local_position() -> None:
    state = StateAssembler(target_system=1)
    euler = EulerAngle(roll_deg=10.0, pitch_deg=-5.0, yaw_deg=90.0, timestamp_us=1_234_000)
    rates = AngularVelocityBody(roll_rad_s=0.1, pitch_rad_s=-0.2, yaw_rad_s=0.3)
    attitude = attitude_sample(euler, rates, system_id=1, arrival=5.0, callback_ns=7)
    assert state.on_attitude(attitude, attitude.arrival)
    pv = PositionVelocityNed(PositionNed(1.0, 2.0, -0.6), VelocityNed(0.1, 0.2, -0.3))
    position = position_sample(pv, system_id=1, time_boot_ms=1234, arrival=5.01)
    assert state.on_local_position(position, position.arrival)

    vehicle = state.vehicle_state()
    assert vehicle.euler == pytest.approx((math.radians(10), math.radians(-5), math.pi / 2))
    assert vehicle.body_rates == pytest.approx((0.1, -0.2, 0.3))
    assert vehicle.position_ned == pytest.approx((1.0, 2.0, -0.6))
    assert vehicle.velocity_ned == pytest.approx((0.1, 0.2, -0.3))
    assert state.attitude is not None and state.attitude.time_boot_ms == 1234
    assert state.age(5.11) == pytest.approx(0.11)

    other = attitude_sample(euler, rates, system_id=2, arrival=5.2, callback_ns=8)
    assert not state.on_attitude(other, other.arrival)  # another system's sample is refused


@pytest.mark.parametrize(
    ("url", "baud", "expected"),
    [
        ("udpin:0.0.0.0:14540", None, "udpin://0.0.0.0:14540"),
        ("udp:127.0.0.1:14550", None, "udpin://127.0.0.1:14550"),
        ("udpout:10.0.0.2:14550", None, "udpout://10.0.0.2:14550"),
        ("tcp:127.0.0.1:5760", None, "tcpout://127.0.0.1:5760"),
        ("/dev/ttyUSB0", 921600, "serial:///dev/ttyUSB0:921600"),
        ("/dev/ttyACM0,57600", None, "serial:///dev/ttyACM0:57600"),
        ("udpin:[::1]:14540", None, "udpin://[::1]:14540"),
    ],
)
def test_pymavlink_connection_strings_become_mavsdk_urls(
    url: str, baud: int | None, expected: str
) -> None:
    assert mavsdk_url(url, baud) == expected


def test_a_bad_connection_string_is_a_user_error() -> None:
    with pytest.raises(UserError, match="expected udpin"):
        mavsdk_url("bogus:1:2")


@pytest.mark.realtime
async def test_watched_waits_for_its_predicate() -> None:
    mode: Watched[str] = Watched()
    seen: list[str] = []
    mode.listen(seen.append)
    assert not await mode.wait_for(lambda m: m == "OFFBOARD", 0.05)
    loop = asyncio.get_running_loop()
    loop.call_later(0.01, mode.set, "POSCTL")
    loop.call_later(0.02, mode.set, "OFFBOARD")
    assert await mode.wait_for(lambda m: m == "OFFBOARD", 1.0)
    assert seen == ["POSCTL", "OFFBOARD"]
    assert await mode.wait_for(lambda m: m == "OFFBOARD", 0.0)  # already true: no wait
