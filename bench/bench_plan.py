"""Benchmark of ``plan()`` in process (issue #28): p50 of the Kinnear Rd -> North Broadway plan.

Run:  python bench/bench_plan.py [--repeat 15] [--rounds 2] [--baseline REV] [--no-write]

The Columbus trip of ``bench/bench_api_load.py`` (Kinnear Rd -> North Broadway) with ev_cs,
aecms, aecms_preview and dp at their defaults, planned ``--repeat`` times in one process after
two warm-up plans (numba kernels loaded, the region prepared); p50 of the whole ``plan()`` and
the median of each stage of ``Plan.timings_s``.

``--baseline REV`` also measures the git revision ``REV`` (extracted with ``git archive`` into a
temporary folder), alternating base / current processes ``--rounds`` times, so that before
and after see the same load; the table gives both and their ratio. The base copy compiles
its own numba cache the first time (minutes on a loaded machine).

Replaces its own section of ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = Path(os.environ.get("PHEV_BENCH_ROOT", HERE.parent)).resolve()
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(HERE))
from _report import extract_revision, machine, markers, write_section  # noqa: E402

START, END = markers("bench_plan")
ORIGIN = (39.9981, -83.0400)  # Kinnear Rd (bench_api_load's BODY)
DESTINATION = (40.0309, -83.0291)  # North Broadway
STRATEGIES = ["ev_cs", "aecms", "aecms_preview", "dp"]


def measure(repeat: int) -> dict:
    """Plan the trip ``repeat`` times in this process (APIs the baseline also has)."""
    from app.schemas import PlanOptions
    from app.services.planner import plan

    opts = PlanOptions(region="columbus", strategies=STRATEGIES)
    for _ in range(2):  # warm-up: kernels, region, caches
        plan(ORIGIN, DESTINATION, opts)
    wall: list[float] = []
    cpu: list[float] = []
    stages: dict[str, list[float]] = {}
    co2: dict[str, float] = {}
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        p = plan(ORIGIN, DESTINATION, opts)
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        for k, v in p.timings_s.items():
            stages.setdefault(k, []).append(v)
        co2 = {n: float(r.co2.co2_g) for n, r in p.results.items()}
        if p.dp_free_end is not None:
            co2["dp free end"] = float(p.dp_free_end["co2_g"])
    return {
        "p50_ms": float(np.median(wall)) * 1e3,
        "p90_ms": float(np.percentile(wall, 90)) * 1e3,
        "cpu_p50_ms": float(np.median(cpu)) * 1e3,
        "stages_ms": {k: float(np.median(v)) * 1e3 for k, v in stages.items()},
        "co2_g": co2,
        "steps": int(p.problem.steps.dt_s.size),
        "load": os.getloadavg()[0],
    }


def _child(root: Path, repeat: int) -> dict:
    env = dict(os.environ, PHEV_BENCH_ROOT=str(root), PYTHONPATH=str(root))
    out = subprocess.run(
        [sys.executable, str(HERE / "bench_plan.py"), "--child", "--repeat", str(repeat)],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
    )
    if out.returncode:
        raise RuntimeError(f"child {root} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--baseline", default=None, help="git revision to measure alongside")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ.setdefault("PHEV_CACHE_DIR", str(Path(tempfile.gettempdir()) / "phev-bench-cache"))
    if args.child:
        print(json.dumps(measure(args.repeat)))
        return 0
    base_rev = None
    trees = {"current": HERE.parent}
    if args.baseline:
        base_rev = subprocess.run(
            ["git", "rev-parse", "--short=10", args.baseline],
            cwd=HERE.parent,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        trees = {"base": extract_revision(base_rev), "current": HERE.parent}
    res: dict[str, list[dict]] = {}
    for _ in range(args.rounds):
        for label, root in trees.items():
            r = _child(root, args.repeat)
            res.setdefault(label, []).append(r)
            print(label, json.dumps(r), flush=True)

    def med(label: str, key: str) -> float:
        return float(np.median([r[key] for r in res[label]]))

    def stage(label: str, key: str) -> float:
        vals = [r["stages_ms"].get(key) for r in res[label]]
        vals = [v for v in vals if v is not None]
        return float(np.median(vals)) if vals else float("nan")

    labels = list(trees)
    keys = sorted(
        {k for r in res["current"] for k in r["stages_ms"]}
        | {k for lbl in labels for r in res[lbl] for k in r["stages_ms"]}
    )
    lines = ["| measure | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    lines.append(
        "| **plan() p50 / p90 [ms]** | "
        + " | ".join(f"**{med(lb, 'p50_ms'):.1f}** / {med(lb, 'p90_ms'):.1f}" for lb in labels)
        + " |"
    )
    lines.append(
        "| plan() CPU time p50 [ms] (what the load changes least) | "
        + " | ".join(f"{med(lb, 'cpu_p50_ms'):.1f}" for lb in labels)
        + " |"
    )
    for k in keys:
        lines.append(
            f"| stage `{k}` [ms] | " + " | ".join(f"{stage(lb, k):.1f}" for lb in labels) + " |"
        )
    names = sorted({n for lb in labels for n in res[lb][-1]["co2_g"]})
    for n in names:
        lines.append(
            f"| CO2 {n} [g] | "
            + " | ".join(
                f"{res[lb][-1]['co2_g'][n]:.3f}" if n in res[lb][-1]["co2_g"] else "-"
                for lb in labels
            )
            + " |"
        )
    lines.append(
        "| load average (1 min), end of process | "
        + " | ".join(f"{med(lb, 'load'):.1f}" for lb in labels)
        + " |"
    )
    if base_rev:
        lines.append(
            f"\nplan() wall p50 base / current: {med('base', 'p50_ms') / med('current', 'p50_ms'):.2f}; "
            f"CPU time p50 base / current: "
            f"{med('base', 'cpu_p50_ms') / med('current', 'cpu_p50_ms'):.2f} (same run, "
            "alternating processes)."
        )
    table = "\n".join(lines)
    print(table)
    if args.no_write:
        return 0
    steps = res["current"][0]["steps"]
    section = "\n".join(
        [
            START,
            "## plan() in process (`bench/bench_plan.py`)",
            "",
            f"Run {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC on {machine()}; load average "
            f"{os.getloadavg()[0]:.1f} at the end (the machine was shared: compare the ratio "
            "within the run, not absolute times).",
            "",
            f"Kinnear Rd -> North Broadway (Columbus, {steps} steps), ev_cs + aecms + "
            f"aecms_preview + dp at their defaults; {args.repeat} plans per process after two "
            f"warm-up plans, median over {args.rounds} fresh processes"
            + (
                f", alternating the base revision `{base_rev}` and the current tree"
                if base_rev
                else ""
            )
            + ". Target (issue #28): p50 <= 8 ms.",
            "",
            table,
            END,
        ]
    )
    write_section("bench_plan", section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
