"""The mock's stream scheduler: drift-free due times, and streams that ride on others."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot.streams import RIDING, StreamScheduler

ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
ODOMETRY = mavlink.MAVLINK_MSG_ID_ODOMETRY


def _run(scheduler: StreamScheduler, seconds: float, step_s: float) -> list[tuple[float, int]]:
    """What the mock's event loop sends: a pass at every physics step, due streams popped
    only when the scheduler says one is due (scheduler.py's ``_run_events``)."""
    sent: list[tuple[float, int]] = []
    for k in range(1, round(seconds / step_s) + 1):
        t = k * step_s
        if t + 1e-9 >= scheduler.next_due:
            sent.extend((t, msg_id) for msg_id in scheduler.pop_due(t))
    return sent


def test_odometry_rides_on_the_control_streams_at_its_own_rate() -> None:
    assert ODOMETRY in RIDING
    scheduler = StreamScheduler({ATTITUDE: 100.0, ODOMETRY: 30.0})
    scheduler.pop_due(0.0)
    assert scheduler.next_due == 0.01  # the rider's due time is no event of its own
    sent = _run(scheduler, 3.0, 0.001)
    attitude = [t for t, m in sent if m == ATTITUDE]
    odometry = [t for t, m in sent if m == ODOMETRY]
    assert len(attitude) == 300
    assert len(odometry) == 90  # 30 Hz kept
    assert set(odometry) <= set(attitude)  # every one at an instant ATTITUDE has anyway
    due = [k / 30.0 for k in range(1, 91)]
    assert all(0.0 <= t - d < 0.01 + 1e-9 for t, d in zip(odometry, due, strict=True))


def test_a_rider_with_no_stream_as_fast_keeps_instants_and_a_rate_of_its_own() -> None:
    alone = StreamScheduler({ODOMETRY: 30.0})
    assert alone.next_due == 0.0
    assert len([m for _, m in _run(alone, 3.0, 0.001) if m == ODOMETRY]) == 91
    slower = StreamScheduler({ATTITUDE: 5.0, ODOMETRY: 100.0})  # a client asked for 100 Hz
    sent = _run(slower, 3.0, 0.001)
    assert len([m for _, m in sent if m == ODOMETRY]) == 301  # (0 s, then every 10 ms to 3 s)
    assert len([m for _, m in sent if m == ATTITUDE]) == 16
    assert math.isinf(StreamScheduler({}).next_due)
