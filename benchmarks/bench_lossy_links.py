"""Preflight and fly over lossy links: how many went, how many passed, what each request needed.

For each loss level (each way, plus 5 % duplication and 5 % reordering) and each seed:
``mavdq preflight``'s checks against the PX4 mock, then a short hover flown by the whole
``mavdq fly`` sequence (preflight included), both in lockstep on the mock's virtual clock
with the fault model of ``mavdq relay`` (tests/lockstep_harness.py). Prints a table:
preflights that went, flights that went and passed, and the attempts each kind of
request needed (p50 / max, and how many never got their answer).

    python benchmarks/bench_lossy_links.py [--seeds 50] [--loss 0.2 0.3] [--hover 3]

The seeded subset in tests/safety/test_lossy_links.py runs the same code in CI.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from lockstep_harness import (  # noqa: E402  (the harness lives with the tests)
    LOSS_LEVELS,
    fly_lockstep,
    preflight_lockstep,
    request_log,
    write_short_hover,
)
from mavdq.preflight import all_go, no_go  # noqa: E402


def campaign(loss: float, seeds: int, mission: Path, logs: Path) -> dict[str, object]:
    went = flew = passed = 0
    refusals: Counter[str] = Counter()
    attempts: dict[str, list[int]] = defaultdict(list)
    unanswered: Counter[str] = Counter()
    start = time.perf_counter()
    with request_log() as log:
        for seed in range(seeds):
            results = preflight_lockstep(loss, seed)
            if all_go(results):
                went += 1
            else:
                refusals.update(r.name for r in no_go(results))
            flown = fly_lockstep(mission, loss, seed, logs / f"{loss:g}-{seed}")
            flew += flown.went
            passed += flown.passed
            if not flown.went:
                refusals.update(["fly: " + flown.refusal.split(":")[0]])
    for kind, count, answered in log.requests:
        attempts[kind].append(count)
        if not answered:
            unanswered[kind] += 1
    return {
        "went": went,
        "flew": flew,
        "passed": passed,
        "refusals": refusals,
        "attempts": attempts,
        "unanswered": unanswered,
        "wall_s": time.perf_counter() - start,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--loss", type=float, nargs="+", default=list(LOSS_LEVELS))
    parser.add_argument("--hover", type=float, default=3.0, help="hover seconds per flight")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        mission = write_short_hover(Path(tmp), hover_s=args.hover)
        results = {loss: campaign(loss, args.seeds, mission, Path(tmp)) for loss in args.loss}
    n = args.seeds
    print(f"\n{n} seeds per loss level; loss each way + 5 % duplication + 5 % reordering\n")
    print(f"{'loss':>5}  {'preflight went':>14}  {'fly went':>9}  {'hover passed':>12}  wall")
    for loss, r in results.items():
        print(
            f"{loss:>5.0%}  {r['went']:>9}/{n:<4}  {r['flew']:>4}/{n:<4}  {r['passed']:>7}/{n:<4}"
            f"  {r['wall_s']:.0f} s"
        )
    for loss, r in results.items():
        refusals = r["refusals"]
        assert isinstance(refusals, Counter)
        if refusals:
            print(f"\nno-gos at {loss:.0%}: " + ", ".join(f"{k} ×{v}" for k, v in refusals.items()))
        attempts = r["attempts"]
        unanswered = r["unanswered"]
        assert isinstance(attempts, dict) and isinstance(unanswered, Counter)
        if not attempts:
            print(f"\nattempts at {loss:.0%}: not logged (no mavdq.link.requests in this tree)")
            continue
        print(f"\nattempts per request at {loss:.0%}:")
        print(f"  {'request':<34} {'count':>6} {'p50':>4} {'max':>4} {'unanswered':>10}")
        for kind in sorted(attempts):
            counts = attempts[kind]
            print(
                f"  {kind:<34} {len(counts):>6} {statistics.median(counts):>4g} "
                f"{max(counts):>4} {unanswered[kind]:>10}"
            )


if __name__ == "__main__":
    main()
