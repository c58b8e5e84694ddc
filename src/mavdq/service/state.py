"""The vehicle state as the newest ATTITUDE and LOCAL_POSITION_NED, with their ages.

Each sample keeps its arrival time (the event loop's clock) and the autopilot's
``time_boot_ms``: the controller uses the age of each sample, and a stale one is
a failsafe, never a zero (DESIGN §4).

Nothing reaches the held state that should not be flown on: samples
from another system, non-finite or absurd values (:mod:`.sample_filter`), a sample
older than the one held (a reordered packet) and the same sample twice (a
duplicated packet) are refused and counted by reason. ``time_boot_ms`` falling by
more than ``samples.reboot_time_drop_s`` is an autopilot reboot: both held samples
are dropped (their time base is gone) and the new one is taken.

A position sample that is taken then goes through the config's ``estimate:`` guard
(:mod:`.estimate`): estimator resets are taken out and the velocity is made
consistent with the position before the controller sees either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mavdq.config.schema import EstimateSettings, SampleLimits
from mavdq.control.types import VehicleState
from mavdq.service.estimate import EstimateConditioner
from mavdq.service.sample_filter import (
    ABSURD,
    NON_FINITE,
    SampleBounds,
    attitude_problem,
    position_problem,
)

if TYPE_CHECKING:
    from mavdq.link.endpoint import Message
    from mavdq.link.mavsdk.messages import AttitudeSample, PositionSample

FOREIGN_SYSTEM = "foreign system"
OUT_OF_ORDER = "out of order"
DUPLICATE = "duplicate"
REJECT_REASONS = (FOREIGN_SYSTEM, NON_FINITE, ABSURD, OUT_OF_ORDER, DUPLICATE)
"""Every reason a sample is refused, as the report counts them."""
SAMPLE_FAILSAFES = {
    NON_FINITE: "bad telemetry: non-finite ATTITUDE or LOCAL_POSITION_NED values rejected, "
    "never flown on",
    ABSURD: "bad telemetry: values beyond the config's samples: limits rejected, never flown on",
    FOREIGN_SYSTEM: "a second system sends ATTITUDE or LOCAL_POSITION_NED on the link: "
    "its samples are rejected, never flown on",
}
"""Refusals in flight that say something is wrong (the flight lists them as failsafes);
duplicates and reordered packets are a lossy link's normal and are only counted."""


@dataclass(slots=True)
class Sample:
    values: tuple[float, float, float, float, float, float]
    """ATTITUDE's roll, pitch, yaw, p, q, r or LOCAL_POSITION_NED's x, y, z, vx, vy, vz,
    as the controller flies on them"""
    time_boot_ms: int
    arrival: float
    reported: tuple[float, ...] | None = None
    """the values as they came, where the estimate guard changed them (duplicates are
    recognised by these)"""


