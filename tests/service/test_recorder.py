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
from mavdq.control.types import Reference, VehicleState
from mavdq.service.loop import TickRecord
from mavdq.service.recorder import FlightRecorder

STATE = VehicleState((0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
HERE = Reference(position=(0.0, 0.0, -1.0))


@pytest.mark.realtime
async def test_closing_while_a_write_waits_for_a_thread_keeps_every_row(
    x650: ControllerConfig, tmp_path: Path
) -> None:
    controller = make_controller("paper", x650)
    controller.reset(STATE, HERE)
    setpoint = controller.update(STATE, HERE)
    recorder = await FlightRecorder(tmp_path / "flight.csv", controller, 0.01).start()
    recorder.observe_state(STATE)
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
