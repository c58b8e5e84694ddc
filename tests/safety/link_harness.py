"""What the link-safety tests share: ``mavdq sim`` and ``mavdq fly`` as processes, short
missions, a scripted faulty link for the in-process mock, and log checks.

Every process is started here with a timeout and killed in a ``finally`` by the test.
"""

from __future__ import annotations

import asyncio
import csv
import json
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml
from pymavlink import mavutil
from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.faults import FaultModel, FaultyLink, LinkMonitor, RelayThread
from mavdq.sim.process import READY_PREFIX
from short_missions import hover_mission, write_mission

REPO = Path(__file__).resolve().parents[2]
X650 = REPO / "configs" / "x650.yaml"
MOCK_AUTOPILOT = REPO / "configs" / "mock-autopilot.yaml"
GCS2 = 254  # a second ground station (QGroundControl, a pilot's tablet) on the same link
WATCHDOG_RESET = (42.0, 24.0, 71.0, 93.0)  # ArduPilot's watchdog test: the board resets
PX4_HOLD = (4 << 16) | (3 << 24)  # AUTO.LOITER in HEARTBEAT.custom_mode (px4_custom_mode.h)
PX4_POSCTL = 3 << 16  # POSCTL: the offboard-loss fallback of COM_OBL_RC_ACT 0 (the default)
PX4_OFFBOARD = 6 << 16  # OFFBOARD (main mode 6, no sub mode)


# --- files -----------------------------------------------------------------------------


WALL_CLOCK_TELEMETRY_TIMEOUT_S = 0.5
"""``failsafe.telemetry_timeout_s`` of the flights over sockets. The shipped 0.2 s sits just
above the ATTITUDE gaps of a loaded machine (about 170 ms, DESIGN §7); on a 2-core CI
machine that also runs other flights, gaps past 0.2 s were seen, and the failsafe fired in
flights that test something else. A freeze or a cut trips 0.5 s as well."""


def write_config(tmp_path: Path, name: str = "x650-test.yaml", **sections: dict) -> Path:
    """configs/x650.yaml with the wall-clock telemetry timeout and some keys of some
    sections replaced."""
    data = yaml.safe_load(X650.read_text())
    data["failsafe"]["telemetry_timeout_s"] = WALL_CLOCK_TELEMETRY_TIMEOUT_S
    for section, values in sections.items():
        data[section] = {**data[section], **values}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def write_hover(
    tmp_path: Path,
    *,
    hover_s: float = 3.0,
    height_m: float = 0.6,
    config: Path | None = None,
    bounds: dict[str, float] | None = None,
) -> Path:
    """Take-off to ``height_m`` over 2 s, then hover ``hover_s``: short flights (on
    ``write_config``'s x650 unless ``config`` is given)."""
    config = config or write_config(tmp_path, "x650-wall-clock.yaml")
    mission = hover_mission(config, hover_s=hover_s, height_m=height_m, bounds=bounds)
    return write_mission(tmp_path, mission)


def write_autopilot_config(tmp_path: Path, autopilot: str = "px4", **flavour: Any) -> Path:
    """The mock's config with its boot and disarm delays shortened so tests stay short."""
    data = yaml.safe_load(MOCK_AUTOPILOT.read_text())
    data[autopilot]["estimator_ready_s"] = 1.0
    data[autopilot]["reboot_s"] = 0.5
    if autopilot == "px4":
        data["px4"]["params"]["COM_DISARM_LAND"]["value"] = 0.5
    params = flavour.pop("params", {})
    data[autopilot].update(flavour)
    for name, value in params.items():
        data[autopilot]["params"][name]["value"] = value
    path = tmp_path / f"mock-autopilot-{autopilot}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


# --- processes -------------------------------------------------------------------------


def start_sim(
    tmp_path: Path, listen: str, *extra: str, autopilot: str = "px4", timeout_s: float = 20.0
) -> tuple[subprocess.Popen[str], str]:
    """``mavdq sim`` with short delays; returns the process and its ready line."""
    config = write_autopilot_config(tmp_path, autopilot)
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "mavdq", "sim", "--autopilot", autopilot, "--listen", listen),
            *("--autopilot-config", str(config), *extra),
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and proc.poll() is None:
        line = proc.stdout.readline()
        if line.startswith(READY_PREFIX):
            return proc, line.strip()
    proc.kill()
    _, err = proc.communicate()
    raise RuntimeError(f"mavdq sim did not start (rc={proc.returncode}): {err.strip()}")


def stop(proc: subprocess.Popen[str], timeout_s: float = 10.0) -> str:
    """SIGTERM (SIGKILL if it lingers); returns what it wrote to stderr."""
    if proc.poll() is None:
        proc.terminate()
    try:
        _, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err or ""


