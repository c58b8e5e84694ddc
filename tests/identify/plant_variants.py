"""Seeded variants of the mock's X650 with known rate-loop, delay, hover-thrust and mass
figures, for the identify → tune → fly acceptance.

A variant scales the mock's roll/pitch rate PID (a slower or quicker rate loop), its
MAVLink → rate-loop transport delay, the airframe's mass (inertia with it) and its rotors'
maximum thrust (so the hover thrust is what is asked). The mock's rate loop is a PX4-like
PID behind motor lag and filters, not a first-order lag, so its ``τ`` and delay are what
a first-order-plus-delay model of unity gain (DESIGN §2, the design's own form) fits to
its response when it is driven directly, open loop, without MAVLink or any controller:
:func:`open_loop_rate_figures`. That is the figure closed-loop identification must find.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from mavdq.config import load_controller_config
from mavdq.identify.excitation import channel_signals
from mavdq.identify.fit import fit_rate_channel
from mavdq.sim.physics import Plant, load_mock_config

REPO = Path(__file__).resolve().parents[2]
MOCK = REPO / "configs" / "mock-x650.yaml"
X650 = REPO / "configs" / "x650.yaml"
G = 9.80665


@dataclass(frozen=True)
class Variant:
    name: str
    rate_gain_scale: float
    """roll/pitch rate PID gains (P, I, D) times this"""
    setpoint_delay_s: float
    mass_kg: float
    hover_thrust: float

    def write(self, folder: Path) -> Path:
        data = yaml.safe_load(MOCK.read_text(encoding="utf-8"))
        plant = copy.deepcopy(data["plant"])
        for key in ("p", "i", "d"):
            gains = plant["rate_control"][key]
            plant["rate_control"][key] = [g * self.rate_gain_scale for g in gains[:2]] + gains[2:]
        plant["inner_loop"]["setpoint_delay_s"] = self.setpoint_delay_s
        airframe = plant["airframe"]
        scale = self.mass_kg / airframe["mass_kg"]
        airframe["mass_kg"] = self.mass_kg
        airframe["inertia_kg_m2"] = [j * scale for j in airframe["inertia_kg_m2"]]
        rotors = len(airframe["rotors"])
        airframe["max_thrust_per_motor_n"] = self.mass_kg * G / (rotors * self.hover_thrust)
        data["plant"] = plant
        path = folder / f"mock-{self.name}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
        return path


VARIANTS = (
    Variant("light-quick", 1.2, 0.005, 1.4, 0.35),  # mass -30 %
    Variant("x650", 1.0, 0.027, 2.0, 0.574),  # the mock as shipped
    Variant("mid", 0.55, 0.015, 1.7, 0.45),
    Variant("heavy-slow", 0.5, 0.035, 2.6, 0.65),  # mass +30 %
)


@dataclass(frozen=True)
class RateFigures:
    tau_s: float
    delay_s: float
    hover_thrust: float


def open_loop_rate_figures(plant_config: Path, dt: float = 0.01) -> RateFigures:
    """The variant's pitch-rate loop driven open loop (the plant alone, calm, hovering) by
    the identification flight's own x doublets, sampled at the loop period, fitted in the
    design's form; and its true hover thrust."""
    plant = Plant(load_mock_config(plant_config, scenario="calm"), seed=0)
    plant.reset(position_ned=(0.0, 0.0, -20.0), airborne=True, thrust_for_hover=True)
    plant.set_rate_setpoint((0.0, 0.0, 0.0), plant.hover_thrust)
    plant.advance_to(plant.t + 0.5)
    settings = load_controller_config(X650).excitation
    assert settings is not None
    doublets, _ = channel_signals(settings, "x")
    start = plant.t
    commanded, measured = [], []
    for k in range(round((doublets.duration_s + 1.0) / dt)):
        u = doublets.value(k * dt)
        plant.set_rate_setpoint((0.0, u, 0.0), plant.hover_thrust)
        commanded.append(u)
        measured.append(plant.true_state().body_rates_frd[1])
        plant.advance_to(start + (k + 1) * dt)
    fit = fit_rate_channel("x", np.array(commanded), np.array(measured), dt)
    assert fit.accepted, fit.summary()
    return RateFigures(fit.param("tau").value, fit.delay_s, plant.hover_thrust)
