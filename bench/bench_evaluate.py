"""Benchmark of ``phev-planner evaluate`` (issue #24): N realized drives of 315 North x4, the six
evaluated strategies and the hindsight DP on each, on the process pool.

Target (issue #24): 100 realizations in <= 60 s on 2 cores. The baseline measured in the same
run is one plan of the same trip (the predicted drive: the six strategies and the hindsight
DP once, in this process), so the timing is also given as a ratio to it. Writes its section of
docs/benchmarks.md with the machine, the date and the load average before and after.

    .venv/bin/python bench/bench_evaluate.py [--realizations 100] [--workers 2] [--no-write]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench._report import machine, markers, write_section  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realizations", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    from app.services.evaluation import evaluate_trip
    from app.services.planner import PlanOptions
    from app.services.presets import THESIS_315_NORTH as T

    opts = PlanOptions(
        region=T["region"], via=list(T["via"]), round_trips=T["round_trips"], strategies=["ev_cs"]
    )
    load0 = os.getloadavg()
    # warm-up (loads the compiled kernels), then the baseline: one realization in this process
    t = time.perf_counter()
    evaluate_trip(T["origin"], T["destination"], opts, realizations=1, seed=0, workers=0)
    first_s = time.perf_counter() - t
    base = evaluate_trip(T["origin"], T["destination"], opts, realizations=1, seed=0, workers=0)
    base_real_s = base["timings_s"]["realizations_s"]
    t = time.perf_counter()
    res = evaluate_trip(
        T["origin"],
        T["destination"],
        opts,
        realizations=args.realizations,
        seed=args.seed,
        workers=args.workers,
    )
    wall_s = time.perf_counter() - t
    load1 = os.getloadavg()
    real_s = res["timings_s"]["realizations_s"]
    per_s = real_s / args.realizations
    lines = [
        f"N = {args.realizations}, {res['executor']}: {wall_s:.1f} s in all, "
        f"{real_s:.1f} s for the realizations ({per_s:.2f} s each, wall, on {args.workers} workers)",
        f"baseline (same run): one realization in this process {base_real_s:.2f} s "
        f"(warm; the warm-up run before it took {first_s:.1f} s with the route, the plan and "
        "loading the kernels)",
        f"ratio per realization (pool wall / one in-process): {per_s / base_real_s:.2f} "
        f"(ideal on {args.workers} workers: {1 / args.workers:.2f}; the pool's workers start "
        "cold and load the kernels themselves)",
        f"target 100 realizations <= 60 s: {'met' if real_s * 100 / args.realizations <= 60 else 'not met'}",
    ]
    print("\n".join(lines))
    if not args.no_write:
        start, end = markers("bench_evaluate")
        section = "\n".join(
            [
                start,
                "## evaluate: realized drives of 315 North x4 (bench/bench_evaluate.py, issue #24)",
                "",
                f"{machine()}; {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC; load average "
                f"{load0[0]:.1f} before, {load1[0]:.1f} after (2 cores shared by eight engineers).",
                "Seven strategies (the six of the issue and re-planning A-ECMS) and the hindsight DP "
                "(converged, free end) per realization.",
                "",
                *[f"- {x}" for x in lines],
                end,
            ]
        )
        write_section("bench_evaluate", section)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
