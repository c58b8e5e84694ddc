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


SCENARIOS = load_mock_config(MOCK).scenario_names


@pytest.fixture(scope="module")
def calm(tmp_path_factory: pytest.TempPathFactory) -> list[float]:
    """The hover's errors in ``calm``: what every other scenario must change (flown once
    per worker; one test per scenario, so that no 20 s test is the suite's last)."""
    folder = tmp_path_factory.mktemp("calm")
    return _errors(fly_scenario(HOVER, "calm", folder, controller="nominal"))


def test_calm_is_a_named_scenario() -> None:
    assert "calm" in SCENARIOS


@pytest.mark.slow
@pytest.mark.parametrize("name", [name for name in SCENARIOS if name != "calm"])
def test_every_scenario_but_calm_changes_the_hovers_errors(
    name: str, calm: list[float], tmp_path: Path
) -> None:
    errors = _errors(fly_scenario(HOVER, name, tmp_path, controller="nominal"))
    change = max(abs(a - b) for a, b in zip(errors, calm, strict=True))
    assert change >= 1e-3, (name, errors, calm)
