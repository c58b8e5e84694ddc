"""Telemetry → setpoint latency and overruns against ``mavdq sim`` over loopback UDP.

Side by side in one run, at each loop rate (default 100 and 250 Hz) for ``--seconds``
(default 60) of hover:

* ``mavdq fly`` (pymavlink backend): latency from the ATTITUDE callback (after parsing)
  to the SET_ATTITUDE_TARGET written to the socket, measured by the service each tick;
* ``mavdq fly --backend mavsdk``: from MAVSDK's attitude callback to
  ``set_attitude_rate`` returning;
* a bare pymavlink loop answering each ATTITUDE with a constant setpoint: from
  ``recv_match`` returning to ``set_attitude_target_send`` returning.

Targets: overruns < 0.1 % of ticks, p50 < 0.5 ms, p99 < 2 ms.
Run: ``python benchmarks/bench_service.py [--seconds 60] [--rates 100 250]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from pymavlink import mavutil

from mavdq.sim.process import free_port, start_sim, stop_sim

REPO = Path(__file__).resolve().parent.parent


def _config(tmp: Path, rate: float) -> Path:
    data = yaml.safe_load((REPO / "configs/x650.yaml").read_text())
    data["loop_rate_hz"] = float(rate)
    path = tmp / f"x650-{rate:g}hz.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _mission(tmp: Path, config: Path, seconds: float) -> Path:
    mission = {
        "name": "bench_hover",
        "config": str(config),
        "takeoff": {"height_m": 1.0, "duration_s": 2.0, "settle_s": 1.0},
        "phases": [
            {
                "kind": "hover",
                "at": {"north": 0.0, "east": 0.0, "height": 1.0},
                "duration_s": max(1.0, seconds - 3.0),
                "settle_s": 2.0,
            }
        ],
        "criteria": {"steady_max_abs": {"x": 0.5, "y": 0.5, "z": 0.5}},
    }
    path = tmp / f"bench-{config.stem}.yaml"
    path.write_text(yaml.safe_dump(mission))
    return path


def _fly(mission: Path, port: int, backend: str, tmp: Path) -> dict:
    report = tmp / f"report-{backend}-{mission.stem}.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mavdq",
            "fly",
            str(mission),
            "--connect",
            f"udpin:127.0.0.1:{port}",
            "--arm",
            "--quiet",
            "--backend",
            backend,
            "--report",
            str(report),
            "--log-dir",
            str(tmp / "flights"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if not report.exists():
        raise RuntimeError(f"mavdq fly ({backend}) failed: {proc.stderr.strip()[-400:]}")
    loop = json.loads(report.read_text())["loop"]
    return {
        "ticks": loop["ticks"],
        "overruns": loop["overruns"],
        "late": loop["late_ticks"],
        "p50": loop["latency_ms_p50"],
        "p99": loop["latency_ms_p99"],
    }


def _bare_loop(port: int, rate: float, seconds: float) -> dict:
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
    )
    conn.wait_heartbeat(timeout=10)
    conn.mav.command_long_send(
        conn.target_system,
        conn.target_component,
        mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
        0,
        mavutil.mavlink.MAVLINK_MSG_ID_ATTITUDE,
        1e6 / rate,
        0,
        0,
        0,
        0,
        0,
    )
    latencies: list[int] = []
    gaps = 0
    last = None
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        msg = conn.recv_match(type="ATTITUDE", blocking=True, timeout=1.0)
        if msg is None:
            continue
        t0 = time.perf_counter_ns()
        conn.mav.set_attitude_target_send(
            0,
            conn.target_system,
            conn.target_component,
            128,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            0.0,
        )
        latencies.append(time.perf_counter_ns() - t0)
        now = time.monotonic()
        if last is not None and now - last > 1.5 / rate:
            gaps += 1
        last = now
    conn.close()
    return {
        "ticks": len(latencies),
        "overruns": 0,
        "late": gaps,
        "p50": float(np.percentile(latencies, 50)) / 1e6,
        "p99": float(np.percentile(latencies, 99)) / 1e6,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[100.0, 250.0])
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        for rate in args.rates:
            mission = _mission(tmp, _config(tmp, rate), args.seconds)
            for backend in ("pymavlink", "mavsdk", "bare pymavlink"):
                port = free_port()
                sim = start_sim("px4", f"udpout:127.0.0.1:{port}", cwd=REPO)
                try:
                    if backend == "bare pymavlink":
                        result = _bare_loop(port, rate, args.seconds)
                    else:
                        result = _fly(mission, port, backend, tmp)
                finally:
                    stop_sim(sim)
                rows.append((rate, backend, result))
                print(f"  done: {rate:g} Hz {backend}", file=sys.stderr)
    print(
        f"\nlatency telemetry → setpoint against mavdq sim over loopback UDP, "
        f"{args.seconds:g} s each"
    )
    header = (
        f"{'rate':>6} {'backend':<16}{'ticks':>8}{'overruns':>10}{'overrun %':>11}"
        f"{'late':>6}{'p50 ms':>9}{'p99 ms':>9}  target"
    )
    print(header)
    for rate, backend, r in rows:
        share = 100.0 * r["overruns"] / max(1, r["ticks"])
        ok = share < 0.1 and r["p50"] < 0.5 and r["p99"] < 2.0
        print(
            f"{rate:>6g} {backend:<16}{r['ticks']:>8}{r['overruns']:>10}{share:>10.3f}%"
            f"{r['late']:>6}{r['p50']:>9.3f}{r['p99']:>9.3f}  {'meets' if ok else 'MISSES'}"
        )
    medians = statistics.median(r["p50"] for _, b, r in rows if b == "pymavlink")
    print(f"\nmavdq (pymavlink backend) median p50 over rates: {medians:.3f} ms")


if __name__ == "__main__":
    main()
