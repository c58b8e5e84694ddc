"""Time the start-up of the ``mavdq`` command: how long a pilot waits for ``--help``.

Target: ``mavdq --help`` and ``mavdq fly --help`` under 0.3 s. The parser is built from
modules that import nothing heavy (numpy, scipy, pydantic, pymavlink, rich), so what is
left is the interpreter's own start and argparse. Each command runs N times as a
subprocess, the commands taking turns so a busy machine slows them alike; the table gives
medians and the ratio to a bare ``python -c pass``. Run ``python benchmarks/bench_startup.py``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

TARGET_S = 0.3


def _mavdq() -> list[str]:
    """The console script beside this interpreter (as a pilot runs it), else ``-m mavdq``."""
    script = Path(sys.executable).parent / "mavdq"
    return [str(script)] if script.exists() else [sys.executable, "-m", "mavdq"]


def commands() -> dict[str, list[str]]:
    mavdq = _mavdq()
    return {
        "python -c pass": [sys.executable, "-c", "pass"],
        "mavdq --help": [*mavdq, "--help"],
        "mavdq fly --help": [*mavdq, "fly", "--help"],
        "mavdq preflight --help": [*mavdq, "preflight", "--help"],
    }


def bench(runs: int) -> dict[str, float]:
    """Median wall time (s) of each command over ``runs`` turns."""
    cmds = commands()
    times: dict[str, list[float]] = {name: [] for name in cmds}
    for _ in range(runs):
        for name, argv in cmds.items():
            t0 = time.perf_counter()
            subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
            times[name].append(time.perf_counter() - t0)
    return {name: statistics.median(values) for name, values in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=20, help="runs of each command (default 20)")
    args = parser.parse_args()
    medians = bench(args.runs)
    base = medians["python -c pass"]
    print(f"start-up, median of {args.runs} subprocess runs each, taking turns")
    print(f"{'command':<26}{'median s':>10}{'x python':>10}")
    for name, median in medians.items():
        print(f"{name:<26}{median:>10.3f}{median / base:>10.1f}")
    slow = [n for n in ("mavdq --help", "mavdq fly --help") if medians[n] >= TARGET_S]
    verdict = "MISSES it: " + ", ".join(slow) if slow else "meets it"
    print(f"target < {TARGET_S:g} s for mavdq --help and mavdq fly --help: {verdict}")


if __name__ == "__main__":
    main()
