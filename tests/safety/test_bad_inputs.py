"""Every malformed config, mission or option: one line naming what is wrong,
exit code 2, no traceback. A test per case, for ``mavdq fly``, ``analyze``, ``sim`` and
``preflight``; none of them reaches a flight, a socket wait or a simulation.
"""

from __future__ import annotations

import copy
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from mavdq.cli import main

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"
HOVER = REPO / "missions" / "hover.yaml"


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own exit
        code = exc.code if isinstance(exc.code, int) else 1
    return code, capsys.readouterr().err


def _one_line_exit_2(code: int, err: str, *words: str) -> None:
    assert code == 2, (code, err)
    assert "Traceback" not in err
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert err.startswith("mavdq"), err
    for word in words:
        assert word in err, (word, err)


# --- files -------------------------------------------------------------------------------


def _mission(tmp_path: Path, mutate: Callable[[dict[str, Any]], None]) -> Path:
    data = yaml.safe_load(HOVER.read_text())
    data["config"] = str(CONFIGS / "x650.yaml")
    mutate(data)
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _config(tmp_path: Path, mutate: Callable[[dict[str, Any]], None]) -> Path:
    data = copy.deepcopy(yaml.safe_load((CONFIGS / "x650.yaml").read_text()))
    mutate(data)
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _text(tmp_path: Path, content: bytes, name: str = "file.yaml") -> Path:
    path = tmp_path / name
    path.write_bytes(content)
    return path


def _phase(**change: Any) -> Callable[[dict[str, Any]], None]:
    return lambda d: d["phases"][0].update(change)


MISSION_CASES: list[tuple[str, Callable[[Path], Path], tuple[str, ...]]] = [
    ("missing file", lambda p: p / "absent.yaml", ("absent.yaml: no such file",)),
    ("a folder", lambda p: p, ("cannot read",)),
    ("YAML syntax", lambda p: _text(p, b"name: [hover\n"), ("line 2: invalid YAML",)),
    ("binary", lambda p: _text(p, b"\xff\xfe\x00\x01"), ("not a text file",)),
    ("empty", lambda p: _text(p, b""), ("expected a mapping",)),
    ("a list", lambda p: _text(p, b"- 1\n- 2\n"), ("expected a mapping",)),
    (
        "unknown key",
        lambda p: _mission(p, lambda d: d.update(speed=3)),
        ("speed: unknown key; expected one of: name, description, config",),
    ),
    (
        "missing key",
        lambda p: _mission(p, lambda d: d.pop("takeoff")),
        ("takeoff: missing required key",),
    ),
    (
        "wrong type",
        lambda p: _mission(p, lambda d: d["takeoff"].update(height_m="high")),
        ("takeoff.height_m: expected a number, got 'high'",),
    ),
    (
        "bad phase kind",
        lambda p: _mission(p, _phase(kind="hovr")),
        ("phases.0.kind: expected one of 'hover', 'step', 'circle', 'waypoints', got 'hovr'",),
    ),
    (
        "bad enum",
        lambda p: _mission(
            p,
            lambda d: d["phases"].append(
                {
                    "kind": "step",
                    "to": {"north": 1, "east": 0, "height": 1},
                    "shape": "jagged",
                    "duration_s": 2,
                    "settle_s": 1,
                }
            ),
        ),
        ("phases.1.shape: expected 'smooth' or 'raw', got 'jagged'",),
    ),
    (
        "a hover shorter than its move",
        lambda p: _mission(
            p,
            _phase(
                at={"north": 1.0, "east": 0.0, "height": 1.0}, duration_s=1.5, name="over there"
            ),
        ),
        (
            "phase over there: duration_s 1.5 is shorter than its transition_s 3",
            "make duration_s at least 3",
        ),
    ),
    (
        "a step shorter than its shaping",
        lambda p: _mission(
            p,
            lambda d: d["phases"].append(
                {
                    "kind": "step",
                    "to": {"north": 1, "east": 0, "height": 1},
                    "shape_s": 2.0,
                    "duration_s": 1.0,
                    "settle_s": 0.5,
                }
            ),
        ),
        ("phase 2:step: duration_s 1 is shorter than its shape_s 2",),
    ),
    (
        "a land key",  # it was read by nothing: land: false landed all the same
        lambda p: _mission(p, lambda d: d.update(land=False)),
        ("land: unknown key",),
    ),
    (
        "negative duration",
        lambda p: _mission(p, _phase(duration_s=-3.0)),
        ("phases.0.duration_s: expected a number > 0",),
    ),
    (
        "infinite duration",
        lambda p: _mission(p, _phase(duration_s=float("inf"))),
        ("phases.0.duration_s: expected a finite number",),
    ),
    (
        "NaN position",
        lambda p: _mission(p, lambda d: d["phases"][0]["at"].update(north=float("nan"))),
        ("phases.0.at.north: expected a finite number",),
    ),
    (
        "no phases",
        lambda p: _mission(p, lambda d: d.update(phases=[])),
        ("phases: expected at least 1 item",),
    ),
    (
        "its config missing",
        lambda p: _mission(p, lambda d: d.update(config="nope.yaml")),
        ("nope.yaml: no such file",),
    ),
    (
        "bad geofence",
        lambda p: _mission(p, lambda d: d.update(geofence={"shape": "sphere"})),
        ("geofence.shape: expected one of 'cylinder', 'box'",),
    ),
]


