"""Every named scenario of the mock does something to a flight (one that does nothing is
a scenario nobody can learn from: `gust` once fired while `fly` was still in preflight).

Flown with ``nominal`` (``u_R = 0``): the paper's compensator removes what `mass_error`
and `cg_offset` do to a hover to well under a millimetre, which is its point, not the
scenario's failing."""

from __future__ import annotations

from pathlib import Path

import pytest

from lockstep_harness import fly_scenario
from mavdq.sim.physics.params import load_mock_config

REPO = Path(__file__).resolve().parents[2]
HOVER = REPO / "missions" / "hover.yaml"
MOCK = REPO / "configs" / "mock-x650.yaml"


def _errors(report: dict) -> list[float]:
    return [report["axes_true"][axis][key] for axis in ("x", "y", "z", "yaw") for key in
            ("rms", "steady_max_abs")]  # fmt: skip


@pytest.mark.slow
def test_every_scenario_but_calm_changes_the_hovers_errors(tmp_path: Path) -> None:
    names = load_mock_config(MOCK).scenario_names
    assert "calm" in names
    calm = _errors(fly_scenario(HOVER, "calm", tmp_path / "calm", controller="nominal"))
    unchanged = []
    for name in names:
        if name == "calm":
            continue
        errors = _errors(fly_scenario(HOVER, name, tmp_path / name, controller="nominal"))
        if max(abs(a - b) for a, b in zip(errors, calm, strict=True)) < 1e-3:
            unchanged.append(name)
    assert unchanged == []
