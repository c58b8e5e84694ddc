"""PX4's telemetry_status heartbeat flag as Commander's data link check reads it."""

from __future__ import annotations

import pytest

from mavdq.sim.autopilot.gcs_heartbeat import GcsHeartbeatStatus

TICK_S = 0.005
"""a 200 Hz control rate: its ticks fall exactly on the checks' due times (1.25 s apart)"""
BOOT_S = 100.0
"""the mock's clock at the autopilot's boot (a reboot keeps the clock running)"""
LOSS_S = 5.0


def _run(
    status: GcsHeartbeatStatus, start: float, end: float, heartbeat_at: float | None
) -> list[tuple[bool, float | None]]:
    """(connected, Commander's last-heard time) at each tick of ``start..end`` after boot."""
    seen = []
    for k in range(round((end - start) / TICK_S)):
        now = BOOT_S + start + (k + 1) * TICK_S
        beat = None if heartbeat_at is None else BOOT_S + heartbeat_at
        connected = status.connected(now, beat, LOSS_S)
        seen.append((connected, None if status.heard_at is None else status.heard_at - BOOT_S))
    return seen


def test_nothing_is_heard_before_the_first_ground_station_heartbeat() -> None:
    status = GcsHeartbeatStatus(BOOT_S)
    assert set(_run(status, 0.0, 10.0, None)) == {(False, None)}


def test_a_heartbeat_in_the_first_2_5_s_after_boot_counts_from_then_on() -> None:
    """CheckHeartbeats does nothing while ``t <= HEARTBEAT_TIMEOUT_US``; the first check
    after that still finds the early heartbeat within the timeout."""
    status = GcsHeartbeatStatus(BOOT_S)
    seen = _run(status, 0.0, 2.5, 0.3)
    assert {connected for connected, _ in seen} == {False}
    connected, heard = _run(status, 2.5, 2.5 + TICK_S, 0.3)[0]
    assert connected and heard == pytest.approx(2.5 + TICK_S, abs=1e-6)


def test_heartbeats_at_1_hz_are_each_seen_when_they_come() -> None:
    status = GcsHeartbeatStatus(BOOT_S)
    _run(status, 0.0, 3.0, None)
    for beat in range(3, 8):
        seen = _run(status, float(beat), beat + 1.0, float(beat))
        assert seen[0] == (True, pytest.approx(beat, abs=1e-6))
        assert all(c and h is not None and beat <= h <= beat + 1.0 + 1e-6 for c, h in seen)


def test_the_flag_outlives_the_last_heartbeat_until_the_check_after_its_timeout() -> None:
    """Checks at +1.25 s (still set) and +2.5 s (cleared: it runs at the tick after it fell
    due, past the timeout); the 1 Hz publications between carry the flag, so Commander
    last sees it at +2.25 s, and the link is lost LOSS_S after that, exactly."""
    status = GcsHeartbeatStatus(BOOT_S)
    _run(status, 0.0, 3.0, None)
    _run(status, 3.0, 4.0, 3.0)
    seen = _run(status, 4.0, 14.0, 4.0)
    heard = seen[-1][1]
    assert heard is not None and 6.25 <= heard <= 6.25 + 3 * TICK_S, heard
    settled = round(2.6 / TICK_S)  # from 6.6 s on, nothing moves it
    assert {h for _, h in seen[settled:]} == {heard}
    lost_at = next(4.0 + (k + 1) * TICK_S for k, (c, _) in enumerate(seen) if not c)
    assert lost_at == pytest.approx(heard + LOSS_S + TICK_S, abs=1e-6)  # elapsed > LOSS_S


def test_a_heartbeat_after_a_long_silence_is_seen_at_once() -> None:
    status = GcsHeartbeatStatus(BOOT_S)
    _run(status, 0.0, 3.0, None)
    _run(status, 3.0, 20.0, 3.0)
    assert status.connected(BOOT_S + 20.0, BOOT_S + 20.0, LOSS_S)
    assert status.heard_at == pytest.approx(BOOT_S + 20.0, abs=1e-6)


def test_a_heartbeat_inside_the_boot_gate_seen_at_a_later_tick_is_not_checked_then() -> None:
    """A HEARTBEAT stamped 2.499 s after boot, first seen by a tick at 2.502 s: PX4 skipped
    its forced check (inside the gate), so the flag comes from the periodic check at that
    tick, not from the heartbeat's own time."""
    status = GcsHeartbeatStatus(BOOT_S)
    for k in range(1, 834):  # 333 Hz to 2.499 s: no tick lands on 2.5 s
        assert not status.connected(BOOT_S + k * 0.003, None, LOSS_S)
    assert status.connected(BOOT_S + 2.502, BOOT_S + 2.499, LOSS_S)
    assert status.heard_at == pytest.approx(BOOT_S + 2.502, abs=1e-6)
