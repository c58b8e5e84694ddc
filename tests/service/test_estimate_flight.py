"""Hovers in lockstep on the mock's navigation-estimate scenarios: a 0.5 m estimator reset
must not move the vehicle, and an inconsistent estimate must not make it wander."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from lockstep_harness import fly_scenario
from mavdq.config import load_controller_config
from mavdq.config.schema import ControllerConfig

REPO = Path(__file__).resolve().parents[2]
X650 = REPO / "configs" / "x650.yaml"
HOVER = REPO / "missions" / "hover.yaml"


def _hover(tmp_path: Path, scenario: str, config: ControllerConfig | None = None) -> dict[str, Any]:
    return fly_scenario(HOVER, scenario, tmp_path / scenario, config=config)


def _unguarded() -> ControllerConfig:
    config = load_controller_config(X650)
    estimate = config.estimate.model_copy(
        update={"reset_min_step_m": 100.0, "velocity_consistency_rad_s": 0.0}
    )
    return config.model_copy(update={"estimate": estimate})


def test_a_half_metre_estimator_reset_moves_the_vehicle_less_than_10_cm(tmp_path: Path) -> None:
    report = _hover(tmp_path, "estimator_reset")
    estimate = report["samples"]["estimate"]
    assert estimate["resets"] == 1
    (event,) = estimate["reset_events"]
    assert event["step_ned_m"][0] == pytest.approx(0.5, abs=0.03)
    true_x = report["axes_true"]["x"]
    assert true_x["max_abs"] < 0.1  # against the truth, the whole flight after take-off
    assert report["passed"]


def test_unguarded_the_same_reset_carries_the_vehicle_half_a_metre(tmp_path: Path) -> None:
    """What the guard is for (and proof that the test above can fail)."""
    report = _hover(tmp_path, "estimator_reset", _unguarded())
    assert report["samples"]["estimate"]["resets"] == 0
    assert report["axes_true"]["x"]["steady_max_abs"] > 0.4
    assert not report["passed"]


def test_an_inconsistent_wandering_estimate_is_flown_calmly(tmp_path: Path) -> None:
    """The `estimator` scenario: against its own estimate the hover meets the paper's
    bounds; unguarded it does not."""
    guarded = _hover(tmp_path, "estimator")
    unguarded = _hover(tmp_path, "estimator", _unguarded())
    for axis, bound in (("x", 0.15), ("y", 0.10)):
        assert guarded["axes"][axis]["steady_max_abs"] < bound
    assert guarded["passed"] and not unguarded["passed"]
    assert guarded["samples"]["estimate"]["resets"] >= 1