def fly_args(tmp_path: Path, mission: Path, url: str, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "mavdq",
        "fly",
        str(mission),
        "--connect",
        url,
        "--arm",
        "--report",
        str(tmp_path / "report.json"),
        "--log-dir",
        str(tmp_path / "flights"),
        *extra,
    ]


def fly(tmp_path: Path, mission: Path, url: str, *extra: str, timeout: float = 90.0):
    return subprocess.run(
        fly_args(tmp_path, mission, url, *extra),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def start_fly(tmp_path: Path, mission: Path, url: str, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        fly_args(tmp_path, mission, url, *extra),
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


class RelayedSim:
    """``mavdq sim`` behind a fault relay: ``relay``, the ``url`` mavdq connects to, ``proc``."""

    def __init__(self, relay: RelayThread, url: str, proc: subprocess.Popen[str]) -> None:
        self.relay = relay
        self.url = url
        self.proc = proc
        self.stderr = ""


@contextmanager
def relayed_sim(tmp_path: Path, *sim_extra: str, seed: int = 0) -> Iterator[RelayedSim]:
    with RelayThread(seed=seed) as relay:
        proc, _ = start_sim(tmp_path, f"udpout:127.0.0.1:{relay.relay.autopilot_port}", *sim_extra)
        sim = RelayedSim(relay, f"udpout:127.0.0.1:{relay.relay.client_port}", proc)
        try:
            yield sim
        finally:
            sim.stderr = stop(proc)


def wait_for(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(0.02)


def airborne(
    monitor: LinkMonitor, fly_proc: subprocess.Popen[str] | None = None
) -> Callable[[], bool]:
    """True once the relay has seen the vehicle armed and the flight well under way."""

    def check() -> bool:
        if fly_proc is not None and fly_proc.poll() is not None:
            raise AssertionError(f"mavdq fly ended early: {fly_proc.communicate()}")
        return monitor.armed

    return check


def command_long(command: int, *params: float, system: int = GCS2) -> bytes:
    """A COMMAND_LONG from another ground station, framed with pymavlink alone."""
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=mavlink.MAV_COMP_ID_MISSIONPLANNER)
    p = [*params, *([0.0] * (7 - len(params)))]
    return mavlink.MAVLink_command_long_message(1, 1, command, 0, *p).pack(mav)


# --- logs ------------------------------------------------------------------------------


def flight_dir(tmp_path: Path) -> Path:
    (folder,) = (tmp_path / "flights").iterdir()
    return folder


def read_report(tmp_path: Path) -> dict:
    return json.loads((tmp_path / "report.json").read_text())


def csv_rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "flight.csv").open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    assert reader.fieldnames is not None and "t" in reader.fieldnames
    return rows


def tlog_messages(folder: Path) -> list[Any]:
    """Every message of flight.tlog, read back with pymavlink as MAVExplorer reads it."""
    conn = mavutil.mavlink_connection(str(folder / "flight.tlog"), dialect="all")
    out = []
    try:
        while (msg := conn.recv_match()) is not None:
            if msg.get_type() != "BAD_DATA":
                out.append(msg)
    finally:
        conn.close()
    return out


def check_logs(folder: Path, report: dict) -> tuple[list[dict[str, str]], list[Any]]:
    """The flight log is complete: the CSV parses with one row per tick, the tlog reads back."""
    rows = csv_rows(folder)
    assert len(rows) == report["loop"]["ticks"], (len(rows), report["loop"])
    messages = tlog_messages(folder)
    kinds = {m.get_type() for m in messages}
    assert {"HEARTBEAT", "ATTITUDE", "SET_ATTITUDE_TARGET"} <= kinds, kinds
    return rows, messages


def from_mavdq(msg: Any) -> bool:
    return msg.get_srcSystem() == 255


# --- the in-process mock with a scripted faulty link --------------------------------------


class ScriptedLink(FaultyLink):
    """A FaultyLink whose ``script`` runs at virtual times counted from the first armed
    HEARTBEAT: ``[(seconds_after_arming, action(link, now))]``. ``inject`` reaches the mock
    past the faults, as another ground station would."""

    def __init__(
        self, inner: Any, script: list[tuple[float, Callable[[ScriptedLink, float], None]]]
    ) -> None:
        super().__init__(inner, FaultModel(seed=1))
        self.monitor = LinkMonitor()
        self.script = script
        self.armed_at: float | None = None

    def _on_bytes(self, data: bytes) -> None:
        self.monitor.observe("down", data)
        if self.armed_at is None and self.monitor.armed:
            loop = asyncio.get_running_loop()
            self.armed_at = loop.time()
            for after, action in self.script:
                loop.call_at(self.armed_at + after, lambda a=action: a(self, loop.time()))
        super()._on_bytes(data)

    def send(self, data: bytes) -> None:
        self.monitor.observe("up", data)
        super().send(data)

    def inject(self, data: bytes) -> None:
        self.inner.send(data)