@pytest.mark.parametrize(
    ("case", "make", "words"), MISSION_CASES, ids=[c[0] for c in MISSION_CASES]
)
def test_a_bad_mission(case: str, make: Callable[[Path], Path], words: tuple[str, ...],
                       tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    path = make(tmp_path)
    code, err = _run(["fly", str(path), "--log-dir", str(tmp_path / "logs")], capsys)
    _one_line_exit_2(code, err, *words)
    assert not (tmp_path / "logs").exists()  # refused before anything was made


CONFIG_CASES: list[tuple[str, Callable[[dict[str, Any]], None], tuple[str, ...]]] = [
    ("unknown key", lambda d: d["limits"].update(tilt=3), ("limits.tilt: unknown key",)),
    ("missing section", lambda d: d.pop("samples"), ("samples: missing required key",)),
    (
        "missing limit",
        lambda d: d["limits"].pop("climb_speed_max_m_s"),
        ("limits.climb_speed_max_m_s: missing required key (fastest climb, m/s)",),
    ),
    (
        "wrong type",
        lambda d: d["geofence"].update(radius_m="far"),
        ("geofence.radius_m: expected a number, got 'far'",),
    ),
    ("bad level", lambda d: d.update(input="rates"), ("input: expected 'rate' or 'torque'",)),
    (
        "infinite gain",
        lambda d: d["channels"]["x"].update(K=[float("inf"), 1.0, 1.0, 1.0]),
        ("channels.x.K.0: expected a finite number",),
    ),
    (
        "inverted thrust range",
        lambda d: d["limits"].update(thrust_min=0.9, thrust_max=0.5),
        ("limits: thrust_min 0.9 must be below thrust_max 0.5",),
    ),
    (
        "hover outside the thrust range",
        lambda d: d["limits"].update(thrust_max=0.5),
        ("channels.z.model.hover_thrust: 0.55 is outside",),
    ),
    (
        "negative timeout",
        lambda d: d["failsafe"].update(telemetry_timeout_s=-1.0),
        ("failsafe.telemetry_timeout_s: expected a number > 0",),
    ),
    (
        "fence margin too wide",
        lambda d: d["geofence"].update(margin_m=50.0),
        ("geofence: margin_m 50 leaves no room inside the fence",),
    ),
    (
        "box fence key on a cylinder",
        lambda d: d["geofence"].update(north_max_m=5.0),
        ("geofence.north_max_m: unknown key; expected one of: shape, radius_m",),
    ),
]


@pytest.mark.parametrize(
    ("case", "mutate", "words"), CONFIG_CASES, ids=[c[0] for c in CONFIG_CASES]
)
@pytest.mark.parametrize("command", ["fly", "analyze", "preflight"])
def test_a_bad_config(case: str, mutate: Callable[[dict[str, Any]], None], words: tuple[str, ...],
                      command: str, tmp_path: Path,
                      capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    path = _config(tmp_path, mutate)
    argv = {
        "fly": ["fly", str(HOVER), "--config", str(path), "--log-dir", str(tmp_path / "l")],
        "analyze": ["analyze", str(path)],
        "preflight": ["preflight", "--connect", "udpin:127.0.0.1:9", "--config", str(path)],
    }[command]
    code, err = _run(argv, capsys)
    _one_line_exit_2(code, err, f"{path}: ", *words)


# --- options -------------------------------------------------------------------------------

FLY = ["fly", str(HOVER)]
OPTION_CASES: list[tuple[str, list[str], tuple[str, ...]]] = [
    ("no command", [], ("the following arguments are required: COMMAND",)),
    ("unknown command", ["hover"], ("invalid choice: 'hover'",)),
    ("fly: no mission", ["fly"], ("mavdq fly: error:", "required: mission")),
    (
        "fly: unknown option",
        [*FLY, "--bogus"],
        ("mavdq fly: error: unrecognized arguments: --bogus", "see 'mavdq fly --help'"),
    ),
    ("fly: bad autopilot", [*FLY, "--autopilot", "inav"], ("invalid choice: 'inav'",)),
    ("fly: baud not a number", [*FLY, "--baud", "fast"], ("invalid int value: 'fast'",)),
    ("fly: baud without connect", [*FLY, "--baud", "57600"], ("--baud needs --connect",)),
    (
        "fly: baud on a tcp link",
        [*FLY, "--connect", "tcp:127.0.0.1:5760", "--baud", "57600"],
        ("--baud 57600 is for a serial device",),
    ),
    (
        "fly: baud zero",
        [*FLY, "--connect", "/dev/ttyNOPE", "--baud", "0"],
        ("baud rate 0 is not a positive number",),
    ),
    (
        "fly: baud unsupported",
        [*FLY, "--connect", "/dev/ttyNOPE", "--baud", "12"],
        ("serial link at 12 baud", "does not fit, not flying"),
    ),
    ("fly: bad scheme", [*FLY, "--connect", "bogus:1:2"], ("unknown scheme 'bogus'",)),
    ("fly: bad port", [*FLY, "--connect", "udpin:0.0.0.0:99999"], ("port 99999",)),
    ("fly: no port", [*FLY, "--connect", "udpin:0.0.0.0"], ("connection 'udpin:0.0.0.0'",)),
    ("fly: sysid 0", [*FLY, "--sysid", "0"], ("--sysid 0: expected a MAVLink system id",)),
    ("fly: sysid 256", [*FLY, "--sysid", "256"], ("--sysid 256",)),
    ("fly: sysid without connect", [*FLY, "--sysid", "3"], ("--sysid needs --connect",)),
    ("fly: negative seed", [*FLY, "--seed", "-1"], ("--seed -1: expected a whole number >= 0",)),
    ("fly: unknown scenario", [*FLY, "--scenario", "hurricane"], ("no scenario 'hurricane'",)),
    (
        "fly: realtime on a real link",
        [*FLY, "--connect", "udpin:127.0.0.1:9", "--realtime"],
        ("--realtime is for the built-in mock",),
    ),
    (
        "fly: scenario on a real link",
        [*FLY, "--connect", "udpin:127.0.0.1:9", "--scenario", "wind"],
        ("--scenario is for the built-in mock", "mavdq sim --scenario"),
    ),
    (
        "fly: seed on a real link",
        [*FLY, "--connect", "udpin:127.0.0.1:9", "--seed", "0"],
        ("--seed is for the built-in mock",),
    ),
    (
        "identify: scenario on a real link",
        ["identify", "--connect", "udpin:127.0.0.1:9", "--scenario", "wind"],
        ("--scenario is for the built-in mock",),
    ),
    ("identify: sysid without connect", ["identify", "--sysid", "3"], ("--sysid needs --connect",)),
    ("identify: min-vaf over 100", ["identify", "--min-vaf", "150"], ("--min-vaf 150: expected",)),
    ("identify: min-vaf below 0", ["identify", "--min-vaf", "-5"], ("--min-vaf -5: expected",)),
    (
        "fly: a torque-level config over a link",
        [*FLY, "--config", "paper-table1", "--connect", "udpin:127.0.0.1:9"],
        ("input: torque flies only on the built-in mock",),
    ),
    ("fly: mavsdk on the mock", [*FLY, "--backend", "mavsdk"], ("--backend mavsdk needs",)),
    ("fly: bad backend", [*FLY, "--backend", "mavros"], ("invalid choice: 'mavros'",)),
    ("analyze: no config", ["analyze"], ("required: config",)),
    (
        "analyze: a mission",
        ["analyze", str(HOVER)],
        ("input: missing required key", "this is a mission (mavdq fly MISSION)"),
    ),
    (
        "analyze: the mock's plant config",
        ["analyze", "mock-x650"],
        ("this is the mock's plant and scenarios (mavdq sim --config)",),
    ),
    ("sim: bad autopilot", ["sim", "--autopilot", "inav"], ("invalid choice: 'inav'",)),
    ("sim: negative speed", ["sim", "--speed", "-1"], ("--speed -1.0: expected a positive",)),
    ("sim: infinite speed", ["sim", "--speed", "inf"], ("--speed inf: expected a positive",)),
    ("sim: negative seed", ["sim", "--seed", "-2"], ("--seed -2",)),
    ("sim: bad local port", ["sim", "--local-port", "70000"], ("--local-port 70000",)),
    (
        "sim: local port with udpin",
        ["sim", "--listen", "udpin:127.0.0.1:14550", "--local-port", "5000"],
        ("--local-port is for a udpout link, not udpin:127.0.0.1:14550",),
    ),
    ("sim: bad listen", ["sim", "--listen", "serial:/dev/x"], ("--listen 'serial:/dev/x'",)),
    ("sim: listen port", ["sim", "--listen", "tcp:127.0.0.1:abc"], ("port 'abc'",)),
    ("sim: unknown scenario", ["sim", "--scenario", "hurricane"], ("no scenario 'hurricane'",)),
    ("sim: missing config", ["sim", "--config", "absent.yaml"], ("absent.yaml: no such file",)),
    ("preflight: no connect", ["preflight"], ("required: --connect",)),
    (
        "preflight: negative wait",
        ["preflight", "--connect", "udpin:127.0.0.1:9", "--wait", "-1"],
        ("--wait -1",),
    ),
    (
        "preflight: zero measure",
        ["preflight", "--connect", "udpin:127.0.0.1:9", "--measure", "0"],
        ("--measure 0",),
    ),
    (
        "preflight: sysid",
        ["preflight", "--connect", "udpin:127.0.0.1:9", "--sysid", "300"],
        ("--sysid 300",),
    ),
    ("preflight: bad connect", ["preflight", "--connect", "COM3"], ("connection 'COM3'",)),
    (
        "preflight: MAVSDK's form of a link",
        ["preflight", "--connect", "udp://:14540"],
        ("that is MAVSDK's form; mavdq takes pymavlink's: udpin:0.0.0.0:14540",),
    ),
    (
        "preflight: MAVSDK's form of a TCP server",
        ["preflight", "--connect", "tcpin://0.0.0.0:5760"],
        ("tcp:HOST:PORT (mavdq connects to a TCP server; it does not listen on TCP)",),
    ),
    (
        "preflight: baud on udp",
        ["preflight", "--connect", "udpin:127.0.0.1:9", "--baud", "57600"],
        ("--baud 57600 is for a serial device",),
    ),
    (
        "preflight: missing settings",
        ["preflight", "--connect", "udpin:127.0.0.1:9", "--preflight-config", "absent.yaml"],
        ("absent.yaml: no such file",),
    ),
]


@pytest.mark.parametrize(("case", "argv", "words"), OPTION_CASES, ids=[c[0] for c in OPTION_CASES])
def test_a_bad_option(case: str, argv: list[str], words: tuple[str, ...], tmp_path: Path,
                      capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    if argv[:1] == ["fly"]:
        argv = [*argv, "--log-dir", str(tmp_path / "logs")]
    code, err = _run(argv, capsys)
    _one_line_exit_2(code, err, *words)


def test_outputs_that_cannot_be_written_are_refused_before_flying(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a_file = _text(tmp_path, b"x", "not-a-folder")
    code, err = _run([*FLY, "--log-dir", str(a_file)], capsys)
    _one_line_exit_2(code, err, "--log-dir", f"cannot be created, {a_file} is not a folder")
    code, err = _run([*FLY, "--log-dir", str(tmp_path), "--report", str(tmp_path)], capsys)
    _one_line_exit_2(code, err, "is a folder; expected a file name")
    report = a_file / "out.json"
    code, err = _run([*FLY, "--log-dir", str(tmp_path / "l"), "--report", str(report)], capsys)
    _one_line_exit_2(code, err, "--report", "is not a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["not-a-folder"]  # nothing made


UNWRITABLE = Path("/proc/mavdq-cannot-write-here")
"""refuses a new file whoever asks (root passes every mode-bit check)"""


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["identify", "--quiet", "--out", str(UNWRITABLE / "id.yaml")], "--out"),
        (["identify", "--quiet", "--out", str(UNWRITABLE.with_suffix(".yaml"))], "--out"),
        (["tune", "x650", "--out", str(UNWRITABLE.with_suffix(".yaml"))], "--out"),
        ([*FLY, "--log-dir", str(UNWRITABLE)], "--log-dir"),
        ([*FLY, "--report", str(UNWRITABLE.with_suffix(".json"))], "--report"),
    ],
    ids=["identify-folder", "identify-file", "tune", "fly-logs", "fly-report"],
)
def test_an_output_the_system_refuses_is_refused_before_anything_flies(
    argv: list[str], option: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    """Not only the mode bits: an identification flight flown for nothing is minutes of
    armed flight on a real vehicle."""
    monkeypatch.chdir(tmp_path)  # fly's default log folder, had the refusal not come
    started = time.monotonic()
    code, err = _run(argv, capsys)
    _one_line_exit_2(code, err, option, "cannot be created", "not writable")
    assert time.monotonic() - started < 5.0  # an identification flight takes longer
    assert list(tmp_path.iterdir()) == []


@pytest.mark.realtime
@pytest.mark.parametrize(
    "argv",
    [
        ["fly", "missions/absent.yaml"],
        ["fly", "missions/hover.yaml", "--seed", "x"],
        ["sim", "--speed", "inf"],
    ],
    ids=["missing mission", "argparse", "sim speed"],
)
def test_the_installed_command_exits_2_with_one_line(argv: list[str]) -> None:
    """Through the real entry point, as a pilot runs it."""
    proc = subprocess.run(
        [sys.executable, "-m", "mavdq", *argv],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    _one_line_exit_2(proc.returncode, proc.stderr)
    assert proc.stdout == ""
