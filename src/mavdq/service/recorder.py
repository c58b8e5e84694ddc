"""The flight log: one CSV row per tick, written through aiofiles off the control path.

Rows are kept as tuples in the tick (no formatting on the hot path) and a
background task formats and writes them every ``flush_period_s``, a few rows
between two looks at the socket; close() writes the rest, so an interrupted
flight loses at most one flush period. A write that fails in flight (a full disk, a
pulled card) ends the log, not the flight: it is told once (``on_write_error``) and the
flight goes on to its landing and its report.
Columns: time, phase, state, reference, errors, u_N and u_R per channel,
setpoint, and the tick's flags (DESIGN §5); where the truth is known (the built-in
mock), the true position and yaw (:data:`~mavdq.service.truth.TRUTH_COLUMNS`); then the
controller's own ``log_columns``. Everything it reads of the controller is the contract
of :mod:`mavdq.control.base`.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import aiofiles

from mavdq.control.base import ERROR_STATE_SIZES, Controller
from mavdq.control.types import RateSetpoint, VehicleState
from mavdq.errors import UserError
from mavdq.model.channel_model import CHANNELS
from mavdq.service.loop import TickRecord
from mavdq.service.truth import TRUTH_COLUMNS, TrueState

if TYPE_CHECKING:
    from aiofiles.threadpool.text import AsyncTextIOWrapper

Row = tuple[object, ...]
"""one line of flight.csv, unformatted"""

_ERROR_COLUMNS = [f"e_{ch}{i}" for ch in CHANNELS for i in range(1, ERROR_STATE_SIZES[ch] + 1)]
COLUMNS = (
    ["t", "mission_t", "phase", "late", "stale"]
    + ["x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r"]
    + ["ref_x", "ref_y", "ref_z", "ref_yaw"]
    + _ERROR_COLUMNS
    + [f"u_{ch}" for ch in CHANNELS]
    + [f"uN_{ch}" for ch in CHANNELS]
    + [f"uR_{ch}" for ch in CHANNELS]
    + ["sp_p", "sp_q", "sp_r", "sp_thrust", "sp_tx", "sp_ty", "sp_tz", "sp_lift_n"]
)
_NAN4: tuple[float, ...] = (float("nan"),) * 4
FORMAT_CHUNK_ROWS = 8
"""Rows formatted at a time before the event loop may read the socket again: half a
second of rows formatted at once held it for 2-3 ms (measured in flight), and the
telemetry that arrived meanwhile waited for it."""


class FlightRecorder:
    """Collects tick rows and writes ``flight.csv`` in the flight's log folder."""

    def __init__(
        self,
        path: Path | None,
        controller: Controller,
        flush_period_s: float,
        *,
        truth: bool = False,
    ) -> None:
        """``path`` None keeps nothing (a campaign's flights need only their report);
        ``truth``: add the truth columns (fed by :meth:`observe_truth` each tick)."""
        self.path = path
        self.controller = controller
        self.flush_period_s = flush_period_s
        self.rows_written = 0
        self.write_error: str | None = None
        """why flight.csv stopped being written in flight (None: it did not)"""
        self.on_write_error: Callable[[str], None] | None = None
        self._keeping = path is not None
        self._rows: list[Row] = []
        self._file: AsyncTextIOWrapper | None = None
        self._task: asyncio.Task[None] | None = None
        self._pending_write: asyncio.Future[None] | None = None
        self._state: VehicleState | None = None
        self._truth = truth
        self._true: tuple[float, ...] = _NAN4
        self.columns = (*COLUMNS, *(TRUTH_COLUMNS if truth else ()), *controller.log_columns)
        self._no_extra = (float("nan"),) * len(controller.log_columns)
        self._line = _line_format(len(self.columns))

    async def start(self) -> FlightRecorder:
        if self.path is None:
            return self
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = await aiofiles.open(self.path, "w", encoding="utf-8")
            await self._file.write(",".join(self.columns) + "\n")
        except OSError as exc:  # before anything flies: refuse to fly without a log
            raise UserError(f"cannot write the flight log {self.path}: {exc.strerror}") from None
        self._task = asyncio.create_task(self._flush_loop(), name="flight log")
        return self

    def observe_state(self, state: VehicleState | None) -> None:
        self._state = state

    def observe_truth(self, true: TrueState | None) -> None:
        """The true state for the next row (a recorder made with ``truth=True``)."""
        self._true = (*true.position_ned, true.yaw) if true is not None else _NAN4

    def __call__(self, tick: TickRecord) -> None:
        if not self._keeping:
            return
        state = self._state
        s = (
            (*state.position_ned, *state.velocity_ned, *state.euler, *state.body_rates)
            if state is not None
            else (float("nan"),) * 12
        )
        ref = tick.reference
        r = (*ref.position, ref.yaw) if ref is not None else _NAN4
        if tick.phase in ("idle",) or ref is None:
            errors: tuple[float, ...] = (float("nan"),) * len(_ERROR_COLUMNS)
            u = uN = uR = _NAN4
            extra = self._no_extra
        else:
            status = self.controller.status()
            errors = tuple(v for ch in CHANNELS for v in status.errors[ch])
            u = tuple(status.channels[ch].u for ch in CHANNELS)
            uN = tuple(status.channels[ch].u_N for ch in CHANNELS)
            uR = tuple(status.channels[ch].u_R for ch in CHANNELS)
            extra = status.extra
        sp = tick.setpoint
        if isinstance(sp, RateSetpoint):
            spv = (*sp.body_rates, sp.thrust, *_NAN4)
        else:
            spv = (*_NAN4, *sp.torque_frd, sp.thrust_n)
        self._rows.append(
            (
                tick.t,
                tick.mission_t,
                tick.phase,
                int(tick.late),
                int(tick.stale),
                *s,
                *r,
                *errors,
                *u,
                *uN,
                *uR,
                *spv,
                *(self._true if self._truth else ()),
                *extra,
            )
        )

    async def flush(self, *, yielding: bool = True) -> None:
        """Format and write the rows collected so far; ``yielding`` lets the event loop
        run between every :data:`FORMAT_CHUNK_ROWS` rows (not needed once the flight is
        over)."""
        if self._file is None or not self._rows:
            return
        rows, self._rows = self._rows, []
        if yielding:
            chunks = []
            try:
                for start in range(0, len(rows), FORMAT_CHUNK_ROWS):
                    chunks.append(_lines(rows[start : start + FORMAT_CHUNK_ROWS], self._line))
                    await asyncio.sleep(0)  # a datagram that arrived meanwhile goes first
            except asyncio.CancelledError:
                self._rows[:0] = rows  # close() cancelled us: it writes them
                raise
            text = "".join(chunks)
        else:
            text = _lines(rows, self._line)
        # Shielded: close() may cancel the flush task while this write waits for a worker
        # thread; the write itself must still happen, and close() waits for it.
        write = asyncio.ensure_future(self._write(text, len(rows)))
        self._pending_write = write
        await asyncio.shield(write)

    async def _write(self, text: str, count: int) -> None:
        assert self._file is not None
        try:
            await self._file.write(text)
            await self._file.flush()
        except OSError as exc:
            self._failed(exc)
            return
        self.rows_written += count

    def _failed(self, exc: OSError) -> None:
        """A write failed: the log ends here (rows stop being kept), once, told."""
        if self.write_error is not None:
            return
        self.write_error = f"{self.path}: {exc.strerror or exc}"
        self._keeping = False
        self._rows.clear()
        if self.on_write_error is not None:
            self.on_write_error(self.write_error)

    async def _flush_loop(self) -> None:
        while True:
            await asyncio.sleep(self.flush_period_s)
            await self.flush()

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        if self._pending_write is not None:
            await self._pending_write  # a write the cancelled flush had handed on
            self._pending_write = None
        await self.flush(yielding=False)
        if self._file is not None:
            try:
                await self._file.close()  # flushes what the file object still buffers
            except OSError as exc:
                self._failed(exc)
            self._file = None


def _line_format(width: int) -> str:
    """One row's line as a format string, formatted in one call: for a row of ``t``,
    ``mission_t``, the phase, the two flags and then floats (everything the state, the
    reference, the setpoint and :class:`~mavdq.control.base.ControllerStatus` hold), the
    same text as :func:`_line_by_cell`. Per cell in Python, formatting was a tenth of a
    logged lockstep flight's CPU."""
    return "{:.6f},{:.6f},{},{},{}," + ",".join(("{:.6g}",) * (width - 5)) + "\n"


def _lines(rows: list[Row], line: str) -> str:
    out = []
    for row in rows:
        try:
            out.append(line.format(*row))
        except (TypeError, ValueError, IndexError):  # a value that is no float where one is
            out.append(_line_by_cell(row))
    return "".join(out)


def _line_by_cell(row: Row) -> str:
    # t and mission_t to the microsecond: over a real link t is the event loop's clock,
    # seconds since boot, and 6 significant digits of 17342.53 are 0.1 s steps.
    return f"{row[0]:.6f},{row[1]:.6f}," + ",".join(map(_cell, row[2:])) + "\n"


def _cell(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)
