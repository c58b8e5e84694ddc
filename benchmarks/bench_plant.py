"""Physics-only speed of the mock plant: µs per physics step and simulated s per wall s.

Run: ``python benchmarks/bench_plant.py [--seconds 20] [--runs 5]``. Target:
≤ 10 µs per 500 Hz step in CPython, including the rate loop and
motors, so that the whole mock (with MAVLink at 100 Hz) runs ≥ 100x real time.
Each case flies a gentle manoeuvre (rates/attitude/torque changing at 50 Hz,
as a controller would send them) and reads ``measured_state`` at 100 Hz, once with
the stepping kernel as installed (mypyc-compiled where the build could) and once
with its source interpreted, side by side.
"""

from __future__ import annotations

import argparse
import functools
import math
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from mavdq.rotations import quat_from_euler
from mavdq.sim.physics import G, MockConfig, Plant, kernel_select, load_mock_config

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "mock-x650.yaml"


def _rate(plant: Plant, t: float) -> None:
    plant.set_rate_setpoint((0.3 * math.sin(3 * t), 0.3 * math.cos(2 * t), 0.2), plant.hover_thrust)


def _attitude(plant: Plant, t: float) -> None:
    q = quat_from_euler(0.1 * math.sin(t), 0.1 * math.cos(t), 0.3 * t)
    plant.set_attitude_setpoint(q, plant.hover_thrust)


def _torque(plant: Plant, t: float) -> None:
    weight = plant.config.plant.airframe.mass_kg * G
    plant.set_torque_input((0.01 * math.sin(5 * t), 0.01 * math.cos(5 * t), 0.0), weight)


@functools.cache
def _configs(scenario: str) -> MockConfig:
    return load_mock_config(CONFIG, scenario)


KERNELS: dict[str, Callable[..., None]] = {
    "installed": kernel_select.KERNEL.run_steps,
    "source": kernel_select.load_source().run_steps,
}


def fly(
    scenario: str, command: Callable[[Plant, float], None], seconds: float, kernel: str
) -> float:
    """Wall seconds to fly ``seconds`` of simulated time (config parsed beforehand)."""
    plant = Plant(_configs(scenario), seed=0, kernel=KERNELS[kernel])
    plant.reset(position_ned=(0.0, 0.0, -50.0), airborne=True, thrust_for_hover=True)
    start = time.perf_counter()
    t0 = plant.t
    ticks = round(seconds * 100)
    for i in range(ticks):
        if i % 2 == 0:
            command(plant, plant.t - t0)
        plant.advance_to(t0 + (i + 1) * 0.01)
        plant.measured_state()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run")
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    physics_hz = load_mock_config(CONFIG, "calm").plant.physics_rate_hz
    steps = args.seconds * physics_hz
    cases = [
        ("calm", "rate", _rate),
        ("default", "rate", _rate),
        ("default", "attitude", _attitude),
        ("calm", "torque", _torque),
        ("turbulence", "rate", _rate),
        ("noisy", "rate", _rate),
    ]
    print(f"physics {physics_hz:g} Hz, {args.seconds:g} s simulated per run, median of {args.runs}")
    print("(best of the runs in brackets: this machine is shared, the median is the honest figure)")
    print(f"installed kernel: {kernel_select.KERNEL_KIND}; source: interpreted")
    print(
        f"{'scenario':<12} {'input':<9} {'kernel':<10} {'us/step':>16} {'sim s / wall s':>16} "
        f"{'source / installed':>18}"
    )
    for scenario, label, command in cases:
        medians: dict[str, float] = {}
        for kernel in KERNELS:
            walls = [fly(scenario, command, args.seconds, kernel) for _ in range(args.runs)]
            med, best = statistics.median(walls), min(walls)
            medians[kernel] = med
            us = f"{med / steps * 1e6:.2f} ({best / steps * 1e6:.2f})"
            speed = f"{args.seconds / med:.0f} ({args.seconds / best:.0f})"
            ratio = f"{medians['source'] / medians['installed']:.1f}x" if kernel == "source" else ""
            print(f"{scenario:<12} {label:<9} {kernel:<10} {us:>16} {speed:>16} {ratio:>18}")


if __name__ == "__main__":
    main()
