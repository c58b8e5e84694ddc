"""A flight folder's time series for the fits: from ``flight.csv`` (a row per tick, what
``mavdq fly`` writes, :mod:`mavdq.service.recorder`) or, when only ``flight.tlog`` is there,
from the MAVLink itself (both directions are recorded: ATTITUDE and LOCAL_POSITION_NED in,
the SET_ATTITUDE_TARGET mavdq sent out), resampled at the setpoints as the CSV is.

Every channel is fitted on the airborne span, and each signal in the paper's channel
frame (DESIGN §1): ``θ_ch = -pitch`` for x, ``roll`` for y, heading-frame velocities,
height up. The rate loop works on FRD body rates, so the rate channels pair the body-rate
command with the measured body rate (``-q`` with ``-sp_q`` for x, ``p`` with ``sp_p`` for
y, ``r`` with ``sp_r`` for yaw): near hover these are the Euler rates of the model.
"""

from __future__ import annotations

import csv
import logging
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mavdq.errors import UserError
from mavdq.identify.fit import (
    ChannelFit,
    FitOptions,
    fit_height,
    fit_rate_channel,
    fit_translation,
)
from mavdq.link.codec import mavlink
from mavdq.link.tlog import read_tlog

log = logging.getLogger(__name__)

Array = NDArray[np.float64]
SIGNALS = (
    "t",
    "roll",
    "pitch",
    "yaw",
    "p",
    "q",
    "r",
    "z",
    "vx",
    "vy",
    "vz",
    "sp_p",
    "sp_q",
    "sp_r",
    "sp_thrust",
)
_NOT_FLYING = {"idle", "stopped", "landing"}
EXCITE_PREFIX = "excite "
"""an identification flight's excitation phases: ``excite x: doublets`` and so on
(:mod:`mavdq.identify.excited`)"""
REST_PHASE = "rest"
_AUTOPILOT_INVALID = mavlink.MAV_AUTOPILOT_INVALID
"""a ground station's HEARTBEAT (mavdq's own in the tlog)"""
_AUTOPILOT_ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
_HEARTBEAT_ID = (mavlink.MAVLINK_MSG_ID_HEARTBEAT,)
_TLOG_IDS = frozenset(
    (
        mavlink.MAVLINK_MSG_ID_HEARTBEAT,
        mavlink.MAVLINK_MSG_ID_ATTITUDE,
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
    )
)
"""the records :func:`_from_tlog` reads; the tlog's others are skipped undecoded"""
AIRBORNE_M = 0.1
"""above the first sample's height by this much: in the air (the ground contact is not
the model)"""


@dataclass(frozen=True)
class FlightSeries:
    """The airborne span of one flight at the loop rate, one array per signal."""

    signals: dict[str, Array]
    valid: NDArray[np.bool_]
    """False where the tick ran on a late or stale sample (the state did not move)"""
    dt: float
    source: str
    phases: NDArray[np.str_] | None = None
    """the flight log's ``phase`` per tick (None: read from a tlog, which has none)"""
    thrust_boosted: bool = False
    """the autopilot divides the commanded thrust by ``cos φ cos θ`` itself (ArduPilot's
    angle boost, ``AC_AttitudeControl_Multi::get_throttle_boosted``, which mavdq's
    GUID_OPTIONS bit 3 turns on), so the vertical thrust is the command as sent"""

    def __getitem__(self, name: str) -> Array:
        return self.signals[name]

    def excitation_window(self, channel: str) -> slice | None:
        """The ticks of ``channel``'s excitation in an identification flight (its doublets,
        its multisine and the rests after each), or None when the flight has none."""
        if self.phases is None:
            return None
        mine = np.char.startswith(self.phases, f"{EXCITE_PREFIX}{channel}:")
        idx = np.flatnonzero(mine)
        if idx.size == 0:
            return None
        end = int(idx[-1]) + 1
        while end < self.phases.size and self.phases[end] == REST_PHASE:
            end += 1
        return slice(int(idx[0]), end)

    def window(self, span: slice) -> FlightSeries:
        phases = None if self.phases is None else self.phases[span]
        signals = {c: v[span] for c, v in self.signals.items()}
        return FlightSeries(
            signals, self.valid[span], self.dt, self.source, phases, self.thrust_boosted
        )


class CoarseClock(UserError):
    """A flight log whose time column cannot tell its ticks apart."""


