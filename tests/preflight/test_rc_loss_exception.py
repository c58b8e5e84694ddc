"""PX4's COM_RCL_EXCEPT against whether manual control is there at all, in lockstep on the
PX4 mock: no RC (SITL) is a go that says so, RC present with bit 2 clear a warning with
its advice, bit 2 set a plain go; a warning is a go for ``preflight`` and ``fly``."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import all as mavlink

from lockstep_harness import (
    MOCK_AUTOPILOT,
    fly_lockstep,
    preflight_lockstep,
    write_mock_config,
    write_short_hover,
)
from mavdq.cli import main
from mavdq.cli import preflight as preflight_cli
from mavdq.preflight import CheckResult, all_go, no_go, warnings

RC_RECEIVER = mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER


def _row(results: list[CheckResult]) -> CheckResult:
    return next(r for r in results if r.name == "param COM_RCL_EXCEPT")


def test_the_shipped_px4_mock_is_stock_px4_without_rc() -> None:
    import yaml

    px4 = yaml.safe_load(MOCK_AUTOPILOT.read_text())["px4"]
    # PX4 commander_params.yaml: COM_RCL_EXCEPT default 0; SITL has no RC.
    assert px4["params"]["COM_RCL_EXCEPT"]["value"] == 0
    assert px4["rc_present"] is False


def test_no_rc_and_bit_2_clear_is_a_go_that_says_no_manual_control_is_present() -> None:
    results = preflight_lockstep(0.0, 0)
    row = _row(results)
    assert (row.verdict, row.fix) == ("GO", "")
    assert "no manual control present" in row.detail and "COM_RCL_EXCEPT = 0" in row.detail
    assert row.values == {"value": 0, "manual_control": False}
    assert all_go(results), [(r.name, r.detail) for r in no_go(results)]


def test_rc_present_and_bit_2_clear_is_a_warning_with_the_fix_but_still_a_go(
    tmp_path: Path,
) -> None:
    config = write_mock_config(tmp_path, rc_present=True, params={"COM_RCL_EXCEPT": 1})
    results = preflight_lockstep(0.0, 0, autopilot_config=config)
    row = _row(results)
    assert row.verdict == "WARN" and row.ok and row.warning
    assert "RC present: losing RC ends OFFBOARD" in row.detail
    assert "param set COM_RCL_EXCEPT 5" in row.fix  # keeps bit 0, adds bit 2
    assert "mavdq fly --set-param COM_RCL_EXCEPT=5" in row.fix
    assert row.values["fix_value"] == 5 and row.values["manual_control"] is True
    assert all_go(results) and warnings(results) == [row]
    assert row.to_json()["verdict"] == "warn"


@pytest.mark.parametrize("rc_present", [False, True])
def test_bit_2_set_is_a_plain_go_with_or_without_rc(rc_present: bool, tmp_path: Path) -> None:
    config = write_mock_config(tmp_path, rc_present=rc_present, params={"COM_RCL_EXCEPT": 4})
    row = _row(preflight_lockstep(0.0, 0, autopilot_config=config))
    assert (row.verdict, row.detail) == (
        "GO",
        "COM_RCL_EXCEPT = 4 (bit 2: RC loss ignored in offboard)",
    )


def test_the_table_shows_a_warning_with_its_advice_and_counts_it_as_a_go(
    capsys: pytest.CaptureFixture[str],
) -> None:
    results = [
        CheckResult("autopilot", True, "PX4"),
        CheckResult("param COM_RCL_EXCEPT", True, "RC present", "set bit 2", warning=True),
    ]
    preflight_cli._print_table("udpin:0.0.0.0:14540", results)
    out = capsys.readouterr().out
    assert "WARN" in out and "set bit 2" in out and "NO-GO" not in out
    assert "GO: all 2 checks pass (1 with a warning: param COM_RCL_EXCEPT)" in out


def test_a_warning_is_not_a_no_go() -> None:
    with pytest.raises(ValueError, match="a warning is a go with a caveat"):
        CheckResult("x", False, "detail", warning=True)


def test_fly_arms_and_flies_a_stock_px4_without_rc(tmp_path: Path) -> None:
    flown = fly_lockstep(write_short_hover(tmp_path), 0.0, 0, tmp_path / "log")
    assert flown.went, flown.refusal
    assert flown.passed, flown.outcome.report if flown.outcome is not None else None
    assert "preflight: all 8 checks go" in flown.said
    assert not [text for text in flown.said if text.startswith("preflight warning")]


def test_set_param_sets_com_rcl_except_before_the_checks(tmp_path: Path) -> None:
    flown = fly_lockstep(
        write_short_hover(tmp_path),
        0.0,
        0,
        tmp_path / "log",
        param_sets=(("COM_RCL_EXCEPT", 4.0),),
    )
    assert flown.passed, flown.refusal
    assert flown.said.index("setting COM_RCL_EXCEPT=4") < flown.said.index("reading parameters")
    assert flown.outcome is not None
    echoes = [
        struct.unpack("<i", struct.pack("<f", m.param_value))[0]  # PX4: the int's bytes
        for m in _tlog(flown.outcome.log_dir / "flight.tlog")
        if m.get_type() == "PARAM_VALUE" and m.param_id == "COM_RCL_EXCEPT"
    ]
    # read for its type (PX4's 0), confirmed by the echo of the set, read back by preflight
    assert echoes[0] == 0 and len(echoes) >= 3 and set(echoes[1:]) == {4}


def _tlog(path: Path) -> list[Any]:
    log = mavutil.mavlink_connection(str(path))
    out = []
    while (msg := log.recv_match()) is not None:
        out.append(msg)
    log.close()
    return out


@pytest.mark.parametrize(
    ("option", "words"),
    [
        ("COM_RCL_EXCEPT", "expected NAME=VALUE"),
        ("COM_RCL_EXCEPT=four", "'four' is not a finite number"),
        ("=4", "expected NAME=VALUE"),
        ("A_NAME_LONGER_THAN_16=1", "1..16 character name"),
    ],
)
def test_a_malformed_set_param_is_one_line_naming_the_form(
    option: str, words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["fly", "hover", "--set-param", option])
    assert stop.value.code == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(errors) == 1 and words in errors[0], errors


def test_set_param_with_the_mavsdk_backend_is_refused_naming_the_fix(
    capsys: pytest.CaptureFixture[str],
) -> None:
    args = ["fly", "hover", "--connect", "udpin:127.0.0.1:9", "--backend", "mavsdk"]
    assert main([*args, "--set-param", "COM_RCL_EXCEPT=4"]) == 2
    err = capsys.readouterr().err
    assert "--set-param sets parameters of any type over mavdq's own link" in err
