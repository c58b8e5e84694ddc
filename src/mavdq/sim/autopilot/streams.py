"""Which telemetry messages stream, and when each is next due.

``MAV_CMD_SET_MESSAGE_INTERVAL`` semantics (MAVLink common.xml): interval in µs,
``-1`` stops the stream, ``0`` restores the autopilot's default. ArduPilot's legacy
``REQUEST_DATA_STREAM`` groups map to the messages its Copter puts in each group
(ArduCopter/GCS_Mavlink.cpp, ``STREAM_*`` ap_message lists, reduced to what the mock
can send).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import all as mavlink

# Messages the mock can produce, by name (names as in MAVLink, ids from the dialect).
STREAMABLE: dict[str, int] = {
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "ATTITUDE_QUATERNION": mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "GLOBAL_POSITION_INT": mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "ODOMETRY": mavlink.MAVLINK_MSG_ID_ODOMETRY,
    "ESTIMATOR_STATUS": mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS,
    "EKF_STATUS_REPORT": mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
    "EXTENDED_SYS_STATE": mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "HOME_POSITION": mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    "CURRENT_MODE": mavlink.MAVLINK_MSG_ID_CURRENT_MODE,
    "AUTOPILOT_VERSION": mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    "SYSTEM_TIME": mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
}
NAME_OF: dict[int, str] = {msg_id: name for name, msg_id in STREAMABLE.items()}

RIDING: frozenset[int] = frozenset({mavlink.MAVLINK_MSG_ID_ODOMETRY})
"""Streams that go out with the next other stream at or after their due time, while
another streams at least as fast, rather than at an instant of their own. ODOMETRY reports
the estimate last measured (no measurement of its own), so its instant carries nothing;
riding on the control streams' instants keeps a lockstep flight at the same number of
events (an instant of its own adds a pass of the mock's loop, and a delivery to the
client, 30 times a second). Its rate is kept (due times stay drift-free); each one is late
by at most the faster stream's period, as a MAVLink loop that sends on its own ticks
sends. With no stream as fast, it keeps instants of its own, and its rate."""

# ArduCopter/GCS_Mavlink.cpp: STREAM_EXTENDED_STATUS, STREAM_POSITION, STREAM_EXTRA1,
# STREAM_EXTRA3 (only the members the mock implements).
ARDUPILOT_DATA_STREAMS: dict[int, tuple[int, ...]] = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (
        mavlink.MAVLINK_MSG_ID_SYS_STATUS,
        mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    ),
    mavlink.MAV_DATA_STREAM_POSITION: (
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    ),
    mavlink.MAV_DATA_STREAM_EXTRA1: (mavlink.MAVLINK_MSG_ID_ATTITUDE,),
    mavlink.MAV_DATA_STREAM_EXTRA3: (
        mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
        mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
    ),
}


def known_stream_names() -> frozenset[str]:
    return frozenset(STREAMABLE)


def data_stream_members(stream_id: int) -> tuple[int, ...]:
    """Messages in an ArduPilot ``REQUEST_DATA_STREAM`` group (0 = all of them)."""
    if stream_id == mavlink.MAV_DATA_STREAM_ALL:
        return tuple(m for members in ARDUPILOT_DATA_STREAMS.values() for m in members)
    return ARDUPILOT_DATA_STREAMS.get(stream_id, ())


@dataclass(slots=True)
class _Stream:
    interval_s: float
    next_t: float


class StreamScheduler:
    """Per-message intervals with drift-free due times (``next += interval``).

    Times are the autopilot's boot clock in seconds. ``next_due`` is a plain attribute
    (the earliest due time, kept current here), because the event loop reads it on
    every pass.
    """

    def __init__(
        self,
        defaults_hz: dict[int, float],
        start_t: float = 0.0,
        riding: frozenset[int] = RIDING,
    ) -> None:
        self._defaults: dict[int, float] = {
            msg_id: 1.0 / hz for msg_id, hz in defaults_hz.items() if hz > 0.0
        }
        self._streams: dict[int, _Stream] = {
            msg_id: _Stream(interval, start_t) for msg_id, interval in self._defaults.items()
        }
        self._riders = riding
        self._riding: frozenset[int] = frozenset()
        """the riders that ride now: another stream is at least as fast"""
        self.next_due: float = self._earliest()
        """When the earliest stream that does not ride (:data:`RIDING`) is due (inf when
        none streams); read only."""

    def _earliest(self) -> float:
        """The earliest due time of the streams that do not ride, after deciding which ride."""
        streams = self._streams
        fastest = min(
            (s.interval_s for msg_id, s in streams.items() if msg_id not in self._riders),
            default=math.inf,
        )
        self._riding = frozenset(
            msg_id for msg_id in self._riders if msg_id in streams
            and fastest <= streams[msg_id].interval_s
        )  # fmt: skip
        riding = self._riding
        return min(
            (s.next_t for msg_id, s in streams.items() if msg_id not in riding),
            default=math.inf,
        )

    def interval(self, msg_id: int) -> float | None:
        """The current interval in seconds, or None when the message does not stream."""
        stream = self._streams.get(msg_id)
        return stream.interval_s if stream is not None else None

    def default_interval(self, msg_id: int) -> float | None:
        return self._defaults.get(msg_id)

    def set_interval(self, msg_id: int, interval_s: float | None, now: float) -> None:
        """Stream ``msg_id`` every ``interval_s`` from ``now`` on; None stops it."""
        if interval_s is None or interval_s <= 0.0:
            self._streams.pop(msg_id, None)
        else:
            old = self._streams.get(msg_id)
            first = now if old is None else min(old.next_t, now + interval_s)
            self._streams[msg_id] = _Stream(interval_s, max(first, now))
        self.next_due = self._earliest()

    def restore_default(self, msg_id: int, now: float) -> None:
        self.set_interval(msg_id, self._defaults.get(msg_id), now)

    def pop_due(self, now: float, eps: float = 1e-9) -> list[int]:
        """Messages due at ``now``; each one's next time moves on by its interval."""
        limit = now + eps
        if limit < self.next_due:
            return []
        due: list[int] = []
        next_due = math.inf
        riding = self._riding
        for msg_id, stream in self._streams.items():
            next_t = stream.next_t
            if next_t <= limit:
                due.append(msg_id)
                next_t += stream.interval_s
                if next_t <= now:  # fell behind (interval shorter than a step)
                    next_t = now + stream.interval_s
                stream.next_t = next_t
            if next_t < next_due and msg_id not in riding:
                next_due = next_t
        self.next_due = next_due
        return due
