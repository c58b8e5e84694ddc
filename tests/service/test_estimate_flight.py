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


def _hover(
    tmp_path: Path,
    scenario: str,
    config: ControllerConfig | None = None,
    autopilot: str = "px4",
) -> dict[str, Any]:
    return fly_scenario(HOVER, scenario, tmp_path / scenario, config=config, autopilot=autopilot)


def _guarded(*, infer_steps: bool = True, consistency: bool = True) -> ControllerConfig:
    """x650.yaml's estimate guard with its step inference and/or its velocity observer off."""
    config = load_controller_config(X650)
    update: dict[str, float] = {}
    if not infer_steps:
        update["reset_min_step_m"] = 100.0
    if not consistency:
        update["velocity_consistency_rad_s"] = 0.0
    return config.model_copy(update={"estimate": config.estimate.model_copy(update=update)})


def test_a_half_metre_estimator_reset_moves_the_vehicle_less_than_10_cm(tmp_path: Path) -> None:
    report = _hover(tmp_path, "estimator_reset")
    estimate = report["samples"]["estimate"]
    assert estimate["resets"] == 1
    (event,) = estimate["reset_events"]
    assert event["step_ned_m"][0] == pytest.approx(0.5, abs=0.03)
    true_x = report["axes_true"]["x"]
    assert true_x["max_abs"] < 0.1  # against the truth, the whole flight after take-off
    assert report["passed"]


def test_px4s_reset_counter_announces_the_reset_without_the_step_inference(
    tmp_path: Path,
) -> None:
    """PX4 streams ODOMETRY, whose reset_counter changes with the reset: the guard takes
    the step on the counter's word alone."""
    report = _hover(tmp_path, "estimator_reset", _guarded(infer_steps=False))
    estimate = report["samples"]["estimate"]
    assert estimate["resets"] == 1
    (event,) = estimate["reset_events"]
    assert event["source"] == "counter"
    assert event["step_ned_m"][0] == pytest.approx(0.5, abs=0.03)
    assert report["axes_true"]["x"]["max_abs"] < 0.1


def test_unguarded_the_same_reset_carries_the_vehicle_half_a_metre(tmp_path: Path) -> None:
    """What the guard is for (and proof that the tests above can fail). On ArduPilot,
    which says nothing of a reset on the link."""
    unguarded = _guarded(infer_steps=False, consistency=False)
    report = _hover(tmp_path, "estimator_reset", unguarded, autopilot="ardupilot")
    assert report["autopilot"].startswith("ardupilot")
    assert report["samples"]["estimate"]["resets"] == 0
    assert report["axes_true"]["x"]["steady_max_abs"] > 0.4
    assert not report["passed"]


def test_an_inconsistent_wandering_estimate_is_flown_calmly(tmp_path: Path) -> None:
    """The `estimator` scenario: against its own estimate the hover meets the paper's
    bounds; unguarded it does not."""
    guarded = _hover(tmp_path, "estimator")
    unguarded = _hover(tmp_path, "estimator", _guarded(infer_steps=False, consistency=False))
    for axis, bound in (("x", 0.15), ("y", 0.10)):
        assert guarded["axes"][axis]["steady_max_abs"] < bound
    assert guarded["passed"] and not unguarded["passed"]
    assert guarded["samples"]["estimate"]["resets"] >= 1
