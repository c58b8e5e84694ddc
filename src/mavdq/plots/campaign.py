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
    rows = [r for r in campaign.rows if not r.get("error")]
    missions = list(dict.fromkeys(str(r["mission"]) for r in campaign.rows))
    figures = []
    for mission in missions:
        mine = [r for r in rows if r["mission"] == mission]
        figures.append((f"campaign-{_slug(mission)}.png", _mission_figure(plt, mission, mine)))
    paths = [save(fig, out / name) for name, fig in figures]
    if show:
        plt.show()
    for _, fig in figures:
        plt.close(fig)
    return paths


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "mission"


def _errors_of(rows: list[Row]) -> ErrorSet:
    has_truth = any(math.isfinite(figure(r, "axes_true", "x", "rms")) for r in rows)
    return "axes_true" if has_truth else "axes"


def _mission_figure(plt: Any, mission: str, rows: list[Row]) -> Figure:
    errors = _errors_of(rows)
    controllers = list(dict.fromkeys(str(r["controller"]) for r in rows))
    scenarios = list(dict.fromkeys(str(r["scenario"]) for r in rows))
    seeds = len({r["seed"] for r in rows})
    fig: Figure = plt.figure(figsize=(4.0 * len(AXES), 8.0), layout="constrained")
    grid = fig.subplots(len(METRICS), len(AXES), squeeze=False)
    width = 0.8 / max(1, len(controllers))
    for i, (metric, metric_label) in enumerate(METRICS):
        for j, axis in enumerate(AXES):
            ax: Axes = grid[i][j]
            for k, controller in enumerate(controllers):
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
                    box.set_facecolor(f"C{k}")
                    box.set_alpha(0.6)
                for median in boxes["medians"]:
                    median.set_color("black")
                for position, values in zip(positions, data, strict=True):
                    # the seeds themselves: a box of identical values is a line
                    ax.plot([position] * len(values), values, "o", color=f"C{k}", ms=3)
            ax.set_xticks(range(len(scenarios)), scenarios, rotation=30, ha="right")
            ax.set_xlim(-0.6, len(scenarios) - 0.4)
            ax.set_title(f"{axis}: {metric_label}", fontsize=10)
            ax.set_ylabel("degrees" if axis == "yaw" else "m")
            ax.grid(True, axis="y", alpha=0.3)
    handles = [
        plt.Rectangle((0, 0), 1, 1, facecolor=f"C{k}", alpha=0.6) for k in range(len(controllers))
    ]
    fig.legend(handles, controllers, loc="outside lower center", ncols=max(1, len(controllers)))
    what = "against the truth (axes_true)" if errors == "axes_true" else "against the estimate"
    fig.suptitle(f"{mission}: errors {what} over {seeds} seed{'s' if seeds != 1 else ''}")
    return fig
