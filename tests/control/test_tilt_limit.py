"""The config's tilt limit bounds the vehicle's tilt, not each angle alone, in flight.

PX4's MPC_TILTMAX_AIR and ArduPilot's ANGLE_MAX limit the tilt ``T``, ``cos T = cos φ
cos θ``; limits on roll and on pitch each let a diagonal reach 41° at 30°. A raw step to
a far diagonal target asks both channels for all they have at once.
"""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path

import pytest

from lockstep_harness import X650, _Quiet, mission_plan
from mavdq.config import load_controller_config
from mavdq.service.runner import LinkChoice, fly
from short_missions import write_mission

DIAGONAL_STEP = {
    "name": "diagonal_step",
    "description": "a raw step 5 m north and 5 m east at 1.5 m",
    "config": str(X650),
    "takeoff": {"height_m": 1.5, "duration_s": 3.0, "settle_s": 1.0},
    "phases": [
        {"name": "hold", "kind": "hover", "at": {"north": 0.0, "east": 0.0, "height": 1.5},
         "duration_s": 3.0, "settle_s": 1.0},
        {"name": "step", "kind": "step", "to": {"north": 5.0, "east": 5.0, "height": 1.5},
         "shape": "raw", "shape_s": 1.0, "duration_s": 5.0, "settle_s": 4.0},
    ],
    "criteria": {"steady_max_abs": {"x": 5.0, "y": 5.0, "z": 1.0, "yaw_deg": 10.0}},
}  # fmt: skip


def _tilts_deg(flight_csv: Path) -> list[float]:
    tilts = []
    with flight_csv.open() as f:
        for row in csv.DictReader(f):
            try:
                roll, pitch = float(row["roll"]), float(row["pitch"])
            except ValueError:  # a row before the first ATTITUDE
                continue
            if math.isfinite(roll) and math.isfinite(pitch):
                tilts.append(math.degrees(math.acos(math.cos(roll) * math.cos(pitch))))
    return tilts


PAPER_TABLE1 = X650.with_name("paper-table1.yaml")
"""torque level: the paper's own interface, on the mock's in-process torque input"""


@pytest.mark.parametrize(
    ("controller", "config", "below"),
    [
        ("paper", X650, 2.0),
        pytest.param("extended", X650, 2.0, marks=pytest.mark.slow),  # the same rule
        # Torque level holds the tilt's acceleration, which brakes before the limit:
        # 31.7° at 35° (a single axis of the same step flies 28.9°, per-angle limits gave
        # the diagonal 38.8°).
        ("paper", PAPER_TABLE1, 5.0),
    ],
    ids=["paper-rate", "extended-rate", "paper-torque"],
)
def test_a_diagonal_raw_step_keeps_the_vehicles_tilt_within_the_limit(
    tmp_path: Path, controller: str, config: Path, below: float
) -> None:
    """Flown near the limit (within ``below`` of it), the tilt overshoots it by no more than
    the rate loop's lag allows a single angle (per-angle limits gave 40.6° at 30°)."""
    limit = load_controller_config(config).limits.tilt_deg
    mission = write_mission(tmp_path, {**DIAGONAL_STEP, "config": str(config)})
    plan = replace(mission_plan(mission, tmp_path / "log", config), controller=controller)
    fly(plan, LinkChoice(url=None), _Quiet())
    flight_csv = tmp_path / "log" / "flight.csv"
    tilt = max(_tilts_deg(flight_csv))
    assert limit - below < tilt < limit + 1.5, tilt
