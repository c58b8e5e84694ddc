"""One flight's figures, in the paper's layout, from its log folder (``mavdq fly`` writes
``flight.csv`` and ``report.json`` there: :mod:`mavdq.service.recorder`,
:mod:`mavdq.service.runner`).

* ``positions.png``: x (north), y (east) and height against mission time, the estimate
  the controller flew on and, from the built-in mock, the truth; references dashed;
  phases shaded; in each steady window the pass criterion as a band about the
  reference; the report's metrics in a table beside;
* ``path_xy.png`` (missions with a circle): the path seen from above, east right, north up;
* ``attitude.png``: roll, pitch and yaw against time (yaw's reference dashed);
* ``inputs.png``: per channel ``u`` and its parts ``u_N`` (nominal) and ``u_R`` (robust).

The phases and the criteria come from ``report.json`` (its ``windows`` and ``criteria``);
without it the phases are the CSV's ``phase`` runs, and no band is drawn.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mavdq.errors import UserError
from mavdq.plots.canvas import LINE, PHASE_COLOURS, pyplot, save

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from numpy.typing import NDArray

CSV_NAME = "flight.csv"
REPORT_NAME = "report.json"
AXIS_NAMES = {"x": "x (north)", "y": "y (east)", "z": "height"}
CHANNEL_LABELS = {"x": "longitudinal (x)", "y": "lateral (y)", "yaw": "yaw", "z": "height (z)"}
NOT_FLYING = ("idle",)
"""the flight log's phases before the mission (not drawn)"""


@dataclass
class Window:
    name: str
    kind: str
    start: float
    steady_from: float
    end: float


@dataclass
class FlightLog:
    """A flight folder as the figures read it: columns by name, mission time from 0."""

    folder: Path
    columns: dict[str, NDArray[np.float64]]
    phases: list[str]
    report: dict[str, Any] = field(default_factory=dict)

    def has(self, name: str) -> bool:
        column = self.columns.get(name)
        return column is not None and bool(np.isfinite(column).any())

    @property
    def t(self) -> NDArray[np.float64]:
        return self.columns["mission_t"]

    def windows(self) -> list[Window]:
        """The mission's phases: from the report, else the CSV's phase runs."""
        listed = self.report.get("windows")
        if listed:
            return [
                Window(w["name"], w["kind"], w["start_s"], w["steady_from_s"], w["end_s"])
                for w in listed
            ]
        runs = []
        for name, start, end in _runs(self.phases, self.t):
            runs.append(Window(name, name, start, end, end))  # no steady window known
        return runs

    def bound(self, axis: str) -> float | None:
        """The mission's steady-state criterion on ``axis`` (m, or degrees for yaw)."""
        steady = self.report.get("criteria", {}).get("steady_max_abs", {})
        value = steady.get("yaw_deg" if axis == "yaw" else axis)
        return float(value) if value is not None else None


def is_flight(folder: Path) -> bool:
    return (folder / CSV_NAME).is_file()


DRAWN = (
    *(f"{kind}{axis}" for kind in ("", "ref_") for axis in ("x", "y", "z")),
    "roll", "pitch", "yaw", "ref_yaw",
    *(f"{kind}_{channel}" for kind in ("u", "uN", "uR") for channel in ("x", "y", "yaw", "z")),
)  # fmt: skip
"""the flight log's columns the figures draw (``true_*`` where the log has them)"""
WINDOW_KEYS = ("name", "kind", "start_s", "steady_from_s", "end_s")


def read_flight(folder: Path) -> FlightLog:
    """``flight.csv`` (rows from the mission's start on) and ``report.json`` if there."""
    path = folder / CSV_NAME
    try:
        with path.open(encoding="utf-8", newline="") as source:
            reader = csv.reader(source)
            header = next(reader)
            rows = [row for row in reader if len(row) == len(header)]
    except (OSError, StopIteration) as exc:
        raise UserError(f"{path}: cannot read the flight log ({exc})") from None
    if "phase" not in header or "mission_t" not in header:
        raise UserError(f"{path}: not a mavdq flight log (no phase or mission_t column)")
    missing = [name for name in DRAWN if name not in header]
    if missing:
        raise UserError(f"{path}: not a mavdq flight log (no {', '.join(missing)} column)")
    phase_at = header.index("phase")
    flying = [row for row in rows if row[phase_at] not in NOT_FLYING]
    if not flying:
        raise UserError(f"{path}: the flight log has no row after the mission started")
    columns: dict[str, NDArray[np.float64]] = {}
    for k, name in enumerate(header):
        if k != phase_at:
            columns[name] = np.array([_number(row[k]) for row in flying], dtype=np.float64)
    report: dict[str, Any] = {}
    report_path = folder / REPORT_NAME
    if report_path.is_file():
        try:
            report = json.loads(report_path.read_text("utf-8"))
        except (OSError, ValueError) as exc:
            raise UserError(f"{report_path}: cannot read the report ({exc})") from None
        _check_report(report_path, report)
    return FlightLog(folder, columns, [row[phase_at] for row in flying], report)


