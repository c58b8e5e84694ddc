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

At rate level the controller ticks through its compiled rate tick
(mavdq.control.rate_kernel); the ``methods`` row is the same controller with the tick
switched off, its own methods alone, measured in the same run (the after-idle ticks of
all rows interleaved, so that a change in the machine's load hits every row alike).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from mavdq.config import load_controller_config
from mavdq.control import rate_kernel_select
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


ROWS = (("x650.yaml", True), ("x650.yaml", False), ("paper-table1.yaml", True))
"""(config, through the rate tick when the config is at rate level)"""


def _controller(config_name: str, tick: bool) -> tuple[DecoupledController, float]:
    config = load_controller_config(REPO / "configs" / config_name)
    controller = DecoupledController(config)
    if not tick:
        controller._tick = None  # its own methods, which the tick inlines
    return controller, config.loop_rate_hz


def bench(controller: DecoupledController, ticks: int, repeats: int) -> dict[str, float]:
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
    return {"median_us": median_us, "p99_us": float(np.percentile(per_tick, 99)) / 1000.0}


def after_idle(
    controllers: list[tuple[DecoupledController, float]], idle_ticks: int
) -> list[float]:
    """Median µs of a tick after one period of sleep, the rows taking turns."""
    states, refs = _inputs(idle_ticks, seed=1)
    times: list[list[int]] = [[] for _ in controllers]
    for state, ref in zip(states, refs, strict=True):
        for (controller, rate_hz), out in zip(controllers, times, strict=True):
            time.sleep(1.0 / rate_hz)
            t0 = time.perf_counter_ns()
            controller.update(state, ref)
            out.append(time.perf_counter_ns() - t0)
    return [statistics.median(t) / 1000.0 for t in times]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ticks", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--idle-ticks", type=int, default=300, help="ticks after one period idle")
    args = parser.parse_args()
    controllers = [_controller(name, tick) for name, tick in ROWS]
    rows = [bench(controller, args.ticks, args.repeats) for controller, _ in controllers]
    idle = after_idle(controllers, args.idle_ticks)
    print(
        f"controller tick, {args.ticks} ticks x {args.repeats} repeats back to back; "
        f"{args.idle_ticks} after one period idle (CPython); rate tick "
        f"{rate_kernel_select.KERNEL_KIND}"
    )
    print(
        f"{'config':<28}{'median µs':>11}{'p99 µs':>10}{'% of 100 Hz':>13}{'% own period':>14}"
        f"{'after idle µs':>15}"
    )
    for (name, tick), (controller, rate_hz), r, idle_us in zip(
        ROWS, controllers, rows, idle, strict=True
    ):
        how = "rate tick" if controller._tick is not None else ("methods" if not tick else "")
        label = f"{name} {how}".strip()
        print(
            f"{label:<28}{r['median_us']:>11.2f}{r['p99_us']:>10.2f}"
            f"{r['median_us'] / 100:>12.3f}%{r['median_us'] * rate_hz / 1e4:>13.3f}%"
            f"{idle_us:>15.2f}"
        )
    target = 20.0
    verdict = "meets" if rows[0]["median_us"] <= target else "MISSES"
    print(f"target ≤ {target:g} µs per tick: x650 {verdict} it")


if __name__ == "__main__":
    main()
