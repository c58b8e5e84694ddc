"""Per-axis errors against the mission's criteria, and the report JSON of DESIGN §5.

Errors are position minus reference in NED with z counted up (x north, y east,
z up), yaw in degrees. ``rms`` and ``max_abs`` cover every phase after take-off;
``steady_max_abs`` covers each phase after its settle time. ``axes`` is the estimate
(what the autopilot reported) minus the reference; ``axes_true``, only where the truth
is known (the built-in mock, :mod:`.truth`), is the true position and yaw minus the same
reference, same structure. The pass criteria judge ``axes``: the truth is for analysis,
a real flight has none. A figure nothing measured (a flight stopped before its first
steady window, no latency timed) is ``null``: JSON has no NaN.

``loop.latency_ms_p50/p99`` is the span ``loop.latency_span`` names: with mavdq's own
link, from the ATTITUDE handed to the control loop (already read from the socket and
parsed) to the setpoint handed to the socket. It leaves out the socket, the event loop
and the parser; benchmarks/bench_wire_latency.py measures the whole span on the wire.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from mavdq.mission import CompiledMission
from mavdq.mission.schema import TAKEOFF_PHASE, AxisBounds

if TYPE_CHECKING:
    from mavdq.control.types import Vec3
    from mavdq.service.loop import LoopStats

AXES = ("x", "y", "z", "yaw")


@dataclass
class ErrorLog:
    """Mission time and error per axis, one entry per flying tick."""

    t: list[float] = field(default_factory=list)
    errors: list[tuple[float, float, float, float]] = field(default_factory=list)

    def add(
        self, t: float, position_ned: Vec3, reference_ned: Vec3, yaw: float, ref_yaw: float
    ) -> None:
        yaw_error = (yaw - ref_yaw + math.pi) % (2 * math.pi) - math.pi
        self.errors.append(
            (
                position_ned[0] - reference_ned[0],
                position_ned[1] - reference_ned[1],
                -(position_ned[2] - reference_ned[2]),
                math.degrees(yaw_error),
            )
        )
        self.t.append(t)


@dataclass(frozen=True)
class AxisResult:
    rms: float
    max_abs: float
    steady_max_abs: float


def axis_results(log: ErrorLog, compiled: CompiledMission) -> dict[str, AxisResult]:
    t = np.asarray(log.t)
    e = np.asarray(log.errors).reshape(-1, 4)
    windows = [w for w in compiled.windows if w.name != TAKEOFF_PHASE]
    flying = np.zeros(t.size, dtype=bool)
    steady = np.zeros(t.size, dtype=bool)
    for w in windows:
        flying |= (t >= w.start) & (t < w.end)
        steady |= (t >= w.steady_from) & (t < w.end)
    out = {}
    for k, axis in enumerate(AXES):
        values = e[flying, k]
        steady_values = e[steady, k]
        out[axis] = AxisResult(
            rms=float(np.sqrt(np.mean(values**2))) if values.size else math.nan,
            max_abs=float(np.abs(values).max()) if values.size else math.nan,
            steady_max_abs=float(np.abs(steady_values).max()) if steady_values.size else math.nan,
        )
    return out


def _bound(bounds: AxisBounds, axis: str) -> float | None:
    return bounds.yaw_deg if axis == "yaw" else getattr(bounds, axis)


def judge(results: dict[str, AxisResult], compiled: CompiledMission) -> list[str]:
    """Every criterion the flight missed, as a sentence; empty when it passed."""
    criteria = compiled.mission.criteria
    misses = []
    for axis in AXES:
        unit = "°" if axis == "yaw" else " m"
        result = results[axis]
        limit = _bound(criteria.steady_max_abs, axis)
        if limit is not None and not result.steady_max_abs <= limit:
            if math.isnan(result.steady_max_abs):
                misses.append(f"{axis} steady |error|: not measured, no steady window flown")
            else:
                misses.append(
                    f"{axis} steady |error| {result.steady_max_abs:.3g}{unit} > {limit:g}{unit}"
                )
        limit = _bound(criteria.rms, axis)
        if limit is not None and not result.rms <= limit:
            if math.isnan(result.rms):
                misses.append(f"{axis} rms error: not measured, nothing of the mission flown")
            else:
                misses.append(f"{axis} rms error {result.rms:.3g}{unit} > {limit:g}{unit}")
    return misses


def json_ready(value: Any) -> Any:
    """``value`` with every non-finite float as None: JSON has no NaN (RFC 8259), and a
    figure nothing measured (no steady window flown, no latency) is null in report.json."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: json_ready(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(item) for item in value]
    return value


def percentile_ms(values_ns: list[int], q: float) -> float:
    return float(np.percentile(values_ns, q)) / 1e6 if values_ns else math.nan


def axes_json(results: dict[str, AxisResult]) -> dict[str, dict[str, float]]:
    """``axes`` (or ``axes_true``) of the report: the three figures per axis."""
    return {
        axis: {"rms": r.rms, "max_abs": r.max_abs, "steady_max_abs": r.steady_max_abs}
        for axis, r in results.items()
    }


def build_report(
    *,
    mission: str,
    config: str,
    autopilot: str,
    passed: bool,
    duration_s: float,
    results: dict[str, AxisResult],
    true_results: dict[str, AxisResult] | None = None,
    loop_stats: LoopStats,
    rate_hz: float,
    failsafes: list[str],
    misses: list[str],
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    report: dict[str, Any] = {
        "mission": mission,
        "config": config,
        "autopilot": autopilot,
        "passed": passed,
        "duration_s": duration_s,
        "axes": axes_json(results),
        **({"axes_true": axes_json(true_results)} if true_results is not None else {}),
        "loop": {
            "rate_hz": rate_hz,
            "achieved_rate_hz": loop_stats.achieved_rate_hz(),
            "ticks": loop_stats.ticks,
            "overruns": loop_stats.overruns,
            "late_ticks": loop_stats.late_ticks,
            "stale_ticks": loop_stats.stale_ticks,
            "tick_compute_us_p50": percentile_ms(loop_stats.compute_ns, 50) * 1e3,
            "latency_ms_p50": percentile_ms(loop_stats.latency_ns, 50),
            "latency_ms_p99": percentile_ms(loop_stats.latency_ns, 99),
            "latency_span": loop_stats.latency_span,
        },
        "failsafes": failsafes,
        "criteria_missed": misses,
    }
    if extra:
        report.update(extra)
    return report