def _check_report(path: Path, report: Any) -> None:
    """What the figures read of ``report.json``: an object, its windows complete."""
    if not isinstance(report, dict):
        raise UserError(f"{path}: not a report mavdq wrote (not a JSON object)")
    windows = report.get("windows")
    if windows is None:
        return
    if not isinstance(windows, list) or not all(
        isinstance(w, dict) and all(key in w for key in WINDOW_KEYS) for w in windows
    ):
        raise UserError(
            f"{path}: not a report mavdq wrote (each window needs {', '.join(WINDOW_KEYS)})"
        )


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _runs(phases: list[str], t: NDArray[np.float64]) -> Iterator[tuple[str, float, float]]:
    """(phase, start, end) of each run of equal phases."""
    start = 0
    for k in range(1, len(phases) + 1):
        if k == len(phases) or phases[k] != phases[start]:
            end = float(t[k]) if k < len(phases) else float(t[-1])
            yield phases[start], float(t[start]), end
            start = k


# --- figures ---------------------------------------------------------------------------


def draw_flight(log: FlightLog, out: Path, *, show: bool = False) -> list[Path]:
    """Every figure of the flight into ``out``; their paths."""
    plt = pyplot(show)
    out.mkdir(parents=True, exist_ok=True)
    figures = [("positions.png", _positions(plt, log))]
    if any(w.kind == "circle" for w in log.windows()) or _moves_in_plane(log):
        figures.append(("path_xy.png", _path(plt, log)))
    figures.append(("attitude.png", _attitude(plt, log)))
    figures.append(("inputs.png", _inputs(plt, log)))
    paths = [save(figure, out / name) for name, figure in figures]
    if show:
        plt.show()
    for _, figure in figures:
        plt.close(figure)
    return paths


def _moves_in_plane(log: FlightLog) -> bool:
    """Without the report's phases: a reference that travels in x and y both draws a path."""
    if log.report.get("windows"):
        return False
    spans = [np.nanmax(log.columns[c]) - np.nanmin(log.columns[c]) for c in ("ref_x", "ref_y")]
    return all(span > 0.2 for span in spans)


def _title(log: FlightLog, what: str) -> str:
    report = log.report
    if not report:
        return f"{log.folder.name}: {what}"
    verdict = "passed" if report.get("passed") else "failed"
    return (
        f"{report.get('mission', '?')} on {report.get('autopilot', '?')} "
        f"({report.get('config', '?')}, {verdict}): {what}"
    )


def _shade(ax: Axes, log: FlightLog, *, labels: bool) -> None:
    """Each phase a light band of its own colour; its name on top (``labels``)."""
    for k, window in enumerate(log.windows()):
        colour = PHASE_COLOURS[k % len(PHASE_COLOURS)]
        ax.axvspan(window.start, window.end, color=colour, alpha=0.6, lw=0, zorder=0)
        if labels:
            ax.text(
                (window.start + window.end) / 2,
                1.02,
                window.name,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=8,
            )
    mission_end = max((w.end for w in log.windows()), default=float(log.t[-1]))
    if float(log.t[-1]) > mission_end:
        ax.axvspan(mission_end, float(log.t[-1]), color="0.9", lw=0, zorder=0)
        if labels:
            ax.text(
                (mission_end + float(log.t[-1])) / 2, 1.02, "landing",
                transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=8,
            )  # fmt: skip


def _bands(ax: Axes, log: FlightLog, ref: NDArray[np.float64], bound: float | None) -> None:
    """The criterion ``|error| <= bound`` about the reference, in each steady window."""
    if bound is None:
        return
    t = log.t
    first = True
    for window in log.windows():
        if window.kind == "takeoff" or window.steady_from >= window.end:
            continue
        inside = (t >= window.steady_from) & (t < window.end)
        if not inside.any():
            continue
        ax.fill_between(
            t[inside], ref[inside] - bound, ref[inside] + bound, color="C2", alpha=0.25, lw=0,
            label="criterion (steady)" if first else None,
        )  # fmt: skip
        first = False


