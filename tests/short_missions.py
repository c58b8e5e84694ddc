"""Missions cut short for lockstep tests that fly many times (campaigns, figures, the
truth): a few seconds of mission each, on the shipped configs/x650.yaml.

``hover_short``: take-off to 0.6 m over 2 s (+1 s settle), hover 4 s whose steady window
opens at mission time 4 s. ``circle_short``: the same take-off, then a 1 m circle at 1 m
height, one lap in 4 s entered by a 1 s shaped move.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

CRITERIA = {"steady_max_abs": {"x": 0.15, "y": 0.10, "z": 0.05, "yaw_deg": 2.0}}
TAKEOFF = {"height_m": 0.6, "duration_s": 2.0, "settle_s": 1.0}
HOVER_STEADY_FROM_S = 4.0
"""the short hover's steady window opens here (mission time)"""

SHORT_HOVER: dict[str, Any] = {
    "name": "hover_short",
    "config": "../configs/x650.yaml",  # the shipped config, found from any folder
    "takeoff": TAKEOFF,
    "phases": [
        {"name": "hover", "kind": "hover", "at": {"north": 0.0, "east": 0.0, "height": 0.6},
         "duration_s": 4.0, "settle_s": 1.0},
    ],
    "criteria": CRITERIA,
}  # fmt: skip

SHORT_CIRCLE: dict[str, Any] = {
    "name": "circle_short",
    "config": "../configs/x650.yaml",
    "takeoff": {**TAKEOFF, "height_m": 1.0},
    "phases": [
        {"name": "circle", "kind": "circle", "center": {"north": 0.0, "east": 0.0, "height": 1.0},
         "radius_m": 1.0, "period_s": 4.0, "ramp_s": 1.0, "transition_s": 1.0,
         "duration_s": 4.0, "settle_s": 1.0},
    ],
    "criteria": {"steady_max_abs": {"x": 0.5, "y": 0.5, "z": 0.2, "yaw_deg": 5.0}},
}  # fmt: skip


def write_mission(folder: Path, mission: dict[str, Any]) -> Path:
    """``mission`` as ``folder/<name>.yaml``; its path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{mission['name']}.yaml"
    path.write_text(yaml.safe_dump(mission, sort_keys=False))
    return path


def hover_mission(
    config: str | Path,
    *,
    name: str = "hover_short",
    hover_s: float = 3.0,
    height_m: float = 0.6,
    settle_s: float | None = None,
    bounds: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Take-off to ``height_m`` over 2 s (+1 s settle), then hover ``hover_s`` on ``config``:
    the short hover every harness flies (settle ``min(1.5, hover_s / 2)`` unless given)."""
    return {
        "name": name,
        "description": f"take-off {height_m:g} m over 2 s, hover {hover_s:g} s",
        "config": str(config),
        "takeoff": {**TAKEOFF, "height_m": height_m},
        "phases": [
            {"name": "hover", "kind": "hover",
             "at": {"north": 0.0, "east": 0.0, "height": height_m}, "yaw_deg": 0.0,
             "duration_s": hover_s,
             "settle_s": min(1.5, hover_s / 2) if settle_s is None else settle_s},
        ],
        "criteria": {"steady_max_abs": bounds or CRITERIA["steady_max_abs"]},
    }  # fmt: skip


def write_short_hover(folder: Path) -> Path:
    return write_mission(folder, SHORT_HOVER)


def write_short_circle(folder: Path) -> Path:
    return write_mission(folder, SHORT_CIRCLE)
