"""The mock autopilot's MAVLink face: PX4 or ArduPilot Copter around the physics plant
(:mod:`mavdq.sim.physics`).

Sans-IO: ``MockAutopilot.receive(data, now)`` takes client bytes at simulated time
``now``; ``MockAutopilot.advance(until, stop_on_output=False)`` runs physics, timers and
streams and returns ``[(delivery_time, packet_bytes)]`` (telemetry latency applied).
Drive it on a virtual clock with :class:`mavdq.sim.lockstep.LockstepMock`, or in real
time on a socket with :class:`mavdq.sim.server.SimServer` (``mavdq sim``)::

    mock = LockstepMock(build_autopilot("px4", scenario="default", seed=0))
    mock.send(packet)
    item = mock.next_packet(deadline=mock.now + 0.01)   # (t, bytes) or None

Behaviour per flavour, with the autopilots' sources cited: ``px4.py``, ``ardupilot.py``.
Tunables: ``configs/mock-autopilot.yaml`` (boot timing, streams, parameters, own loops).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavdq.config.loader import resolve_path as resolve_config_path
from mavdq.sim.autopilot.ardupilot import ArduPilotAutopilot
from mavdq.sim.autopilot.base import MockAutopilot
from mavdq.sim.autopilot.codec import SigningSetup
from mavdq.sim.autopilot.config import (
    DEFAULT_CONFIG_PATH,
    FLAVOURS,
    AutopilotConfig,
    Flavour,
    load_autopilot_config,
)
from mavdq.sim.autopilot.px4 import Px4Autopilot

if TYPE_CHECKING:
    from mavdq.sim.physics.plant import Plant

DEFAULT_PLANT_CONFIG_PATH = Path("configs/mock-x650.yaml")

_CLASSES: dict[str, type[MockAutopilot[Any]]] = {
    "px4": Px4Autopilot,
    "ardupilot": ArduPilotAutopilot,
}


def create_autopilot(
    flavour: Flavour,
    plant: Plant,
    config: AutopilotConfig,
    signing: SigningSetup | None = None,
) -> MockAutopilot[Any]:
    """The ``flavour`` face ("px4" | "ardupilot") around an existing plant."""
    try:
        cls = _CLASSES[flavour]
    except KeyError:
        raise ValueError(
            f"autopilot flavour: expected one of {', '.join(FLAVOURS)}, got {flavour!r}"
        ) from None
    return cls(plant, config, signing=signing)


def build_autopilot(
    flavour: Flavour = "px4",
    scenario: str = "default",
    seed: int = 0,
    plant_config: str | Path = DEFAULT_PLANT_CONFIG_PATH,
    autopilot_config: str | Path = DEFAULT_CONFIG_PATH,
    signing: SigningSetup | None = None,
) -> MockAutopilot[Any]:
    """Plant from ``configs/mock-x650.yaml`` + face from ``configs/mock-autopilot.yaml``."""
    from mavdq.sim.physics import Plant, load_mock_config

    plant_cfg = load_mock_config(resolve_config_path(plant_config), scenario=scenario)
    plant = Plant(plant_cfg, seed=seed)
    return create_autopilot(flavour, plant, load_autopilot_config(autopilot_config), signing)


__all__ = [
    "FLAVOURS",
    "ArduPilotAutopilot",
    "AutopilotConfig",
    "Flavour",
    "MockAutopilot",
    "Px4Autopilot",
    "SigningSetup",
    "build_autopilot",
    "create_autopilot",
    "load_autopilot_config",
]
