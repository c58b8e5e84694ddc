"""The controllers mavdq can fly, by name: one place to add the next one (its name and
one-line description go in :mod:`.names` too, which ``--help`` reads without importing
the controllers; a test holds the two to the same set)."""

from __future__ import annotations

from collections.abc import Callable

from mavdq.config.schema import ControllerConfig
from mavdq.control.base import Controller
from mavdq.control.cascade import CascadeController
from mavdq.control.decoupled import DecoupledController
from mavdq.control.extended import ExtendedController
from mavdq.control.names import CONTROLLER_NAMES
from mavdq.errors import UserError

Factory = Callable[..., Controller]

CONTROLLERS: dict[str, Factory] = {
    # Eqs. 5-10: nominal state feedback plus the robust compensator.
    "paper": lambda config, **kw: DecoupledController(config, name="paper", **kw),
    # Eq. 6 alone (u_R = 0): what the compensator adds is the difference.
    "nominal": lambda config, **kw: DecoupledController(
        config, name="nominal", compensate=False, **kw
    ),
    # Eqs. 5-10 plus a compensator on the translational sub-chain (DESIGN §3): rejects
    # what enters at the acceleration level (wind, an attitude bias).
    "extended": lambda config, **kw: ExtendedController(config, name="extended", **kw),
    # The baseline: PX4's position and attitude controllers above the rate loop.
    "cascade": lambda config, **kw: CascadeController(config, name="cascade", **kw),
}


def make_controller(
    name: str, config: ControllerConfig, *, tilt_compensation: bool = True
) -> Controller:
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        expected = ", ".join(CONTROLLER_NAMES)
        raise UserError(f"controller {name!r}: expected one of {expected}") from None
    return factory(config, tilt_compensation=tilt_compensation)
