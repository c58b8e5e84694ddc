"""PX4's telemetry_status heartbeat flag as Commander's data link check reads it."""

from __future__ import annotations

import pytest

from mavdq.sim.autopilot.gcs_heartbeat import GcsHeartbeatStatus

TICK_S = 0.005
"""a 200 Hz control rate: its ticks fall exactly on the checks' due times (1.25 s apart)"""


def _run(
    status: GcsHeartbeatStatus, start: float, end: float, heartbeat_at: float | None
) -> list[float | None]:
    """Commander's last-heard time at each tick of ``start..end``."""
    seen = []
    for k in range(round((end - start) / TICK_S)):
        seen.append(status.update(start + (k + 1) * TICK_S, heartbeat_at))
    return seen


def test_nothing_is_heard_before_the_first_ground_station_heartbeat() -> None:
    status = GcsHeartbeatStatus()
    assert set(_run(status, 0.0, 5.0, None)) == {None}


def test_heartbeats_at_1_hz_are_each_seen_when_they_come() -> None:
    status = GcsHeartbeatStatus()
    for beat in range(5):
        heard = _run(status, float(beat), beat + 1.0, float(beat))
        assert heard[0] == pytest.approx(beat, abs=1e-6)
        assert all(h is not None and beat <= h <= beat + 1.0 + 1e-6 for h in heard)


def test_the_flag_outlives_the_last_heartbeat_until_the_check_after_its_timeout() -> None:
    """Checks at +1.25 s (still set) and +2.5 s (cleared: it runs at the tick after it fell
    due, past the timeout); the 1 Hz publications between carry the flag, so Commander
    last sees it at +2.25 s."""
    status = GcsHeartbeatStatus()
    _run(status, 0.0, 1.0, 0.0)
    heard = _run(status, 1.0, 10.0, 1.0)
    last = heard[-1]
    assert last is not None and 3.25 <= last <= 3.25 + 3 * TICK_S, last
    settled = round(2.6 / TICK_S)  # from 3.6 s on, nothing moves it
    assert set(heard[settled:]) == {last}


def test_a_heartbeat_after_a_long_silence_is_seen_at_once() -> None:
    status = GcsHeartbeatStatus()
    _run(status, 0.0, 20.0, 0.0)
    assert status.update(20.0, 20.0) == pytest.approx(20.0, abs=1e-6)