def _signal(log: FlightLog, name: str) -> NDArray[np.float64]:
    """A column as plotted: height up (``z`` is NED down), angles in degrees."""
    column = log.columns[name]
    if name in ("z", "ref_z", "true_z"):
        return -column
    if name in ("roll", "pitch", "yaw", "ref_yaw", "true_yaw"):
        return np.degrees(column)
    return column


def unwrapped_deg(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """An angle, degrees, without the jumps of a whole turn between samples (NaN kept):
    the reference yaw is logged per phase, and the waypoints mission's last phase starts
    at −90° where the leg before it ended at 270°, the same heading."""
    out = angle.copy()
    finite = np.isfinite(angle)
    out[finite] = np.unwrap(angle[finite], period=360.0)
    return out


def yaw_on_reference_branch(
    yaw_deg: NDArray[np.float64], ref_deg: NDArray[np.float64]
) -> NDArray[np.float64]:
    """A yaw, degrees, drawn within ±180° of its reference: the reference is not wrapped
    (a turn from 180° to 270° stays continuous), the estimate is, and drawn as logged a
    vehicle on its reference would show a full turn away from it."""
    wrapped = ref_deg + (yaw_deg - ref_deg + 180.0) % 360.0 - 180.0
    return np.where(np.isfinite(ref_deg), wrapped, yaw_deg)


def _positions(plt: Any, log: FlightLog) -> Figure:
    figure: Figure = plt.figure(figsize=(13, 8.5), layout="constrained")
    grid = figure.add_gridspec(3, 2, width_ratios=(3.0, 1.35))
    t = log.t
    axes: list[Axes] = []
    for k, axis in enumerate(("x", "y", "z")):
        ax: Axes = figure.add_subplot(grid[k, 0], sharex=axes[0] if axes else None)
        axes.append(ax)
        _shade(ax, log, labels=k == 0)
        ref = _signal(log, f"ref_{axis}")
        _bands(ax, log, ref, log.bound(axis))
        ax.plot(t, _signal(log, axis), color=LINE["estimate"], lw=1.0, label="estimate")
        if log.has(f"true_{axis}"):
            ax.plot(t, _signal(log, f"true_{axis}"), color=LINE["truth"], lw=1.0, label="truth")
        ax.plot(t, ref, color=LINE["reference"], lw=1.0, ls="--", label="reference")
        ax.set_ylabel(f"{AXIS_NAMES[axis]} (m)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("mission time (s)")
    figure.suptitle(_title(log, "positions against references"))
    table_ax: Axes = figure.add_subplot(grid[:, 1])
    _metrics_table(table_ax, log)
    return figure


def _metrics_table(ax: Axes, log: FlightLog) -> None:
    """The report's per-axis figures, the truth's where it has them, and the criteria."""
    ax.axis("off")
    axes = log.report.get("axes")
    if not axes:
        ax.text(0.5, 0.5, "no report.json", ha="center", va="center")
        return
    true = log.report.get("axes_true") or {}
    rows = []
    for axis in ("x", "y", "z", "yaw"):
        unit = "°" if axis == "yaw" else " m"
        digits = 2 if axis == "yaw" else 3
        bound = log.bound(axis)
        values = axes.get(axis, {})
        row = [
            axis,
            _fmt(values.get("rms"), digits, unit),
            _fmt(values.get("steady_max_abs"), digits, unit),
        ]
        if true:
            row += [
                _fmt(true.get(axis, {}).get("rms"), digits, unit),
                _fmt(true.get(axis, {}).get("steady_max_abs"), digits, unit),
            ]
        row.append(f"≤ {bound:g}{unit}" if bound is not None else "—")
        rows.append(row)
    labels = ["axis", "rms", "steady\nmax"]
    if true:
        labels += ["rms\n(truth)", "steady\n(truth)"]
    labels.append("criterion")
    table = ax.table(cellText=rows, colLabels=labels, loc="upper center", cellLoc="center")
    table.auto_set_font_size(False)
    table.set_fontsize(8)
    table.scale(1.0, 1.8)
    notes = [f"errors: position − reference; {'passed' if log.report.get('passed') else 'FAILED'}"]
    notes += [f"missed: {m}" for m in log.report.get("criteria_missed", [])]
    notes += [f"failsafe: {f}" for f in log.report.get("failsafes", [])]
    ax.text(0.0, 0.55, "\n".join(notes), fontsize=8, va="top", wrap=True)


def _fmt(value: object, digits: int, unit: str) -> str:
    if not isinstance(value, int | float) or not math.isfinite(value):
        return "—"
    return f"{value:.{digits}f}{unit}"


def _path(plt: Any, log: FlightLog) -> Figure:
    figure: Figure = plt.figure(figsize=(7, 7), layout="constrained")
    ax: Axes = figure.add_subplot()
    mission = np.ones(log.t.size, dtype=bool)
    windows = [w for w in log.windows() if w.kind != "takeoff"]
    if windows:
        mission = (log.t >= windows[0].start) & (log.t <= windows[-1].end)
    c = log.columns
    ax.plot(c["y"][mission], c["x"][mission], color=LINE["estimate"], lw=1.0, label="estimate")
    if log.has("true_x"):
        ax.plot(
            c["true_y"][mission], c["true_x"][mission], color=LINE["truth"], lw=1.0,
            label="truth",
        )  # fmt: skip
    ax.plot(
        c["ref_y"][mission], c["ref_x"][mission], color=LINE["reference"], lw=1.0, ls="--",
        label="reference",
    )  # fmt: skip
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("y (east, m)")
    ax.set_ylabel("x (north, m)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    figure.suptitle(_title(log, "path from above (after take-off)"), fontsize=9)
    return figure


def _attitude(plt: Any, log: FlightLog) -> Figure:
    figure: Figure = plt.figure(figsize=(11, 7.5), layout="constrained")
    axes = figure.subplots(3, 1, sharex=True)
    for k, (ax, name) in enumerate(zip(axes, ("roll", "pitch", "yaw"), strict=True)):
        _shade(ax, log, labels=k == 0)
        ref = unwrapped_deg(_signal(log, "ref_yaw"))
        angle = _signal(log, name)
        if name == "yaw":
            angle = yaw_on_reference_branch(angle, ref)
        ax.plot(log.t, angle, color=LINE["estimate"], lw=1.0, label="estimate")
        if name == "yaw":
            if log.has("true_yaw"):
                truth = yaw_on_reference_branch(_signal(log, "true_yaw"), ref)
                ax.plot(log.t, truth, color=LINE["truth"], lw=1.0, label="truth")
            ax.plot(log.t, ref, color=LINE["reference"], lw=1.0, ls="--", label="reference")
            _bands(ax, log, ref, log.bound("yaw"))
            ax.legend(loc="upper right", fontsize=8)
        ax.set_ylabel(f"{name} (°)")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("mission time (s)")
    figure.suptitle(_title(log, "Euler angles"))
    return figure


def _input_units(log: FlightLog) -> dict[str, str]:
    """The channel inputs' units: body-rate level over MAVLink, torque level (the paper's
    own interface) when the setpoints were torques. There the logged u is the paper's
    input of Eqs. 1-2, whose torque is I·b₂·u and lift m(g + b_z u_z)/tilt: the figure
    says which equation it drives, not N·m."""
    if log.has("sp_tx") and not log.has("sp_thrust"):
        return {"x": "θ_ch'' = b₂ u", "y": "φ'' = b₂ u", "yaw": "ψ'' = b_ψ u",
                "z": "ξ_z'' = b_z u"}  # fmt: skip
    return {"x": "rad/s", "y": "rad/s", "yaw": "rad/s", "z": "thrust − hover, 0..1"}


def _inputs(plt: Any, log: FlightLog) -> Figure:
    figure: Figure = plt.figure(figsize=(11, 9), layout="constrained")
    axes = figure.subplots(4, 1, sharex=True)
    units = _input_units(log)
    for k, (ax, channel) in enumerate(zip(axes, ("x", "y", "z", "yaw"), strict=True)):
        _shade(ax, log, labels=k == 0)
        ax.plot(log.t, log.columns[f"u_{channel}"], color="black", lw=1.0, label="u")
        ax.plot(log.t, log.columns[f"uN_{channel}"], color="C0", lw=0.9, label="u_N (nominal)")
        ax.plot(log.t, log.columns[f"uR_{channel}"], color="C1", lw=0.9, label="u_R (robust)")
        ax.set_ylabel(f"{CHANNEL_LABELS[channel]}\n({units[channel]})")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncols=3)
    axes[-1].set_xlabel("mission time (s)")
    figure.suptitle(_title(log, "channel inputs u = u_N + u_R"))
    return figure
