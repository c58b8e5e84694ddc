"""``mavdq preflight`` as a process against ``mavdq sim`` over real loopback sockets."""

from __future__ import annotations

import json
import socket
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from preflight_helpers import REPO, PtyTcpBridge, Sim, mock_config, run_preflight
from pymavlink import mavutil

from mavdq.cli import main
from mavdq.preflight.budget import lowest_baud_that_fits
from mavdq.preflight.settings import load_preflight_settings

MEASURE = ("--measure", "0.5")
PX4_CHECKS = [
    "autopilot",
    "param COM_OF_LOSS_T",
    "param COM_RCL_EXCEPT",
    "estimator",
    "pre-arm checks",
    "ATTITUDE rate",
    "LOCAL_POSITION_NED rate",
    "MAVLink identity",
]
ARDUPILOT_CHECKS = [
    "autopilot",
    "param GUID_OPTIONS",
    "param GUID_TIMEOUT",
    "estimator",
    "pre-arm checks",
    "ATTITUDE rate",
    "LOCAL_POSITION_NED rate",
    "MAVLink identity",
]


def _json(proc: subprocess.CompletedProcess[str]) -> dict[str, Any]:
    assert "Traceback" not in proc.stderr, proc.stderr
    return json.loads(proc.stdout)


def _by_name(report: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {check["name"]: check for check in report["checks"]}


def _version(sim: Sim, flavour: str) -> str:
    v = sim.autopilot_config[flavour]["version"]
    return f"{v['major']}.{v['minor']}.{v['patch']}"


def test_px4_mock_is_all_go(px4_sim: Sim) -> None:
    proc = run_preflight("--connect", px4_sim.url, *MEASURE)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "GO: all 8 checks pass" in proc.stdout
    for name in PX4_CHECKS:
        assert name in proc.stdout
    assert "NO-GO" not in proc.stdout


def test_px4_mock_json(px4_sim: Sim) -> None:
    proc = run_preflight("--connect", px4_sim.url, "--json", *MEASURE)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = _json(proc)
    assert report["go"] is True
    assert report["profile"] == "px4" and report["system"] == 1
    assert [c["name"] for c in report["checks"]] == PX4_CHECKS
    checks = _by_name(report)
    assert checks["autopilot"]["values"]["firmware"] == _version(px4_sim, "px4")
    assert checks["estimator"]["detail"].startswith("ESTIMATOR_STATUS flags")
    for stream in ("ATTITUDE", "LOCAL_POSITION_NED"):
        values = checks[f"{stream} rate"]["values"]
        assert values["requested_hz"] == report["loop_rate_hz"]
        assert values["rate_hz"] >= 0.8 * report["loop_rate_hz"]


def test_px4_parameters_mavdq_needs_are_no_go_with_their_fix(sim: Callable[..., Sim]) -> None:
    config = mock_config(px4={"COM_RCL_EXCEPT": 1, "COM_OF_LOSS_T": 10.0})
    config["px4"]["rc_present"] = True  # with RC, bit 2 clear is a warning, not a no-go
    s = sim("px4", config)
    proc = run_preflight("--connect", s.url, "--json", *MEASURE)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    report = _json(proc)
    checks = _by_name(report)
    rc_loss = checks["param COM_RCL_EXCEPT"]
    assert (rc_loss["ok"], rc_loss["verdict"]) == (True, "warn")
    assert "param set COM_RCL_EXCEPT 5" in rc_loss["fix"]  # keeps bit 0, adds bit 2
    high = yaml.safe_load((REPO / "configs/x650.yaml").read_text())["link"]["px4"][
        "offboard_loss_timeout_max_s"
    ]
    assert checks["param COM_OF_LOSS_T"]["fix"].startswith(f"param set COM_OF_LOSS_T {high:g}")
    assert checks["param COM_OF_LOSS_T"]["verdict"] == "no-go"
    failed = [n for n, c in checks.items() if not c["ok"]]
    assert failed == ["param COM_OF_LOSS_T"]
    assert report["warnings"] == ["param COM_RCL_EXCEPT"]


def test_a_warning_alone_exits_0_in_the_table_and_in_json(sim: Callable[..., Sim]) -> None:
    config = mock_config()
    config["px4"]["rc_present"] = True  # RC connected, COM_RCL_EXCEPT 0 as PX4 ships it
    s = sim("px4", config)
    table = run_preflight("--connect", s.url, *MEASURE)
    assert table.returncode == 0, table.stdout + table.stderr
    assert "WARN" in table.stdout and "NO-GO" not in table.stdout
    assert "GO: all 8 checks pass (1 with a warning: param COM_RCL_EXCEPT)" in table.stdout
    proc = run_preflight("--connect", s.url, "--json", *MEASURE)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = _json(proc)
    assert report["go"] is True and report["warnings"] == ["param COM_RCL_EXCEPT"]
    assert _by_name(report)["param COM_RCL_EXCEPT"]["verdict"] == "warn"


def _set_params(url: str, values: dict[str, float]) -> None:
    """Set ArduPilot parameters through pymavlink (a GCS of its own), each confirmed."""
    types = {"GUID_OPTIONS": mavutil.mavlink.MAV_PARAM_TYPE_INT32}
    conn = mavutil.mavlink_connection(url, source_system=250)
    try:
        assert conn.wait_heartbeat(timeout=5) is not None
        for name, value in values.items():
            for _ in range(5):
                conn.mav.param_set_send(
                    conn.target_system,
                    conn.target_component,
                    name.encode(),
                    float(value),
                    types.get(name, mavutil.mavlink.MAV_PARAM_TYPE_REAL32),
                )
                echo = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
                if echo is not None and echo.param_id == name and echo.param_value == value:
                    break
            else:
                raise AssertionError(f"{name} was not confirmed")
    finally:
        conn.close()
        time.sleep(0.2)  # the mock serves one TCP client at a time


def test_ardupilot_guided_params_no_go_until_set(sim: Callable[..., Sim]) -> None:
    s = sim("ardupilot")
    shipped = s.autopilot_config["ardupilot"]["params"]
    # ArduPilot's defaults, as the mock ships them: thrust as climb rate, 3 s timeout
    assert (shipped["GUID_OPTIONS"]["value"], shipped["GUID_TIMEOUT"]["value"]) == (0, 3.0)
    table = run_preflight("--connect", s.url, *MEASURE)
    assert table.returncode == 1, table.stdout + table.stderr
    assert "NO-GO: 2 of 8 checks fail (param GUID_OPTIONS, param GUID_TIMEOUT)" in table.stdout, (
        table.stdout
    )
    assert "param set GUID_OPTIONS 8" in table.stdout
    assert "param set GUID_TIMEOUT 1" in table.stdout
    # The fixes as printed make it a go.
    _set_params(s.url, {"GUID_OPTIONS": 8, "GUID_TIMEOUT": 1.0})
    proc = run_preflight("--connect", s.url, "--json", *MEASURE)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = _json(proc)
    assert report["go"] is True and report["profile"] == "ardupilot"
    assert [c["name"] for c in report["checks"]] == ARDUPILOT_CHECKS
    checks = _by_name(report)
    assert checks["param GUID_OPTIONS"]["values"]["value"] == 8
    assert checks["param GUID_TIMEOUT"]["values"]["value"] == 1.0
    assert checks["autopilot"]["values"]["firmware"] == _version(s, "ardupilot")
    # judged by ArduPilot's own EKF flags, not the SYS_STATUS fallback
    assert checks["estimator"]["detail"].startswith("EKF_STATUS_REPORT flags")


def test_rates_the_autopilot_cannot_give_are_a_no_go(
    sim: Callable[..., Sim], mutated_config: Callable[..., Path]
) -> None:
    physics = yaml.safe_load((REPO / "configs/mock-x650.yaml").read_text())
    # The mock streams at most once per physics step: ask for twice that.
    rate = 2 * float(physics["plant"]["physics_rate_hz"])

    def faster(data: dict[str, Any]) -> None:
        data["loop_rate_hz"] = rate

    config = mutated_config("x650.yaml", faster)
    s = sim("px4")
    proc = run_preflight("--connect", s.url, "--config", str(config), "--json", *MEASURE)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    checks = _by_name(_json(proc))
    attitude = checks["ATTITUDE rate"]
    assert not attitude["ok"]
    assert attitude["values"]["requested_hz"] == rate
    assert attitude["values"]["rate_hz"] < 0.8 * rate
    assert "MAV_n_RATE" in attitude["fix"]


def test_serial_link_too_slow_for_the_loop(sim: Callable[..., Sim]) -> None:
    s = sim("ardupilot", mock_config(ardupilot={"GUID_OPTIONS": 8, "GUID_TIMEOUT": 1.0}))
    bridge = PtyTcpBridge(int(s.url.rsplit(":", 1)[1]))
    try:
        proc = run_preflight("--connect", bridge.path, "--baud", "57600", "--json", *MEASURE)
    finally:
        bridge.close()
    assert proc.returncode == 1, proc.stdout + proc.stderr
    checks = _by_name(_json(proc))
    budget = checks["serial link budget"]
    assert not budget["ok"]
    settings = load_preflight_settings()
    lowest = lowest_baud_that_fits(
        100.0,
        full_duplex=settings.serial_full_duplex,
        max_utilisation=settings.serial_max_utilisation,
    )
    assert f"--baud {lowest}" in budget["fix"]
    # A pseudo-terminal has no real baud rate: everything else is a go.
    assert [n for n, c in checks.items() if not c["ok"]] == ["serial link budget"]


def _closed_tcp_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])  # nothing listens once it is closed


