"""What a campaign flies: the missions it read, and every combination of them with the
controllers, scenarios and seeds.

The missions and their configs are read once, by whoever plans the campaign; the plan
travels to each worker once (a process pool's initializer, a Dask scatter), and each
flight names its mission by key. That keeps a :class:`FlightSpec` four small fields.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mavdq.config.schema import ControllerConfig
from mavdq.mission.schema import Mission

if TYPE_CHECKING:
    from mavdq.sim.autopilot.config import Flavour


@dataclass(frozen=True)
class MissionInput:
    """A mission as the campaign flies it: loaded and validated, with its config."""

    key: str
    """the mission's name: how rows and tables name it (unique within a campaign)"""
    mission: Mission
    mission_path: str
    config: ControllerConfig
    config_path: str


@dataclass(frozen=True, order=True)
class FlightSpec:
    """One flight of a campaign: a combination, nothing more."""

    mission: str
    """:attr:`MissionInput.key`"""
    controller: str
    scenario: str
    seed: int


@dataclass(frozen=True)
class CampaignPlan:
    """The campaign: missions × controllers × scenarios × seeds on one mock flavour."""

    missions: tuple[MissionInput, ...]
    controllers: tuple[str, ...]
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    autopilot: Flavour = "px4"
    """the built-in mock's flavour (``--autopilot``)"""

    def flights(self) -> list[FlightSpec]:
        """Every combination, grouped as the tables read them: by mission, scenario,
        controller, then seed."""
        return [
            FlightSpec(m.key, controller, scenario, seed)
            for m, scenario, controller, seed in itertools.product(
                self.missions, self.scenarios, self.controllers, self.seeds
            )
        ]

    def mission(self, key: str) -> MissionInput:
        for entry in self.missions:
            if entry.key == key:
                return entry
        raise KeyError(f"campaign has no mission {key!r}")

    def describe(self) -> dict[str, object]:
        """The plan as the campaign's JSON keeps it (the mission files by path)."""
        return {
            "missions": {m.key: m.mission_path for m in self.missions},
            "configs": {m.key: m.config_path for m in self.missions},
            "controllers": list(self.controllers),
            "scenarios": list(self.scenarios),
            "seeds": list(self.seeds),
            "autopilot": self.autopilot,
        }
