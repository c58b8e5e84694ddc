"""Commands as the autopilot sees them, and the MAV_RESULT codes it answers with.

COMMAND_LONG and COMMAND_INT arrive as one ``Command``; which results the real
autopilots give for refusals is in each flavour's module (PX4: TEMPORARILY_REJECTED,
ArduPilot: FAILED).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import all as mavlink

MAGIC_FORCE_ARM = 21196  # param2 of COMPONENT_ARM_DISARM: skip checks (PX4 and ArduPilot)

ACCEPTED: int = mavlink.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED: int = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED: int = mavlink.MAV_RESULT_DENIED
UNSUPPORTED: int = mavlink.MAV_RESULT_UNSUPPORTED
FAILED: int = mavlink.MAV_RESULT_FAILED


@dataclass(frozen=True, slots=True)
class Command:
    """COMMAND_LONG and COMMAND_INT seen the same way (COMMAND_INT's x/y as floats)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    source_system: int
    source_component: int
    is_int: bool = False

    def p(self, n: int) -> float:
        """Parameter ``n`` (1-based, as MAVLink numbers them)."""
        return self.params[n - 1]

    def i(self, n: int) -> int:
        """Parameter ``n`` as an integer; NaN (clients send it for "unused") is 0."""
        value = self.params[n - 1]
        return round(value) if math.isfinite(value) else 0
