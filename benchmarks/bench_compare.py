"""Campaign throughput: simulated flight seconds per wall second per core, beside
back-to-back ``mavdq fly`` runs of the same mission (target: >= 5x).

``mavdq fly MISSION`` (lockstep on the built-in mock, as a subprocess: interpreter start,
imports, one flight, its tlog, CSV and report) runs ``--runs`` times; its median is the
baseline. The same mission then flies ``--flights`` times (seeds 0..N-1, the paper's
controller) through the campaign path (:mod:`mavdq.campaign`): in this process one after
the other (one core, no start-up), and on a ``--workers`` process pool as ``mavdq
compare`` runs it (start-up of the pool included), whose throughput is divided by the
workers it used. "Flight seconds" are the report's ``duration_s`` (the mission), the
same on both sides.

    python benchmarks/bench_compare.py [--mission hover] [--scenario default]
                                       [--flights 8] [--workers N] [--runs 3]

On a machine shared with other work, wall-clock figures are only as good as the cores
they got: the CPU columns (the subprocess's own user + system time, this process's for
the serial row) are what each flight costs whatever else runs, and the ratio is given on
both.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from mavdq.cli import use_single_thread_blas

use_single_thread_blas()  # as `mavdq compare` runs its workers (before numpy loads)

from mavdq.campaign.plan import CampaignPlan, MissionInput
from mavdq.campaign.pool import default_workers, run_local
from mavdq.campaign.run import fly_one
from mavdq.config import load_controller_config
from mavdq.config.loader import resolve_path
from mavdq.mission import load_mission
from mavdq.mission.loader import mission_config_path

TARGET_RATIO = 5.0


@dataclass
class Result:
    label: str
    flights: int
    flight_s: float
    wall_s: float
    cores: int
    cpu_s: float = math.nan
    """CPU seconds the flights took (NaN: not measured, the pool's workers)"""

    @property
    def per_core(self) -> float:
        """simulated flight seconds per wall second per core"""
        return self.flight_s / self.wall_s / self.cores

    @property
    def per_cpu(self) -> float:
        """simulated flight seconds per CPU second"""
        return self.flight_s / self.cpu_s


def _mavdq() -> list[str]:
    script = Path(sys.executable).parent / "mavdq"
    return [str(script)] if script.exists() else [sys.executable, "-m", "mavdq"]


def bench_fly(mission: str, scenario: str, runs: int) -> Result:
    """``mavdq fly`` as a subprocess, ``runs`` times: the median run."""
    walls, cpus, duration = [], [], 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(runs):
            report = Path(tmp) / f"report-{seed}.json"
            argv = [*_mavdq(), "fly", mission, "--quiet", "--scenario", scenario,
                    "--seed", str(seed), "--log-dir", str(Path(tmp) / "flights"),
                    "--report", str(report)]  # fmt: skip
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
            walls.append(time.perf_counter() - t0)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
            duration = json.loads(report.read_text())["duration_s"]
    return Result(f"mavdq fly (subprocess, median of {runs})", 1, duration,
                  statistics.median(walls), 1, statistics.median(cpus))  # fmt: skip


def _plan(mission: str, scenario: str, flights: int) -> CampaignPlan:
    path = resolve_path(mission, kind="missions")
    loaded = load_mission(path)
    config_path = mission_config_path(path, loaded)
    entry = MissionInput(
        loaded.name, loaded, str(path), load_controller_config(config_path), str(config_path)
    )
    return CampaignPlan((entry,), ("paper",), (scenario,), tuple(range(flights)))


def bench_serial(plan: CampaignPlan) -> Result:
    """Every flight in this process, one after the other (after one warm-up flight)."""
    specs = plan.flights()
    fly_one(plan, specs[0])  # imports, first-use caches: what a pool worker pays once
    t0, cpu0 = time.perf_counter(), time.process_time()
    rows = [fly_one(plan, spec) for spec in specs]
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    flown = sum(float(r["duration_s"]) for r in rows)
    return Result("campaign, in-process, serial", len(rows), flown, wall, 1, cpu)


def bench_pool(plan: CampaignPlan, workers: int) -> Result:
    specs = plan.flights()
    used = min(workers, len(specs))
    t0 = time.perf_counter()
    rows = run_local(plan, specs, workers=workers)
    wall = time.perf_counter() - t0
    flown = sum(float(r["duration_s"]) for r in rows)
    return Result(f"campaign, {used}-process pool (with its start-up)", len(rows), flown, wall,
                  used)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mission", default="hover", help="mission file or shipped name")
    parser.add_argument("--scenario", default="default")
    parser.add_argument("--flights", type=int, default=8, help="campaign flights (seeds)")
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--runs", type=int, default=3, help="mavdq fly runs (median)")
    args = parser.parse_args()

    plan = _plan(args.mission, args.scenario, args.flights)
    results = [
        bench_fly(args.mission, args.scenario, args.runs),
        bench_serial(plan),
        bench_pool(plan, args.workers),
    ]
    base, base_cpu = results[0].per_core, results[0].per_cpu
    print(f"{args.mission} ({args.scenario}), paper controller, lockstep on the built-in mock")
    print(f"{'what':<50}{'flights':>8}{'flight s':>9}{'wall s':>8}{'cores':>6}"
          f"{'flight s/wall s/core':>21}{'x fly':>6}{'CPU s':>7}{'flight s/CPU s':>15}"
          f"{'x fly':>6}")  # fmt: skip
    for r in results:
        print(f"{r.label:<50}{r.flights:>8}{r.flight_s:>9.0f}{r.wall_s:>8.2f}{r.cores:>6}"
              f"{r.per_core:>21.1f}{r.per_core / base:>6.1f}{r.cpu_s:>7.2f}{r.per_cpu:>15.1f}"
              f"{r.per_cpu / base_cpu:>6.1f}")  # fmt: skip
    best = max(r.per_core for r in results[1:]) / base
    verdict = "meets" if best >= TARGET_RATIO else "misses"
    print(
        f"campaign / mavdq fly: {best:.1f}x per core on the wall clock, "
        f"{results[1].per_cpu / base_cpu:.1f}x per CPU second "
        f"({verdict} the {TARGET_RATIO:g}x target)"
    )


if __name__ == "__main__":
    main()
