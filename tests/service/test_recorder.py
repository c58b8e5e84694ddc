"""The flight log keeps every tick when the flight ends while a write is still waiting for
a thread, as it does on a loaded machine (aiofiles writes through the event loop's
thread pool)."""

from __future__ import annotations

import asyncio
import threading
from pathlib import Path

import pytest

from mavdq.config import ControllerConfig
from mavdq.control.registry import make_controller
from mavdq.control.types import Reference, Setpoint, VehicleState
from mavdq.service.loop import TickRecord
from mavdq.service.recorder import FlightRecorder

STATE = VehicleState((0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
HERE = Reference(position=(0.0, 0.0, -1.0))


async def _recording(
    config: ControllerConfig, path: Path, flush_period_s: float
) -> tuple[FlightRecorder, Setpoint]:
    """A started recorder of the paper's controller, and the setpoint of one tick."""
    controller = make_controller("paper", config)
    controller.reset(STATE, HERE)
    setpoint = controller.update(STATE, HERE)
    recorder = await FlightRecorder(path, controller, flush_period_s).start()
    recorder.observe_state(STATE)
    return recorder, setpoint


@pytest.mark.realtime
async def test_closing_while_a_write_waits_for_a_thread_keeps_every_row(
    x650: ControllerConfig, tmp_path: Path
) -> None:
    recorder, setpoint = await _recording(x650, tmp_path / "flight.csv", 0.01)
    for k in range(40):
        recorder(TickRecord(0.01 * k, 0.0, "hold", False, False, HERE, setpoint))
    loop = asyncio.get_running_loop()
    gate = threading.Event()
    busy = [loop.run_in_executor(None, gate.wait) for _ in range(64)]  # every worker taken
    try:
        await asyncio.sleep(0.05)  # the flush task's 0.01 s timer fires before this one...
        for _ in range(50):  # ...and in these loop turns it formats and hands on its write
            await asyncio.sleep(0)
        closing = asyncio.create_task(recorder.close())  # the flight ends meanwhile
        for _ in range(50):
            await asyncio.sleep(0)
    finally:
        gate.set()
        await asyncio.gather(*busy)
    await closing
    rows = (tmp_path / "flight.csv").read_text().splitlines()[1:]
    assert len(rows) == 40


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full (Linux)")
def test_a_log_that_cannot_be_written_in_flight_ends_the_log_not_the_flight(
    tmp_path: Path,
) -> None:
    """flight.csv and flight.tlog on a full disk (/dev/full: every write is ENOSPC once
    the file object flushes): each failure is one failsafe line, the vehicle flies its
    mission and lands, and the report, on another disk, says why it did not pass."""
    from lockstep_harness import mission_plan
    from mavdq.service.runner import LinkChoice, fly, write_report

    log_dir = tmp_path / "flight"
    log_dir.mkdir()
    for name in ("flight.csv", "flight.tlog"):
        (log_dir / name).symlink_to("/dev/full")
    plan = mission_plan(Path(__file__).resolve().parents[2] / "missions" / "hover.yaml", log_dir)
    lines: list[str] = []

    class Ui:
        def status(self, text: str) -> None:
            lines.append(text)

        def progress(self, *_args: object) -> None:
            pass

    outcome = fly(plan, LinkChoice(url=None), Ui())
    failed = [f for f in outcome.report["failsafes"] if f.startswith("log write failed")]
    assert len(failed) == 2, outcome.report["failsafes"]
    assert any("flight.csv: No space left on device" in f for f in failed), failed
    assert any("flight.tlog: No space left on device" in f for f in failed), failed
    assert "landed and disarmed" in lines
    assert outcome.report["passed"] is False and outcome.exit_code == 1
    assert outcome.report["axes"]["z"]["steady_max_abs"] < 0.05  # flown as ever
    report = tmp_path / "elsewhere" / "report.json"
    write_report(outcome, report)
    assert report.stat().st_size > 0


async def test_the_time_columns_keep_the_microsecond_far_from_boot(
    x650: ControllerConfig, tmp_path: Path
) -> None:
    """Over a real link ``t`` is the event loop's clock, seconds since boot: written to 6
    significant digits it had 0.1 s steps after 3 h up, and identification read a 10 ms
    loop as a 100 ms one."""
    recorder, setpoint = await _recording(x650, tmp_path / "flight.csv", 60.0)
    for k in range(3):
        recorder(TickRecord(17342.53 + 0.01 * k, 1234.56 + 0.01 * k, "hold", False, False,
                            HERE, setpoint))  # fmt: skip
    await recorder.close()
    rows = (tmp_path / "flight.csv").read_text().splitlines()[1:]
    stamps = [tuple(float(v) for v in row.split(",")[:2]) for row in rows]
    assert stamps == [pytest.approx((17342.53 + 0.01 * k, 1234.56 + 0.01 * k), abs=1e-6)
                      for k in range(3)]  # fmt: skip


async def test_every_value_is_written_as_the_per_cell_forms_write_it(
    x650: ControllerConfig, tmp_path: Path
) -> None:
    """A row is formatted in one call; its text is the per-cell forms' (``t`` to the
    microsecond, floats to 6 significant digits, NaN as ``nan``), and a row holding a
    value of another type is still written, cell by cell."""
    from mavdq.service import recorder as module

    recorder, setpoint = await _recording(x650, tmp_path / "flight.csv", 60.0)
    recorder.observe_state(
        VehicleState(
            (1e-7, -2.5, -1234567.0),
            (float("nan"), 0.1, -0.0),
            (1.0, 2.0, 3.0),
            (float("inf"), 1e300, -3.14159265),
        )
    )
    recorder(TickRecord(17342.53, 1.5, "hover", True, False, HERE, setpoint))
    recorder.observe_state(STATE)
    recorder(TickRecord(17342.54, 1.51, "idle", False, True, None, setpoint))
    rows = list(recorder._rows)
    odd = (*rows[0][:5], None, *rows[0][6:])  # None where a float belongs
    recorder._rows.append(odd)
    await recorder.close()
    lines = (tmp_path / "flight.csv").read_text().splitlines()[1:]
    assert lines == [module._line_by_cell(row).rstrip("\n") for row in (*rows, odd)]
    assert lines[0].split(",")[:8] == ["17342.530000", "1.500000", "hover", "1", "0", "1e-07",
                                       "-2.5", "-1.23457e+06"]  # fmt: skip
    assert lines[2].split(",")[5] == "None"
