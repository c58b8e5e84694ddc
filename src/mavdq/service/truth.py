"""The vehicle's true state, where something knows it: the built-in mock's plant.

The service flies on estimates (``LOCAL_POSITION_NED``, ``ATTITUDE``), and its errors in
the report's ``axes`` are estimate minus reference. A simulator also knows where the
vehicle really is; errors against that truth show what the estimate hides (a sensor
bias the controller faithfully tracks). The runner of the built-in mock hands the
flight a :data:`TruthSource` reading the plant; against a real autopilot there is none.
Nothing here imports the simulator: the source is a plain callable, passed in.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from mavdq.control.types import Vec3


class TrueState(NamedTuple):
    """Where the vehicle really is: position (m, NED, origin as LOCAL_POSITION_NED's) and
    yaw (rad)."""

    position_ned: Vec3
    yaw: float


TruthSource = Callable[[], TrueState]
"""Called once per control tick, after the setpoint left; must not disturb the simulation
(no random draws, no stepping): reading the truth never changes what is flown."""

TRUTH_COLUMNS = ("true_x", "true_y", "true_z", "true_yaw")
"""flight.csv's truth columns (beside ``x, y, z, yaw``: the same frame and units)"""
