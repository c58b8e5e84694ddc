"""The virtual-time event loop (service/lockstep.py): delivering many packets in one
``select`` flies the same flight, bit for bit, as one packet per loop iteration."""

from __future__ import annotations

from pathlib import Path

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


def _flown(tmp_path: Path, name: str, scenario: str) -> tuple[bytes, bytes, int]:
    """The circle's flight.csv and tlog packets, and how many packets a ``select``
    delivered after its first."""
    _batched[0] = 0
    mission = write_mission(tmp_path / "missions", SHORT_CIRCLE)
    plan = mission_plan(mission, tmp_path / name)
    outcome = fly(plan, LinkChoice(url=None, mock_scenario=scenario, mock_seed=4), _Quiet())
    assert outcome.report["passed"], outcome.report["criteria_missed"]
    tlog = (outcome.log_dir / "flight.tlog").read_bytes()
    return (outcome.log_dir / "flight.csv").read_bytes(), _without_stamps(tlog), _batched[0]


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


_batched = [0]


@pytest.fixture
def counting(monkeypatch: pytest.MonkeyPatch) -> None:
    """Count the packets the selector delivers after the first of a ``select``."""
    deliver = lockstep.LockstepTransport.deliver

    def counted(self: lockstep.LockstepTransport, data: bytes) -> None:
        _batched[0] += 1
        deliver(self, data)

    batch = lockstep._SimulatingSelector._deliver_while_idle

    def while_idle(self: lockstep._SimulatingSelector) -> None:
        monkeypatch.setattr(lockstep.LockstepTransport, "deliver", counted)
        try:
            batch(self)
        finally:
            monkeypatch.setattr(lockstep.LockstepTransport, "deliver", deliver)

    monkeypatch.setattr(lockstep._SimulatingSelector, "_deliver_while_idle", while_idle)


@pytest.mark.parametrize("scenario", ["default", "turbulence"])
def test_a_batch_of_packets_per_select_flies_the_same_flight(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, counting: None, scenario: str
) -> None:
    batched_csv, batched_tlog, batched = _flown(tmp_path, "batched", scenario)
    monkeypatch.setattr(lockstep, "MAX_BATCH", 1)
    single_csv, single_tlog, single = _flown(tmp_path, "single", scenario)
    assert single == 0 and batched > 1000  # most packets came in batches
    assert batched_csv == single_csv
    assert batched_tlog == single_tlog
