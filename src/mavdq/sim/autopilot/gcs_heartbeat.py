"""When PX4's Commander last heard a ground station: the path a MAV_TYPE_GCS HEARTBEAT
takes to its data link check.

PX4-Autopilot:

* src/modules/mavlink/mavlink_receiver.cpp ``CheckHeartbeats``: nothing at all in the
  first ``HEARTBEAT_TIMEOUT_US`` after boot (``t <= TIMEOUT``: return). Then a HEARTBEAT
  forces a check at once; otherwise the receiver checks ``HEARTBEAT_TIMEOUT_US / 2``
  after the last check, at its first pass from then on, and
  ``telemetry_status.heartbeat_type_gcs`` is ``t <= HEARTBEAT_TIMEOUT_US + last GCS
  heartbeat``;
* msg/TelemetryStatus.msg: ``HEARTBEAT_TIMEOUT_US = 2500000`` (1.5 s in older releases);
* src/modules/mavlink/mavlink_main.cpp ``task_main``: ``telemetry_status`` is published
  at 1 Hz, or at once after a check changed it, stamped with the publication time;
* src/modules/commander/Commander.cpp ``dataLinkCheck``: each publication with
  ``heartbeat_type_gcs`` set moves ``_datalink_last_heartbeat_gcs`` to its timestamp, and
  the link is lost once ``hrt_elapsed_time`` of that is more than ``COM_DL_LOSS_T``.

So the flag outlives the last HEARTBEAT by about 2.5 s, and the loss comes about
``COM_DL_LOSS_T + 2.25`` s after it (the last 1 Hz publication before the check that
clears the flag), not ``COM_DL_LOSS_T``. A ground station heard in the first 2.5 s after
boot counts from then on.

A receiver pass comes some time after the check fell due, so the second check after the
last HEARTBEAT comes after the timeout, never on it. The mock's passes are its control
ticks, which can fall exactly on the due time: the check runs at the first tick *after*
it. Times are whole microseconds since boot, as PX4's ``hrt_abstime``, so no comparison
hangs on float rounding.
"""

from __future__ import annotations

HEARTBEAT_TIMEOUT_US = 2_500_000
"""msg/TelemetryStatus.msg HEARTBEAT_TIMEOUT_US"""
STATUS_PERIOD_US = 1_000_000
"""mavlink_main.cpp: telemetry_status at least this often"""


def _us(t: float) -> int:
    return round(t * 1e6)


class GcsHeartbeatStatus:
    """``telemetry_status.heartbeat_type_gcs`` of the mock's one MAVLink instance, and the
    time Commander last saw it set, for an autopilot booted at ``boot_t`` (the mock's
    clock). :meth:`connected` runs at the mock's control rate (the receiver's and the
    MAVLink main loop's passes)."""

    def __init__(self, boot_t: float) -> None:
        self._boot_t = boot_t
        self._heartbeat_us: int | None = None
        self._flag = False
        self._checked_us = 0
        self._published_us = 0
        self._commander_heard_us: int | None = None

    @property
    def heard_at(self) -> float | None:
        """Commander's ``_datalink_last_heartbeat_gcs`` on the mock's clock (None: it never
        saw one)."""
        heard = self._commander_heard_us
        return None if heard is None else self._boot_t + heard * 1e-6

    def connected(self, now: float, heartbeat_at: float | None, loss_s: float) -> bool:
        """Commander's ``not gcs_connection_lost`` at ``now``: a ground station seen within
        ``loss_s`` (COM_DL_LOSS_T), the newest GCS HEARTBEAT having come at
        ``heartbeat_at`` (None: none since boot)."""
        now_us = self._advance(now, heartbeat_at)
        heard = self._commander_heard_us
        return heard is not None and now_us - heard <= _us(loss_s)

    def _advance(self, now: float, heartbeat_at: float | None) -> int:
        now_us = _us(now - self._boot_t)
        if now_us <= HEARTBEAT_TIMEOUT_US:
            if heartbeat_at is not None:
                self._heartbeat_us = _us(heartbeat_at - self._boot_t)  # recorded, not checked
            return now_us
        if heartbeat_at is not None:
            heartbeat_us = _us(heartbeat_at - self._boot_t)
            if heartbeat_us != self._heartbeat_us:
                # handle_message_heartbeat: CheckHeartbeats(t, force = true), published at once
                self._heartbeat_us = heartbeat_us
                self._check(heartbeat_us)
        if self._heartbeat_us is None:
            return now_us
        if now_us > self._checked_us + HEARTBEAT_TIMEOUT_US // 2:
            self._check(now_us)
        elif now_us >= self._published_us + STATUS_PERIOD_US:
            self._publish(now_us)
        return now_us

    def _check(self, t_us: int) -> None:
        if t_us <= HEARTBEAT_TIMEOUT_US:
            return  # a heartbeat that came inside the boot gate, seen at a later tick
        assert self._heartbeat_us is not None
        self._flag = t_us <= HEARTBEAT_TIMEOUT_US + self._heartbeat_us
        self._checked_us = t_us
        self._publish(t_us)  # the check set _tstatus_updated

    def _publish(self, t_us: int) -> None:
        self._published_us = t_us
        if self._flag:
            self._commander_heard_us = t_us
