"""``mavdq sim`` as a separate process for the tests that fly over real sockets.

One place for starting and stopping it, picking free loopback ports, and the short
hover mission those flights use.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

from mavdq.sim import process
from mavdq.sim.process import free_port
from mavdq.sim.process import stop_sim as stop
from short_missions import hover_mission, write_mission

__all__ = ["fly", "free_port", "start_sim", "stop", "write_short_hover"]

REPO = Path(__file__).resolve().parent.parent
X650 = REPO / "configs" / "x650.yaml"
MOCK_AUTOPILOT = REPO / "configs" / "mock-autopilot.yaml"
# The flights over sockets fly with a telemetry timeout of 0.5 s, not the shipped 0.2 s:
# on a loaded 2-core machine ATTITUDE gaps past 0.2 s were seen, and the failsafe fired in
# flights that test something else (safety/link_harness.py says the same).
WALL_CLOCK_TELEMETRY_TIMEOUT_S = 0.5
# The mock's boot delay and PX4's disarm-after-landing delay, shortened so tests are short.
ESTIMATOR_READY_S = 1.0
DISARM_LAND_S = 0.5


def start_sim(
    tmp_path: Path,
    autopilot: str,
    listen: str,
    *extra: str,
    params: dict[str, float] | None = None,
) -> subprocess.Popen[str]:
    """``mavdq sim`` with its boot and disarm delays shortened, once it is serving;
    ``params``: other parameter defaults."""
    config = yaml.safe_load(MOCK_AUTOPILOT.read_text())
    config[autopilot]["estimator_ready_s"] = ESTIMATOR_READY_S
    if autopilot == "px4":
        config["px4"]["params"]["COM_DISARM_LAND"]["value"] = DISARM_LAND_S
    for name, value in (params or {}).items():
        config[autopilot]["params"][name]["value"] = value
    autopilot_config = tmp_path / f"mock-autopilot-{autopilot}.yaml"
    autopilot_config.write_text(yaml.safe_dump(config))
    return process.start_sim(
        autopilot, listen, "--autopilot-config", str(autopilot_config), *extra, cwd=REPO
    )


def write_short_hover(tmp_path: Path, estimate_timeout_s: float | None = None) -> Path:
    """Take-off to 0.6 m over 2 s, hover 6 s: the shortest flight that settles, on
    configs/x650.yaml with the wall-clock telemetry timeout (and ``estimate_timeout_s``
    for its ``flight.estimate_timeout_s`` when given)."""
    config = yaml.safe_load(X650.read_text())
    config["failsafe"]["telemetry_timeout_s"] = WALL_CLOCK_TELEMETRY_TIMEOUT_S
    if estimate_timeout_s is not None:
        config["flight"]["estimate_timeout_s"] = estimate_timeout_s
    config_path = tmp_path / "x650-wall-clock.yaml"
    config_path.write_text(yaml.safe_dump(config, sort_keys=False))
    return write_mission(tmp_path, hover_mission(config_path, hover_s=6.0, settle_s=3.0))


def fly(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mavdq", "fly", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