class StateAssembler:
    """Holds the newest attitude and position samples from the target system.

    ``limits`` None checks finiteness only (and detects no reboot); a flight passes
    its config's ``samples:`` section. ``target_component`` None accepts any
    component of the target system (MAVSDK's samples carry no component).
    ``estimate`` None flies on positions as reported; a flight passes its config's
    ``estimate:`` section.
    """

    def __init__(
        self,
        target_system: int,
        limits: SampleLimits | None = None,
        *,
        target_component: int | None = None,
        estimate: EstimateSettings | None = None,
    ) -> None:
        self.target_system = target_system
        self.estimate = None if estimate is None else EstimateConditioner(estimate)
        """the estimate guard, or None"""
        self.target_component = target_component
        self.bounds = SampleBounds.from_limits(limits)
        self._reboot_drop_ms = math.inf if limits is None else limits.reboot_time_drop_s * 1000.0
        self.attitude: Sample | None = None
        self.position: Sample | None = None
        self.rejected = 0
        """samples refused, all reasons together"""
        self.rejections: dict[str, int] = dict.fromkeys(REJECT_REASONS, 0)
        """samples refused, per reason"""
        self.reboots = 0
        """autopilot reboots seen (time_boot_ms fell by more than the configured drop)"""
        self._reset_counter: int | None = None
        """the last ODOMETRY.reset_counter seen (PX4 sends it where it streams ODOMETRY)"""
        self._vehicle: tuple[Sample, Sample, VehicleState] | None = None
        """the last :meth:`vehicle_state` and the two samples it was built from"""

    def counts(self) -> dict[str, object]:
        """For the report: every refusal by reason, the reboots and the estimate guard's
        resets."""
        counts: dict[str, object] = {"rejected": dict(self.rejections), "reboots": self.reboots}
        if self.estimate is not None:
            counts["estimate"] = self.estimate.counts()
        return counts

    def _reject(self, reason: str) -> bool:
        self.rejected += 1
        self.rejections[reason] += 1
        return False

    def _from_target(self, msg: Message | AttitudeSample | PositionSample) -> bool:
        if msg.get_srcSystem() != self.target_system:
            return False
        component = self.target_component
        # (MAVSDK's samples carry no component: that backend sets no target_component)
        return component is None or msg.get_srcComponent() == component  # type: ignore[union-attr]

    def _take(
        self,
        msg: Message | AttitudeSample | PositionSample,
        values: tuple[float, ...],
        held: Sample | None,
        problem: str | None,
    ) -> bool:
        """The checks every sample passes; True if ``msg`` is to be held."""
        if not self._from_target(msg):
            return self._reject(FOREIGN_SYSTEM)
        if problem is not None:
            return self._reject(problem)
        if held is None:
            return True
        drop = held.time_boot_ms - msg.time_boot_ms
        if drop > self._reboot_drop_ms:
            # A new time base: what we hold belongs to the autopilot's previous life.
            self.reboots += 1
            self.attitude = None
            self.position = None
            self._reset_counter = None  # a new estimator counts from 0 again
            if self.estimate is not None:
                self.estimate.restart()
            return True
        if drop > 0:
            return self._reject(OUT_OF_ORDER)
        if drop == 0 and values == (held.values if held.reported is None else held.reported):
            return self._reject(DUPLICATE)
        return True

    def on_attitude(self, msg: Message | AttitudeSample, arrival: float) -> bool:
        """ATTITUDE: roll, pitch, yaw (rad) and FRD body rates (rad/s). True if taken."""
        values = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
        problem = attitude_problem(values, self.bounds)
        if not self._take(msg, values, self.attitude, problem):
            return False
        self.attitude = Sample(values, msg.time_boot_ms, arrival)
        return True

    def on_local_position(self, msg: Message | PositionSample, arrival: float) -> bool:
        """LOCAL_POSITION_NED: x, y, z (m) and vx, vy, vz (m/s). True if taken."""
        values = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
        problem = position_problem(values, self.bounds)
        if not self._take(msg, values, self.position, problem):
            return False
        guard = self.estimate
        if guard is None:
            self.position = Sample(values, msg.time_boot_ms, arrival)
        else:
            used = guard.condition(msg.time_boot_ms, values)
            self.position = Sample(used, msg.time_boot_ms, arrival, values)
        return True

    def on_odometry_reset_counter(self, msg: Message, counter: int) -> None:
        """ODOMETRY's ``reset_counter`` from the target: a change announces a reset that
        the next position sample carries."""
        if not self._from_target(msg) or self.estimate is None:
            return
        last = self._reset_counter
        self._reset_counter = counter
        if last is None:
            self.estimate.counter_seen()
        elif counter != last:
            self.estimate.expect_reset()

    @property
    def complete(self) -> bool:
        return self.attitude is not None and self.position is not None

    def age(self, now: float) -> float:
        """Age of the older of the two samples, seconds (inf before both arrived)."""
        if self.attitude is None or self.position is None:
            return math.inf
        return now - min(self.attitude.arrival, self.position.arrival)

    def vehicle_state(self) -> VehicleState:
        """The held samples as one state; built once per new sample (the tick and its
        flight-log row both ask)."""
        att, pos = self.attitude, self.position
        cached = self._vehicle
        if cached is not None and cached[0] is att and cached[1] is pos:
            return cached[2]
        if att is None or pos is None:
            raise RuntimeError("no complete state yet: wait for ATTITUDE and LOCAL_POSITION_NED")
        a, p = att.values, pos.values
        state = VehicleState(
            position_ned=(p[0], p[1], p[2]),
            velocity_ned=(p[3], p[4], p[5]),
            euler=(a[0], a[1], a[2]),
            body_rates=(a[3], a[4], a[5]),
        )
        self._vehicle = (att, pos, state)
        return state
