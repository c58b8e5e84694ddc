"""A campaign's figures: per mission, box plots of each controller's errors over the
seeds, side by side per scenario: the RMS error (top row) and the steady-state max
(bottom row) on each axis. Errors against the truth (``axes_true``), as the tables of
``mavdq compare``, unless a campaign has none (then the estimate's, and the title says so).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavdq.campaign.files import Campaign
from mavdq.campaign.run import AXES, Row
from mavdq.campaign.table import ErrorSet, figure
from mavdq.plots.canvas import pyplot, save

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

METRICS = (("rms", "RMS error"), ("steady_max_abs", "steady-state max |error|"))


def draw_campaign(campaign: Campaign, out: Path, *, show: bool = False) -> list[Path]:
    """One figure per mission into ``out``: ``campaign-<mission>.png``; their paths."""
    plt = pyplot(show)
    out.mkdir(parents=True, exist_ok=True)
    missions = list(dict.fromkeys(str(r["mission"]) for r in campaign.rows))
    # One colour per controller in every figure, and one error set: the campaign's.
    controllers = list(dict.fromkeys(str(r["controller"]) for r in campaign.rows))
    errors = _errors_of([r for r in campaign.rows if not r.get("error")])
    figures = []
    for mission in missions:
        mine = [r for r in campaign.rows if r["mission"] == mission]
        fig = _mission_figure(plt, mission, mine, controllers, errors)
        figures.append((f"campaign-{_slug(mission)}.png", fig))
    paths = [save(fig, out / name) for name, fig in figures]
    if show:
        plt.show()
    for _, fig in figures:
        plt.close(fig)
    return paths


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "mission"


def _errors_of(rows: list[Row]) -> ErrorSet:
    """The truth's errors, unless the flights have only the estimate's (an older log)."""
    truth = any(math.isfinite(figure(r, "axes_true", "x", "rms")) for r in rows)
    estimate = any(math.isfinite(figure(r, "axes", "x", "rms")) for r in rows)
    return "axes" if estimate and not truth else "axes_true"


def _mission_figure(
    plt: Any, mission: str, flights: list[Row], palette: list[str], errors: ErrorSet
) -> Figure:
    """``flights``: the mission's rows, those that failed to fly too (named in the
    legend, so a controller none of whose flights flew is not silently missing)."""
    rows = [r for r in flights if not r.get("error")]
    controllers = list(dict.fromkeys(str(r["controller"]) for r in flights))
    scenarios = list(dict.fromkeys(str(r["scenario"]) for r in flights))
    seeds = len({r["seed"] for r in flights})
    failed = {c: sum(1 for r in flights if r["controller"] == c and r.get("error"))
              for c in controllers}  # fmt: skip
    fig: Figure = plt.figure(figsize=(4.0 * len(AXES), 8.0), layout="constrained")
    grid = fig.subplots(len(METRICS), len(AXES), squeeze=False)
    width = 0.8 / max(1, len(controllers))
    for i, (metric, metric_label) in enumerate(METRICS):
        for j, axis in enumerate(AXES):
            ax: Axes = grid[i][j]
            for k, controller in enumerate(controllers):
                colour = f"C{palette.index(controller)}"
                data, positions = [], []
                for s, scenario in enumerate(scenarios):
                    values = [
                        figure(r, errors, axis, metric)
                        for r in rows
                        if r["controller"] == controller and r["scenario"] == scenario
                    ]
                    finite = [v for v in values if math.isfinite(v)]
                    if finite:
                        data.append(finite)
                        positions.append(s - 0.4 + width * (k + 0.5))
                if not data:
                    continue
                boxes = ax.boxplot(
                    data, positions=positions, widths=width * 0.85, patch_artist=True,
                    manage_ticks=False,
                )  # fmt: skip
                for box in boxes["boxes"]:
                    box.set_facecolor(colour)
                    box.set_alpha(0.6)
                for median in boxes["medians"]:
                    median.set_color("black")
                for position, values in zip(positions, data, strict=True):
                    # the seeds themselves: a box of identical values is a line
                    ax.plot([position] * len(values), values, "o", color=colour, ms=3)
            ax.set_xticks(range(len(scenarios)), scenarios, rotation=30, ha="right")
            ax.set_xlim(-0.6, len(scenarios) - 0.4)
            ax.set_title(f"{axis}: {metric_label}", fontsize=10)
            ax.set_ylabel("degrees" if axis == "yaw" else "m")
            ax.grid(True, axis="y", alpha=0.3)
    handles = [
        plt.Rectangle((0, 0), 1, 1, facecolor=f"C{palette.index(c)}", alpha=0.6)
        for c in controllers
    ]
    labels = [f"{c} ({failed[c]} failed to fly)" if failed[c] else c for c in controllers]
    fig.legend(handles, labels, loc="outside lower center", ncols=max(1, len(controllers)))
    what = "against the truth (axes_true)" if errors == "axes_true" else "against the estimate"
    fig.suptitle(f"{mission}: errors {what} over {seeds} seed{'s' if seeds != 1 else ''}")
    return fig
