"""Errors against the truth: the built-in mock's plant knows where the vehicle really is,
and a flight on it reports ``axes_true`` beside ``axes`` and logs the true position.

Lockstep flights of a shortened hover (7 s of mission): on a perfect vehicle the two sets
of errors agree; with biased sensors (``noisy``: a position bias of (0.1, -0.05, 0.02) m
NED in configs/mock-x650.yaml) the controller holds the estimate on the reference and the
truth sits off it by that bias.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mavdq.config import load_controller_config
from mavdq.mission import load_mission
from mavdq.service.flight import FlightOutcome, FlightPlan, SilentUi
from mavdq.service.loop import LoopStats
from mavdq.service.recorder import COLUMNS
from mavdq.service.report import AxisResult, build_report
from mavdq.service.runner import LinkChoice, fly
from mavdq.service.truth import TRUTH_COLUMNS
from short_missions import HOVER_STEADY_FROM_S, write_short_hover

AXES = ("x", "y", "z", "yaw")
NOISY_POSITION_BIAS_NED = (0.1, -0.05, 0.02)
"""configs/mock-x650.yaml, scenarios.noisy.sensors.position_bias_m"""


def _fly(tmp_path: Path, config: Path, scenario: str, seed: int = 0) -> FlightOutcome:
    mission_path = write_short_hover(tmp_path)
    plan = FlightPlan(
        mission=load_mission(mission_path),
        mission_path=str(mission_path),
        config=load_controller_config(config),
        config_path=str(config),
        log_dir=tmp_path / scenario,
        arm_allowed=True,
        builtin_mock=True,
    )
    return fly(plan, LinkChoice(url=None, mock_scenario=scenario, mock_seed=seed), SilentUi())


def _steady_rows(outcome: FlightOutcome) -> list[dict[str, str]]:
    with (outcome.log_dir / "flight.csv").open() as source:
        rows = list(csv.DictReader(source))
    return [
        r for r in rows if r["phase"] == "hover" and float(r["mission_t"]) >= HOVER_STEADY_FROM_S
    ]


def test_calm_estimate_and_truth_errors_agree(tmp_path: Path, repo_root: Path) -> None:
    outcome = _fly(tmp_path, repo_root / "configs/x650.yaml", "calm")
    report = outcome.report
    assert set(report["axes_true"]) == set(report["axes"]) == set(AXES)
    for axis in AXES:
        estimate, truth = report["axes"][axis], report["axes_true"][axis]
        assert set(truth) == {"rms", "max_abs", "steady_max_abs"}
        for metric in truth:
            # m, or degrees for yaw: the same figures to well under a millimetre
            assert truth[metric] == pytest.approx(estimate[metric], abs=2e-4), (axis, metric)
    rows = _steady_rows(outcome)
    assert rows and set(TRUTH_COLUMNS) <= set(rows[0])
    for name in ("x", "y", "z", "yaw"):
        gap = max(abs(float(r[name]) - float(r[f"true_{name}"])) for r in rows)
        assert gap < 1e-4, name


def test_noisy_truth_differs_from_the_estimate_by_the_position_bias(
    tmp_path: Path, repo_root: Path
) -> None:
    outcome = _fly(tmp_path, repo_root / "configs/x650.yaml", "noisy", seed=1)
    assert outcome.report["samples"]["estimate"]["resets"] == 0  # noise is not a reset
    rows = _steady_rows(outcome)
    assert len(rows) > 200
    for k, name in enumerate(("x", "y", "z")):
        offset = np.mean([float(r[name]) - float(r[f"true_{name}"]) for r in rows])
        # 300 samples of 0.05 m noise: the mean is within 0.01 m of the bias
        assert offset == pytest.approx(NOISY_POSITION_BIAS_NED[k], abs=0.01), name
    # The controller holds the biased estimate near the reference (a few centimetres off:
    # the attitude bias is an acceleration-level offset), so the truth's error is the
    # estimate's minus the bias; the report's figures tell them apart.
    true_offset = np.mean([float(r["true_x"]) - float(r["ref_x"]) for r in rows])
    estimate_offset = np.mean([float(r["x"]) - float(r["ref_x"]) for r in rows])
    assert estimate_offset - true_offset == pytest.approx(NOISY_POSITION_BIAS_NED[0], abs=0.01)
    assert outcome.report["axes_true"]["x"]["rms"] > 0.1 > outcome.report["axes"]["x"]["rms"]


def test_no_truth_no_axes_true_key() -> None:
    """Against a real autopilot nothing knows the truth: the report has no ``axes_true``."""
    results = {axis: AxisResult(0.01, 0.02, 0.02) for axis in AXES}
    common: dict[str, Any] = dict(
        mission="m", config="c", autopilot="px4", passed=True, duration_s=1.0,
        results=results, loop_stats=LoopStats(), rate_hz=100.0, failsafes=[], misses=[],
    )  # fmt: skip
    assert "axes_true" not in build_report(**common)
    with_truth = build_report(**common, true_results=results)
    assert with_truth["axes_true"] == with_truth["axes"]
    assert not set(TRUTH_COLUMNS) & set(COLUMNS)  # only a recorder with truth adds them
    assert math.isfinite(with_truth["axes_true"]["x"]["rms"])
