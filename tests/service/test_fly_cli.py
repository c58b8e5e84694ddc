"""``mavdq fly missions/hover.yaml`` as a subprocess, exactly as the README says."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[2]
REPORT_KEYS = {
    "mission",
    "config",
    "autopilot",
    "passed",
    "duration_s",
    "axes",
    "loop",
    "failsafes",
}
LOOP_KEYS = {
    "rate_hz",
    "ticks",
    "overruns",
    "tick_compute_us_p50",
    "latency_ms_p50",
    "latency_ms_p99",
}


def _mavdq() -> str:
    beside = Path(sys.executable).parent / "mavdq"
    return str(beside) if beside.exists() else shutil.which("mavdq") or "mavdq"


def _check_schema(report: dict) -> None:
    assert set(report) >= REPORT_KEYS
    assert set(report["axes"]) == {"x", "y", "z", "yaw"}
    for axis in report["axes"].values():
        assert {"rms", "max_abs", "steady_max_abs"} <= set(axis)
        assert all(isinstance(v, float) for v in axis.values())
    assert set(report["loop"]) >= LOOP_KEYS
    assert isinstance(report["failsafes"], list)


def test_readme_command_flies_hover_and_writes_its_report() -> None:
    readme = (REPO / "README.md").read_text()
    assert "mavdq fly missions/hover.yaml" in readme
    started = time.time()
    proc = subprocess.run(
        [_mavdq(), "fly", "missions/hover.yaml"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert "PASSED" in proc.stdout
    made = [
        d
        for d in (REPO / "flights").glob("*-hover*")
        if d.is_dir() and d.stat().st_mtime >= started - 1
    ]
    assert made, "no flight log folder written"
    try:
        report = json.loads((made[-1] / "report.json").read_text())
        _check_schema(report)
        assert report["passed"] is True and report["mission"] == "hover"
        assert (made[-1] / "flight.csv").stat().st_size > 0
        assert (made[-1] / "flight.tlog").stat().st_size > 0
    finally:
        for d in made:
            shutil.rmtree(d, ignore_errors=True)


def test_report_option_and_exit_1_on_missed_criteria(tmp_path: Path) -> None:
    mission = yaml.safe_load((REPO / "missions/hover.yaml").read_text())
    mission["config"] = str(REPO / "configs/x650.yaml")
    mission["criteria"]["steady_max_abs"]["x"] = 0.0001  # impossible: must fail
    path = tmp_path / "strict.yaml"
    path.write_text(yaml.safe_dump(mission))
    report_path = tmp_path / "out" / "r.json"
    proc = subprocess.run(
        [
            _mavdq(),
            "fly",
            str(path),
            "--report",
            str(report_path),
            "--log-dir",
            str(tmp_path),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert proc.returncode == 1, proc.stderr
    report = json.loads(report_path.read_text())
    _check_schema(report)
    assert report["passed"] is False
    assert any("x steady" in m for m in report["criteria_missed"])


def test_bad_mission_exits_2_with_one_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\nconfig: ../configs/x650.yaml\n")
    proc = subprocess.run(
        [_mavdq(), "fly", str(path)], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "missing required key" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_dead_stderr_does_not_stop_the_flight_or_its_report(tmp_path: Path) -> None:
    """``mavdq fly ... 2>&1 | tee log`` where Ctrl-C killed tee too: the status lines then
    meet a broken pipe, which must not end the flight unlanded and unreported."""
    proc = subprocess.Popen(
        [_mavdq(), "fly", "missions/hover.yaml", "--log-dir", str(tmp_path)],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    assert proc.stderr is not None
    proc.stderr.close()  # nobody reads it: the first status line is EPIPE
    assert proc.wait(timeout=180) == 0
    (folder,) = [d for d in tmp_path.iterdir() if d.is_dir()]
    report = json.loads((folder / "report.json").read_text())
    assert report["passed"] is True
    assert (folder / "flight.csv").stat().st_size > 0
