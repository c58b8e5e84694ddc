"""The interface every mavdq controller shares, so several can fly the same missions side
by side (the paper's, its nominal part alone, and later a PX4-style cascade baseline or a
wind-rejecting extension of the compensator).

Like RotorPy's controller template: ``update(state, reference) -> setpoint`` with the
setpoint's kind named by ``input_level``; like PX4's ``RateControl``: no I/O, no clock
(the loop period ``dt`` is fixed at construction), an explicit reset, and a typed status
record for the flight log (PX4's ``getRateControlStatus``).

Everything the service reads of a controller is named here, and the contract test
(tests/control/test_controller_contract.py) checks each of it for every registered
controller: a new one plugs in without touching the service.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal, Protocol

from mavdq.control.types import Reference, Setpoint, VehicleState
from mavdq.model.channel_model import CHANNELS, ChannelName

ERROR_STATE_SIZES: Mapping[ChannelName, int] = {"x": 4, "y": 4, "yaw": 2, "z": 2}
"""How many error states each channel reports (``e_x1..e_x4``, ``e_ψ1, e_ψ2``, …): the
paper's channel orders, and the flight log's error columns. A controller whose own
states differ reports its position/angle error first and its derivatives after, padded
with NaN."""


class ChannelTerms(Protocol):
    """What one channel's last tick applied, split as the paper writes it (Eq. 5)."""

    @property
    def u(self) -> float:
        """applied input ``u_i``, after saturation (channel units)"""
        ...

    @property
    def u_N(self) -> float:
        """nominal part ``u_i^N = -K_i e_i`` (or a baseline's whole feedback)"""
        ...

    @property
    def u_R(self) -> float:
        """robust compensating part ``u_i^R = -F_i(p) Δ_i(p)`` (0 for a controller without)"""
        ...


@dataclass(frozen=True, slots=True)
class ControllerStatus:
    """Everything the last tick computed, per channel, for the flight log."""

    errors: Mapping[ChannelName, tuple[float, ...]]
    """error states ``e_i`` per channel, ``ERROR_STATE_SIZES[ch]`` values each"""
    channels: Mapping[ChannelName, ChannelTerms]
    extra: tuple[float, ...] = ()
    """the controller's own internals, one value per name in ``Controller.log_columns``"""


class Controller(Protocol):
    name: str
    input_level: Literal["rate", "torque"]
    """``rate``: returns RateSetpoint (FRD body rates + thrust); ``torque``: TorqueSetpoint"""
    dt: float
    """loop period the controller was discretised for, s"""
    log_columns: tuple[str, ...]
    """names of ``status().extra``: extra flight-log columns (empty for the paper's)"""
    holds_on_ground: bool
    """True: the service freezes it on the ground until lift-off, as well as on stale
    telemetry (the paper's compensators see the ground contact as a disturbance); False:
    only on stale telemetry (PX4's position controller integrates through its take-off,
    bounded by its own anti-windup, and cannot lift a heavier vehicle without)"""

    def reset(self, state: VehicleState, reference: Reference) -> None:
        """Start from the current state without a transient (called when flying begins)."""
        ...

    def resume(self, state: VehicleState, reference: Reference) -> None:
        """Start again in the air from the current state without a transient, keeping what
        was learned of the disturbances (called when offboard is re-entered after the loop
        stopped, a link loss): the wind and the weight are still there."""
        ...

    def update(self, state: VehicleState, reference: Reference) -> Setpoint:
        """One tick. ValueError, before any internal state moves, on a non-finite input."""
        ...

    def set_frozen(self, frozen: bool) -> None:
        """Hold every internal integrator/filter state (stale telemetry, on the ground)."""
        ...

    def status(self) -> ControllerStatus:
        """What the last tick computed, for the flight log."""
        ...

    def idle_setpoint(self) -> Setpoint:
        """No thrust, no rates: what streams on the ground before take-off (PX4 needs a
        setpoint stream before it accepts OFFBOARD)."""
        ...

    def level_setpoint(self, roll: float, pitch: float) -> Setpoint:
        """Hover thrust and a pull towards level from (``roll``, ``pitch``), rad: the
        failsafe setpoint while telemetry is stale (no state to run the controller on)."""
        ...


def status_is_complete(status: ControllerStatus, log_columns: tuple[str, ...]) -> list[str]:
    """What a status lacks of what the flight log reads ([] when complete)."""
    problems = []
    for ch in CHANNELS:
        size = len(status.errors.get(ch, ()))
        if size != ERROR_STATE_SIZES[ch]:
            problems.append(f"errors[{ch}]: {size} values, expected {ERROR_STATE_SIZES[ch]}")
        if ch not in status.channels:
            problems.append(f"channels[{ch}] missing")
    if len(status.extra) != len(log_columns):
        problems.append(f"extra: {len(status.extra)} values for {len(log_columns)} log columns")
    return problems