def test_no_autopilot_exits_2_with_one_line() -> None:
    proc = run_preflight("--connect", f"tcp:127.0.0.1:{_closed_tcp_port()}")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("mavdq: error:")]
    assert len(errors) == 1 and "connection refused" in errors[0], proc.stderr


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--connect", "bogus:1:2"), "unknown scheme"),
        (("--connect", "/dev/ttyUSB0"), "needs a baud rate"),
        (("--connect", "udpin:127.0.0.1:9", "--wait", "-1"), "--wait -1"),
        (("--connect", "udpin:127.0.0.1:9", "--measure", "0"), "--measure 0"),
        (("--connect", "udpin:127.0.0.1:9", "--sysid", "0"), "--sysid 0"),
        (("--connect", "udpin:127.0.0.1:9", "--config", "configs/nope.yaml"), "no such file"),
        (("--connect", "udpin:127.0.0.1:9", "--preflight-config", "nope.yaml"), "no such file"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    args: tuple[str, ...], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["preflight", *args]) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("mavdq: error:")]
    assert len(errors) == 1 and words in errors[0], err


def test_source_system_makes_an_ardupilot_that_drops_mavdqs_default_id_a_go(
    sim: Callable[..., Sim],
) -> None:
    """SYSID_ENFORCE 1, SYSID_MYGCS 254: ``--source-system 254`` is what it answers (the
    no-go as 255 is tests/service/test_source_identity.py's, in lockstep: it waits out
    every request's retries)."""
    config = mock_config()
    params = config["ardupilot"]["params"]
    for name, value in (("SYSID_ENFORCE", 1), ("SYSID_MYGCS", 254), ("GUID_OPTIONS", 8),
                        ("GUID_TIMEOUT", 1.0)):  # fmt: skip
        params[name]["value"] = value
    s = sim("ardupilot", config)
    proc = run_preflight("--connect", s.url, "--json", "--source-system", "254", *MEASURE)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    identity = _by_name(_json(proc))["MAVLink identity"]
    assert identity["values"] == {"system": 254, "component": 190, "packets_as_ours": 0}
