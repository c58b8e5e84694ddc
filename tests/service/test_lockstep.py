"""The virtual-time event loop (service/lockstep.py): delivering many packets in one
``select`` flies the same flight, bit for bit, as one packet per loop iteration."""

from __future__ import annotations

import asyncio
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from lockstep_harness import mission_plan
from mavdq.link.codec import GCS_SYSTEM_ID
from mavdq.service import lockstep
from mavdq.service.runner import LinkChoice, fly
from short_missions import SHORT_CIRCLE, write_mission


class _Quiet:
    def status(self, text: str) -> None:
        pass

    def progress(self, *args: object) -> None:
        pass


def _flown(tmp_path: Path, name: str, scenario: str, counts: Counter[str]) -> tuple[bytes, bytes]:
    """The circle's flight.csv and tlog packets."""
    mission = write_mission(tmp_path / "missions", SHORT_CIRCLE)
    plan = mission_plan(mission, tmp_path / name)
    counts.clear()
    outcome = fly(plan, LinkChoice(url=None, mock_scenario=scenario, mock_seed=4), _Quiet())
    # flown to its end; its criteria are not this test's (the 4 s circle at 1.6 m/s in
    # turbulence stops within 1 s, and its yaw leaves the test mission's 5° for a moment)
    report = outcome.report
    assert not report["failsafes"], report["failsafes"]
    assert "mission not completed" not in report["criteria_missed"], report["criteria_missed"]
    tlog = (outcome.log_dir / "flight.tlog").read_bytes()
    return (outcome.log_dir / "flight.csv").read_bytes(), _without_stamps(tlog)


def _without_stamps(tlog: bytes) -> bytes:
    """A tlog's packets without the 8-byte wall-clock stamp before each, up to the last one
    mavdq sent: what arrives after it, while the log closes, depends on the wall clock."""
    packets, i = [], 0
    while i < len(tlog):
        i += 8
        length = tlog[i + 1] + (12 if tlog[i] == 0xFD else 8)
        packets.append(tlog[i : i + length])
        i += length
    last = max(k for k, packet in enumerate(packets) if packet[5] == GCS_SYSTEM_ID)
    return b"".join(packets[: last + 1])


@pytest.fixture
def counts(monkeypatch: pytest.MonkeyPatch) -> Counter[str]:
    """How many times the loop called ``select``, and how many packets were delivered."""
    counted: Counter[str] = Counter()
    select, deliver = lockstep._SimulatingSelector.select, lockstep.LockstepTransport.deliver

    def counting_select(self: lockstep._SimulatingSelector, timeout: float | None = None) -> Any:
        counted["selects"] += 1
        return select(self, timeout)

    def counting_deliver(self: lockstep.LockstepTransport, data: bytes) -> None:
        counted["packets"] += 1
        deliver(self, data)

    monkeypatch.setattr(lockstep._SimulatingSelector, "select", counting_select)
    monkeypatch.setattr(lockstep.LockstepTransport, "deliver", counting_deliver)
    return counted


@pytest.mark.parametrize("scenario", ["default", "turbulence"])
def test_a_batch_of_packets_per_select_flies_the_same_flight(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, counts: Counter[str], scenario: str
) -> None:
    batched_csv, batched_tlog = _flown(tmp_path, "batched", scenario, counts)
    batched = dict(counts)
    monkeypatch.setattr(lockstep, "MAX_BATCH", 1)
    single_csv, single_tlog = _flown(tmp_path, "single", scenario, counts)
    assert counts["selects"] >= counts["packets"]  # one packet per select at most
    assert batched["selects"] < batched["packets"] / 2  # most came in batches (1183 / 5426)
    assert batched_csv == single_csv
    assert batched_tlog == single_tlog


def test_file_io_run_inline_flies_the_same_flight_as_in_a_worker_thread(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, counts: Counter[str]
) -> None:
    """Unpaced, the flight log's writes run in ``run_in_executor`` itself: the same
    flight.csv and tlog, bit for bit, as with the writes in the executor's thread, and no
    worker thread is asked for."""
    handed: Counter[str] = Counter()
    to_executor = asyncio.BaseEventLoop.run_in_executor

    def counting(self: asyncio.BaseEventLoop, executor: Any, func: Any, *args: Any) -> Any:
        handed["executor"] += 1
        return to_executor(self, executor, func, *args)

    monkeypatch.setattr(asyncio.BaseEventLoop, "run_in_executor", counting)
    inline_csv, inline_tlog = _flown(tmp_path, "inline", "default", counts)
    assert handed["executor"] == 0
    monkeypatch.setattr(lockstep, "INLINE_FILE_IO", False)
    threaded_csv, threaded_tlog = _flown(tmp_path, "threaded", "default", counts)
    assert handed["executor"] > 10  # the open, the header, the flushes, the close
    assert inline_csv == threaded_csv
    assert inline_tlog == threaded_tlog


def test_an_inline_file_operation_that_fails_raises_where_it_is_awaited() -> None:
    """As the executor's future would: the error reaches the coroutine, the loop goes on."""
    from mavdq.service.lockstep import LockstepTransport, VirtualTimeEventLoop
    from mavdq.sim.autopilot import build_autopilot
    from mavdq.sim.lockstep import LockstepMock

    loop = VirtualTimeEventLoop(LockstepTransport(LockstepMock(build_autopilot("px4"))))

    def full_disk() -> None:
        raise OSError(28, "No space left on device")

    async def write() -> str:
        try:
            await loop.run_in_executor(None, full_disk)
        except OSError as exc:
            return str(exc.strerror)
        return "no error"

    try:
        assert loop.run_until_complete(write()) == "No space left on device"
    finally:
        loop.close()
