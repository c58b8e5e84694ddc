"""One flight of a campaign, in this process: the ``mavdq fly`` lockstep path on the
built-in mock (:func:`mavdq.service.runner.fly`), silent, without its tlog and CSV, and
its report flattened into one row.

Everything in the row is what ``mavdq fly`` with the same mission, config, controller,
``--scenario`` and ``--seed`` puts in its report: the same code flies it. What is left out
is what the wall clock decides (compute times, latencies, overruns), so that a row is the
same bit for bit wherever it was flown. The mock's configs are read once per process and
reused (:func:`_mock_configs`): a plant built from them is the one ``build_autopilot``
builds.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavdq.campaign.plan import CampaignPlan, FlightSpec

if TYPE_CHECKING:
    from mavdq.sim.autopilot.base import MockAutopilot
    from mavdq.sim.autopilot.config import AutopilotConfig, Flavour
    from mavdq.sim.physics.params import MockConfig

RowValue = str | int | float | bool
Row = dict[str, RowValue]
"""one flight of a campaign: its combination, its verdict and its report's numbers"""

AXES = ("x", "y", "z", "yaw")
METRICS = ("rms", "max_abs", "steady_max_abs")
ERROR_SETS = ("axes_true", "axes")
"""the report's two sets of per-axis errors: against the truth (primary) and the estimate"""
KEY_COLUMNS = ("mission", "controller", "scenario", "seed")
COLUMNS: tuple[str, ...] = (
    *KEY_COLUMNS,
    "passed",
    "error",
    "duration_s",
    "ticks",
    "late_ticks",
    "stale_ticks",
    "failsafes",
    "criteria_missed",
    *(f"{errors}.{axis}.{metric}" for errors in ERROR_SETS for axis in AXES for metric in METRICS),
)
"""a row's keys, in the order campaign.csv writes them"""
_INT_COLUMNS = ("seed", "ticks", "late_ticks", "stale_ticks")
_TEXT_COLUMNS = ("mission", "controller", "scenario", "error", "failsafes", "criteria_missed")


def column_type(name: str) -> type[RowValue]:
    """What a column holds (files.py reads campaign.csv back with it)."""
    if name == "passed":
        return bool
    if name in _INT_COLUMNS:
        return int
    return str if name in _TEXT_COLUMNS else float


def fly_one(plan: CampaignPlan, spec: FlightSpec, log_root: str | None = None) -> Row:
    """Fly ``spec`` of ``plan`` here and now; its row (a failed flight is a row too, with
    ``error`` saying why). ``log_root``: keep the flight's folder (tlog, CSV, report)
    under it, as ``mavdq fly`` writes one."""
    from mavdq.service.flight import FlightPlan, SilentUi
    from mavdq.service.runner import LinkChoice, fly, write_report

    entry = plan.mission(spec.mission)
    log_dir = Path(log_root or ".") / flight_folder(spec)
    flight_plan = FlightPlan(
        mission=entry.mission,
        mission_path=entry.mission_path,
        config=entry.config,
        config_path=entry.config_path,
        log_dir=log_dir,
        arm_allowed=True,
        # The mock's ArduPilot boots with GUID_OPTIONS 0 and GUID_TIMEOUT 3, as ArduPilot
        # does: set them as `fly --set-params` would, or no ArduPilot flight could fly.
        set_params=True,
        builtin_mock=True,
        controller=spec.controller,
        logs=log_root is not None,
    )
    link = LinkChoice(
        url=None,
        mock_autopilot=plan.autopilot,
        mock_scenario=spec.scenario,
        mock_seed=spec.seed,
        mock_builder=functools.partial(_build_mock, plan.autopilot, spec.scenario, spec.seed),
    )
    try:
        outcome = fly(flight_plan, link, SilentUi())
    except Exception as exc:  # one flight's failure (UserError too) is its row, not the campaign's
        return failed_row(spec, f"{type(exc).__name__}: {exc}")
    if log_root is not None:
        write_report(outcome, None)
    return report_row(spec, outcome.report)


def flight_folder(spec: FlightSpec) -> str:
    """The folder name of a flight kept with ``--logs``."""
    return f"{spec.mission}-{spec.controller}-{spec.scenario}-{spec.seed}"


def report_row(spec: FlightSpec, report: dict[str, Any]) -> Row:
    """The row of a flight whose report is ``report``."""
    loop = report["loop"]
    row: Row = {
        "mission": spec.mission,
        "controller": spec.controller,
        "scenario": spec.scenario,
        "seed": spec.seed,
        "passed": bool(report["passed"]),
        "error": "",
        "duration_s": float(report["duration_s"]),
        "ticks": int(loop["ticks"]),
        "late_ticks": int(loop["late_ticks"]),
        "stale_ticks": int(loop["stale_ticks"]),
        "failsafes": " | ".join(report["failsafes"]),
        "criteria_missed": " | ".join(report["criteria_missed"]),
    }
    for errors in ERROR_SETS:
        axes = report.get(errors) or {}
        for axis in AXES:
            values = axes.get(axis, {})
            for metric in METRICS:
                row[f"{errors}.{axis}.{metric}"] = float(values.get(metric, math.nan))
    return row


def failed_row(spec: FlightSpec, error: str) -> Row:
    """The row of a flight that raised instead of reporting."""
    row: Row = {name: math.nan for name in COLUMNS}
    row.update(
        mission=spec.mission,
        controller=spec.controller,
        scenario=spec.scenario,
        seed=spec.seed,
        passed=False,
        error=error,
        ticks=0,
        late_ticks=0,
        stale_ticks=0,
        failsafes="",
        criteria_missed="",
    )
    return row


@functools.cache
def _mock_configs(scenario: str) -> tuple[MockConfig, AutopilotConfig]:
    """The plant's config with ``scenario`` resolved and the autopilot face's config, read
    as ``build_autopilot`` reads them, once per process."""
    from mavdq.config.loader import resolve_path
    from mavdq.sim.autopilot import DEFAULT_PLANT_CONFIG_PATH, load_autopilot_config
    from mavdq.sim.autopilot.config import DEFAULT_CONFIG_PATH
    from mavdq.sim.physics import load_mock_config

    plant = load_mock_config(resolve_path(DEFAULT_PLANT_CONFIG_PATH), scenario=scenario)
    return plant, load_autopilot_config(DEFAULT_CONFIG_PATH)


def _build_mock(flavour: Flavour, scenario: str, seed: int) -> MockAutopilot[Any]:
    """``build_autopilot(flavour, scenario, seed)`` on the configs read once."""
    from mavdq.sim.autopilot import create_autopilot
    from mavdq.sim.physics import Plant

    plant_config, autopilot_config = _mock_configs(scenario)
    return create_autopilot(flavour, Plant(plant_config, seed=seed), autopilot_config)


# --- inside a process pool's worker ---------------------------------------------------

_worker_plan: CampaignPlan | None = None
_worker_logs: str | None = None


def init_worker(plan: CampaignPlan, log_root: str | None) -> None:
    """A pool worker's initializer: the plan arrives once, not with every flight. The
    worker leaves the terminal's process group, so Ctrl-C reaches only the campaign (which
    lets the flights in progress finish and stops), never a flight half-way."""
    import os

    global _worker_plan, _worker_logs
    _worker_plan, _worker_logs = plan, log_root
    os.setpgrp()


def fly_in_worker(spec: FlightSpec) -> Row:
    """:func:`fly_one` of the plan :func:`init_worker` was given."""
    assert _worker_plan is not None, "init_worker first"
    return fly_one(_worker_plan, spec, _worker_logs)