def load_flight(folder: Path) -> FlightSeries:
    """``folder``'s flight.csv, else its flight.tlog; UserError naming what is wrong. A
    path to a flight's ``flight.csv`` is its folder; a path to any ``.tlog`` is that tlog."""
    if folder.is_file() and folder.suffix == ".tlog":
        return _from_tlog(folder)
    if folder.is_file() and folder.name == "flight.csv":
        folder = folder.parent
    if not folder.is_dir():
        if folder.exists():
            raise UserError(f"{folder}: is not a flight folder, its flight.csv or a .tlog")
        raise UserError(f"{folder}: no such flight folder")
    csv_path = folder / "flight.csv"
    tlog_path = folder / "flight.tlog"
    if csv_path.is_file():
        try:
            series = _from_csv(csv_path)
        except CoarseClock as exc:
            if not tlog_path.is_file():
                raise
            log.warning("%s; fitting %s instead", exc, tlog_path.name)
            return _from_tlog(tlog_path)
        boosted = _ardupilot_by_report(folder / "report.json")
        if boosted is None and tlog_path.is_file():
            boosted = _ardupilot_by_tlog(tlog_path)
        return replace(series, thrust_boosted=bool(boosted))
    if tlog_path.is_file():
        return _from_tlog(tlog_path)
    raise UserError(f"{folder}: no flight.csv or flight.tlog in it (not a flight folder?)")


