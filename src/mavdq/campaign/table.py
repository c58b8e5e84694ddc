"""A campaign's rows summed up over seeds, and the tables ``mavdq compare`` prints.

Per mission and scenario, per axis and controller: the RMS error against the shaped
reference and the steady-state max error, each as the mean and the 95th percentile over
the seeds. The primary figures are the errors against the truth (``axes_true``: where the
vehicle really was), not against the estimate it flew on (``axes``: what the pass
criteria judge), since a controller that tracks a biased estimate well is not flying
well; ``--errors estimate`` shows the other set. "best by" says how much lower the best
controller's mean is than the runner-up's, in per cent of the runner-up's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from mavdq.campaign.run import AXES, Row

if TYPE_CHECKING:
    from rich.console import Console

ErrorSet = Literal["axes_true", "axes"]
ERROR_SET_NAMES: dict[str, ErrorSet] = {"true": "axes_true", "estimate": "axes"}
"""``--errors`` choices"""
METRICS = ("rms", "steady_max_abs")
"""what the tables compare (``max_abs`` stays in the files)"""
RESOLUTION = {"x": 5e-4, "y": 5e-4, "z": 5e-4, "yaw": 5e-3}
"""below this difference (m, degrees for yaw: the tables' last digit) two means are a tie,
and no controller is "best by" a percentage of rounding noise"""


@dataclass(frozen=True)
class Stat:
    """One figure of one controller on one axis, over the seeds."""

    mean: float
    p95: float
    count: int


@dataclass(frozen=True)
class Margin:
    """The best controller on one figure and how far ahead of the runner-up it is."""

    best: str
    percent: float


@dataclass(frozen=True)
class Group:
    """One table: a mission in a scenario."""

    mission: str
    scenario: str
    controllers: tuple[str, ...]
    stats: dict[tuple[str, str, str], Stat]
    """(axis, controller, metric) -> the figure over seeds"""
    margins: dict[tuple[str, str], Margin]
    """(axis, metric) -> the best controller (absent with fewer than two controllers)"""
    passed: dict[str, tuple[int, int]]
    """controller -> (flights passed, flights)"""
    errors: dict[str, int]
    """controller -> flights that raised instead of reporting"""
    seeds: int


def figure(row: Row, errors: ErrorSet, axis: str, metric: str) -> float:
    value = row.get(f"{errors}.{axis}.{metric}", math.nan)
    return float(value) if isinstance(value, int | float) else math.nan


def percentile95(values: Sequence[float]) -> float:
    """The 95th percentile, linear between order statistics (numpy's default)."""
    import numpy as np

    return float(np.percentile(values, 95)) if values else math.nan


def _first_seen(rows: Sequence[Row], key: str) -> list[str]:
    seen: dict[str, None] = {}
    for row in rows:
        seen.setdefault(str(row[key]), None)
    return list(seen)


def aggregate(rows: Sequence[Row], errors: ErrorSet = "axes_true") -> list[Group]:
    """The tables of ``rows``: missions, scenarios and controllers in the order they
    first appear (the plan's order)."""
    groups = []
    for mission in _first_seen(rows, "mission"):
        of_mission = [r for r in rows if r["mission"] == mission]
        for scenario in _first_seen(of_mission, "scenario"):
            here = [r for r in of_mission if r["scenario"] == scenario]
            groups.append(_group(mission, scenario, here, errors))
    return groups


def _group(mission: str, scenario: str, rows: Sequence[Row], errors: ErrorSet) -> Group:
    controllers = tuple(_first_seen(rows, "controller"))
    stats: dict[tuple[str, str, str], Stat] = {}
    passed: dict[str, tuple[int, int]] = {}
    raised: dict[str, int] = {}
    for controller in controllers:
        mine = [r for r in rows if r["controller"] == controller]
        passed[controller] = (sum(bool(r["passed"]) for r in mine), len(mine))
        raised[controller] = sum(bool(r.get("error")) for r in mine)
        for axis in AXES:
            for metric in METRICS:
                values = [figure(r, errors, axis, metric) for r in mine]
                finite = [v for v in values if math.isfinite(v)]
                mean = math.fsum(finite) / len(finite) if finite else math.nan
                stats[axis, controller, metric] = Stat(mean, percentile95(finite), len(finite))
    margins: dict[tuple[str, str], Margin] = {}
    for axis in AXES:
        for metric in METRICS:
            ranked = sorted(
                (stats[axis, c, metric].mean, c)
                for c in controllers
                if math.isfinite(stats[axis, c, metric].mean)
            )
            if len(ranked) >= 2 and ranked[1][0] - ranked[0][0] >= RESOLUTION[axis]:
                (best, name), (runner_up, _) = ranked[0], ranked[1]
                margins[axis, metric] = Margin(name, 100.0 * (runner_up - best) / runner_up)
    seeds = len({r["seed"] for r in rows})
    return Group(mission, scenario, controllers, stats, margins, passed, raised, seeds)


def _value(value: float, axis: str) -> str:
    if not math.isfinite(value):
        return "—"
    return f"{value:.2f}°" if axis == "yaw" else f"{value:.3f} m"


def render(groups: Sequence[Group], console: Console, errors: ErrorSet = "axes_true") -> None:
    """One rich table per group, on ``console``."""
    from rich.table import Table

    what = (
        "errors against the truth (axes_true)"
        if errors == "axes_true"
        else "errors against the estimate (axes)"
    )
    for group in groups:
        table = Table(
            title=f"{group.mission} · {group.scenario}: {what}, "
            f"mean and p95 over {group.seeds} seed{'s' if group.seeds != 1 else ''}",
            caption=_caption(group),
            caption_justify="left",
        )
        table.add_column("axis")
        table.add_column("controller")
        for header in ("rms mean", "rms p95", "steady max mean", "steady max p95"):
            table.add_column(header, justify="right")
        table.add_column("best by", justify="right")
        for k, axis in enumerate(AXES):
            if k:
                table.add_section()
            for controller in group.controllers:
                cells = [axis, controller]
                for metric in METRICS:
                    stat = group.stats[axis, controller, metric]
                    best = group.margins.get((axis, metric))
                    mark = best is not None and best.best == controller
                    for value in (stat.mean, stat.p95):
                        text = _value(value, axis)
                        cells.append(f"[bold green]{text}[/]" if mark else text)
                cells.append(_margins(group, axis, controller))
                table.add_row(*cells)
        console.print(table)


def _margins(group: Group, axis: str, controller: str) -> str:
    parts = []
    for metric, label in zip(METRICS, ("rms", "steady"), strict=True):
        margin = group.margins.get((axis, metric))
        if margin is not None and margin.best == controller:
            digits = 0 if margin.percent >= 10 else 1
            parts.append(f"{label} {margin.percent:.{digits}f} %")
    return " · ".join(parts)


def _caption(group: Group) -> str:
    passed = ", ".join(f"{c} {p}/{n}" for c, (p, n) in group.passed.items())
    text = f"passed (the flights' own verdicts, on the estimate): {passed}"
    flights = {c: n for c, (_, n) in group.passed.items()}
    if len(set(flights.values())) > 1:
        text += "; the means are over different numbers of flights: " + ", ".join(
            f"{c} {n}" for c, n in flights.items()
        )
    raised = {c: n for c, n in group.errors.items() if n}
    if raised:
        text += "; flights that failed to fly: " + ", ".join(f"{c} {n}" for c, n in raised.items())
    if group.margins:
        text += (
            "\nbest by: how much lower the best mean is than the runner-up's "
            "(none where they differ by less than the last digit shown)"
        )
    return text
