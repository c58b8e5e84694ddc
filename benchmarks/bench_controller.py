"""Time one full controller tick: four channels, frame mapping and output mapping.

Target: median ≤ 20 µs per tick in CPython, i.e. ≤ 0.2 % of a 100 Hz
period. Prints a table; run ``python benchmarks/bench_controller.py``.

Back to back, the ticks run with warm caches. In flight a tick follows one loop period
of waiting for telemetry, in which the autopilot and everything else on the machine ran
and the caches went cold: the ``after idle`` column sleeps one period before each tick,
as the loop does, which is what the wire sees (benchmarks/bench_wire_latency.py). On a
shared 2-core VM it is 6-7 times the back-to-back figure, and spinning the core for up
to 1 ms before the tick does not bring it down (so it is not the clock ramping up). It
is not the target's figure.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from mavdq.config import load_controller_config
from mavdq.control.decoupled import DecoupledController
from mavdq.control.types import Reference, VehicleState

REPO = Path(__file__).resolve().parent.parent


def _inputs(count: int, seed: int = 0) -> tuple[list[VehicleState], list[Reference]]:
    rng = np.random.default_rng(seed)
    states, refs = [], []
    for _ in range(count):
        # Plain Python floats, as pymavlink delivers them: numpy scalars would double
        # the cost of every operation and of the figure this prints.
        p, v, e, w = rng.normal(0, 0.3, size=(4, 3)).tolist()
        states.append(VehicleState(tuple(p), tuple(v), tuple(x * 0.3 for x in e), tuple(w)))
        r = rng.normal(0, 0.5, size=(5, 3)).tolist()
        refs.append(Reference(*map(tuple, r), yaw=float(rng.normal()), yaw_rate=0.1))
    return states, refs


def bench(config_name: str, ticks: int, repeats: int, idle_ticks: int) -> dict[str, float]:
    config = load_controller_config(REPO / "configs" / config_name)
    controller = DecoupledController(config)
    states, refs = _inputs(ticks)
    controller.reset(states[0], refs[0])
    per_tick = []
    for _ in range(repeats):
        batch = []
        for state, ref in zip(states, refs, strict=True):
            t0 = time.perf_counter_ns()
            controller.update(state, ref)
            batch.append(time.perf_counter_ns() - t0)
        per_tick.extend(batch)
    median_us = statistics.median(per_tick) / 1000.0
    p99_us = float(np.percentile(per_tick, 99)) / 1000.0
    period_us = 1e6 / config.loop_rate_hz
    after_idle = []
    for state, ref in zip(states[:idle_ticks], refs[:idle_ticks], strict=False):
        time.sleep(period_us / 1e6)
        t0 = time.perf_counter_ns()
        controller.update(state, ref)
        after_idle.append(time.perf_counter_ns() - t0)
    return {
        "median_us": median_us,
        "idle_median_us": statistics.median(after_idle) / 1000.0,
        "p99_us": p99_us,
        "share_of_100hz": median_us / 10_000.0,
        "share_of_own_period": median_us / period_us,
        "rate_hz": config.loop_rate_hz,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ticks", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--idle-ticks", type=int, default=300, help="ticks after one period idle")
    args = parser.parse_args()
    rows = [
        (name, bench(name, args.ticks, args.repeats, args.idle_ticks))
        for name in ("x650.yaml", "paper-table1.yaml")
    ]
    print(
        f"controller tick, {args.ticks} ticks x {args.repeats} repeats back to back; "
        f"{args.idle_ticks} after one period idle (CPython)"
    )
    print(
        f"{'config':<20}{'median µs':>11}{'p99 µs':>10}{'% of 100 Hz':>13}{'% own period':>14}"
        f"{'after idle µs':>15}"
    )
    for name, r in rows:
        print(
            f"{name:<20}{r['median_us']:>11.2f}{r['p99_us']:>10.2f}"
            f"{100 * r['share_of_100hz']:>12.3f}%{100 * r['share_of_own_period']:>13.3f}%"
            f"{r['idle_median_us']:>15.2f}"
        )
    target = 20.0
    verdict = "meets" if rows[0][1]["median_us"] <= target else "MISSES"
    print(f"target ≤ {target:g} µs per tick: x650 {verdict} it")


if __name__ == "__main__":
    main()