def _ardupilot_by_report(path: Path) -> bool | None:
    """Whether ``fly``'s report names ArduPilot as the autopilot (None: no readable report)."""
    import json

    try:
        autopilot = json.loads(path.read_text(encoding="utf-8"))["autopilot"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return str(autopilot).lower().startswith("ardupilot")


def _ardupilot_by_tlog(path: Path) -> bool | None:
    """Whether the first autopilot HEARTBEAT in the tlog is ArduPilot's (None: none read)."""
    try:
        for _, msg in read_tlog(path, _HEARTBEAT_ID):
            if msg.autopilot != _AUTOPILOT_INVALID:
                return bool(msg.autopilot == _AUTOPILOT_ARDUPILOT)
    except OSError:
        return None
    return None


def _from_csv(path: Path) -> FlightSeries:
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        missing = [
            c for c in (*SIGNALS, "phase", "late", "stale") if c not in (reader.fieldnames or [])
        ]
        if missing:
            raise UserError(f"{path}: not a mavdq flight log (no column {', '.join(missing)})")
        columns: dict[str, list[float]] = {c: [] for c in SIGNALS}
        flying: list[bool] = []
        good: list[bool] = []
        phases: list[str] = []
        for row in reader:
            try:
                values = {c: float(row[c]) for c in SIGNALS}
                late = row["late"] not in ("0", "") or row["stale"] not in ("0", "")
            except (TypeError, ValueError):
                break  # a truncated last line (the flight was cut): keep what came before
            for c in SIGNALS:
                columns[c].append(values[c])
            flying.append(row["phase"] not in _NOT_FLYING)
            good.append(not late)
            phases.append(row["phase"])
    if not flying:
        raise UserError(f"{path}: no rows")
    return _airborne(
        {c: np.array(v) for c, v in columns.items()},
        np.array(flying),
        np.array(good),
        f"{path}",
        np.array(phases, dtype=str),
    )


def _from_tlog(path: Path) -> FlightSeries:
    """The tlog resampled at each SET_ATTITUDE_TARGET: the newest ATTITUDE and
    LOCAL_POSITION_NED before it, as the control tick saw them."""
    att: tuple[float, ...] | None = None
    att_seen = -1
    pos: tuple[float, float, float, float] | None = None
    columns: dict[str, list[float]] = {c: [] for c in SIGNALS}
    good: list[bool] = []
    last_att_used = -2
    ardupilot: bool | None = None
    try:
        for stamp, msg in read_tlog(path, _TLOG_IDS):
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                if ardupilot is None and msg.autopilot != _AUTOPILOT_INVALID:
                    ardupilot = msg.autopilot == _AUTOPILOT_ARDUPILOT
            elif kind == "ATTITUDE":
                att = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
                att_seen += 1
            elif kind == "LOCAL_POSITION_NED":
                pos = (msg.z, msg.vx, msg.vy, msg.vz)
            elif att is not None and pos is not None and msg.type_mask & 0x80:
                values = (
                    stamp,
                    *att,
                    *pos,
                    msg.body_roll_rate,
                    msg.body_pitch_rate,
                    msg.body_yaw_rate,
                    msg.thrust,
                )
                for c, v in zip(SIGNALS, values, strict=True):
                    columns[c].append(float(v))
                good.append(att_seen != last_att_used)
                last_att_used = att_seen
    except OSError as exc:
        raise UserError(f"{path}: cannot read the tlog ({exc.strerror or exc})") from None
    if len(columns["t"]) < 2:
        raise UserError(
            f"{path}: the tlog holds no body-rate SET_ATTITUDE_TARGET with ATTITUDE and "
            "LOCAL_POSITION_NED (truncated, or not a mavdq flight?)"
        )
    signals = {c: np.array(v) for c, v in columns.items()}
    flying = signals["sp_thrust"] > 0.0
    series = _airborne(signals, flying, np.array(good), f"{path}")
    return replace(series, thrust_boosted=bool(ardupilot))


def _airborne(
    signals: dict[str, Array],
    flying: NDArray[np.bool_],
    good: NDArray[np.bool_],
    source: str,
    phases: NDArray[np.str_] | None = None,
) -> FlightSeries:
    """The span from lift-off (``AIRBORNE_M`` above the first height) to the last flying
    tick before the landing."""
    height = -signals["z"]
    ground = height[np.isfinite(height)][:1]
    ground_h = float(ground[0]) if ground.size else 0.0
    airborne = flying & np.isfinite(signals["sp_thrust"]) & (height > ground_h + AIRBORNE_M)
    idx = np.flatnonzero(airborne)
    if idx.size < 2:
        raise UserError(f"{source}: the vehicle never flew (no airborne rate-level ticks)")
    first, last = int(idx[0]), int(idx[-1]) + 1
    span = {c: v[first:last].astype(float) for c, v in signals.items()}
    valid = good[first:last] & airborne[first:last]
    for v in span.values():
        valid &= np.isfinite(v)
    t = span["t"]
    steps = np.diff(t)
    steps = steps[np.isfinite(steps)]
    if np.count_nonzero(steps == 0.0) > steps.size // 10:
        # Ticks are never simultaneous: a clock written with too few digits (mavdq wrote
        # t to 6 significant digits, 0.1 s steps on a machine up for hours).
        raise CoarseClock(
            f"{source}: its time stamps repeat (written with too few digits to tell the "
            "ticks apart), so no rate model can be fitted from it"
        )
    steps = steps[steps > 0]
    if steps.size == 0:
        raise UserError(f"{source}: no usable time stamps")
    dt = float(np.median(steps))
    return FlightSeries(span, valid, dt, source, None if phases is None else phases[first:last])


def channel_inputs(series: FlightSeries) -> dict[str, tuple[Array, Array]]:
    """Per rate channel ``(u, ω)``: commanded and measured rate in the channel's sign."""
    return {
        "x": (-series["sp_q"], -series["q"]),
        "y": (series["sp_p"], series["p"]),
        "yaw": (series["sp_r"], series["r"]),
    }


def identify_flight(
    series: FlightSeries,
    channels: tuple[str, ...] = ("x", "y", "yaw", "z"),
    options: FitOptions | None = None,
) -> dict[str, ChannelFit]:
    """Every requested channel's fits: ``x``/``y``/``yaw`` the rate loop, ``z`` height,
    and ``x-b1``/``y-b1`` the translation when x/y are asked for."""
    opts = options or FitOptions()
    fits: dict[str, ChannelFit] = {}
    for ch in channels:
        span = series.excitation_window(ch)
        fits.update(_channel_fits(ch, series if span is None else series.window(span), opts))
    return fits


def _channel_fits(ch: str, series: FlightSeries, opts: FitOptions) -> dict[str, ChannelFit]:
    """``ch``'s fits on ``series``: an identification flight's own window of that channel
    (fit on its first 70 %, judged on the rest of its multisine), else the whole flight."""
    fits: dict[str, ChannelFit] = {}
    dt, valid = series.dt, series.valid
    if ch in ("x", "y", "yaw"):
        u, omega = channel_inputs(series)[ch]
        fits[ch] = fit_rate_channel(
            ch, u, omega, dt, valid=valid, options=opts, detect_limit=ch == "yaw"
        )
    if ch in ("x", "y"):
        yaw = np.unwrap(np.where(np.isfinite(series["yaw"]), series["yaw"], 0.0))
        c, s = np.cos(yaw), np.sin(yaw)
        vx, vy = series["vx"], series["vy"]
        angle, speed = (-series["pitch"], c * vx + s * vy) if ch == "x" else (
            series["roll"], -s * vx + c * vy
        )  # fmt: skip
        fits[f"{ch}-b1"] = fit_translation(ch, angle, speed, dt, valid=valid, options=opts)
    if ch == "z":
        thrust = series["sp_thrust"]
        up_thrust = (
            thrust
            if series.thrust_boosted
            else thrust * np.cos(series["roll"]) * np.cos(series["pitch"])
        )
        fit = fit_height(up_thrust, -series["vz"], dt, valid=valid, options=opts)
        if series.thrust_boosted:
            note = "ArduPilot boosts the thrust by 1/(cos φ cos θ): fitted on the thrust as sent"
            fit = replace(fit, notes=(*fit.notes, note))
        fits["z"] = fit
    return fits
