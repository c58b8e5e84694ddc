"""What the client asked for (a decoded SET_ATTITUDE_TARGET) and what flies the plant now."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot.guidance import HoldTarget, Quat


class AttitudeTarget(NamedTuple):
    """A decoded SET_ATTITUDE_TARGET with its type_mask (common.xml ATTITUDE_TARGET_TYPEMASK).

    A NamedTuple (immutable, and a third of a frozen dataclass's cost to build): one
    arrives with every setpoint.
    """

    t: float
    type_mask: int
    q: Quat
    rates: tuple[float, float, float]
    thrust: float

    @property
    def attitude_ignored(self) -> bool:
        return bool(self.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE)

    @property
    def thrust_ignored(self) -> bool:
        return bool(self.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)

    def rate_ignored(self, axis: int) -> bool:
        return bool(self.type_mask & (1 << axis))


@dataclass(slots=True)
class Idle:
    """Motors at zero thrust, attitude loop levelled (disarmed, or waiting on the ground)."""


@dataclass(slots=True)
class DirectRates:
    """Client body rates (FRD, rad/s) and thrust straight to the plant's rate loop."""

    rates: tuple[float, float, float]
    thrust: float


@dataclass(slots=True)
class DirectAttitude:
    q: Quat
    thrust: float


@dataclass(slots=True)
class DirectTorque:
    """The paper's torque-level interface (in-process only): torques and lift to the mixer."""

    torque_frd: tuple[float, float, float]
    thrust_n: float


@dataclass(slots=True)
class Hold:
    """The mock's own position loop holds, lands or climbs to ``target``."""

    target: HoldTarget


@dataclass(slots=True)
class ClimbRate:
    """Client attitude or rates, with the mock's vertical loop tracking a climb rate."""

    climb_rate_down: float
    q: Quat | None = None
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)


Control = Idle | DirectRates | DirectAttitude | DirectTorque | Hold | ClimbRate
