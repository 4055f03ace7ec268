"""Benchmark of the cold start (issue #28): a cold ``phev-planner route`` against
``python -c "import numpy"``, and the first run after a clone (the numba compile).

Run:  python bench/bench_cold.py [--repeat 7] [--compile] [--no-write]

* **cold route**: ``python -m app.cli route`` for Kinnear Rd -> North Broadway (Columbus) in a
  fresh process, alternated with ``python -c "import numpy"`` ``--repeat`` times; medians of
  the wall time and their ratio (the ratio is what the load changes least: both run one
  right after the other). The region's graph cache is warm (the route runs once before).
* **first run after a clone** (``--compile``): ``python -m tests.precompile`` (the server's
  warm-up: every region, a tiny plan with every strategy, the eco and re-planning kernels)
  with ``NUMBA_CACHE_DIR`` pointing at an empty folder, so numba compiles every kernel as in a
  fresh clone; then once more on the now-warm folder (loading the cached kernels). Wall time,
  the CPU time of the process and the load average. ``import numpy`` is its baseline too.

Replaces its own section of ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from _report import machine, markers, write_section  # noqa: E402

START, END = markers("bench_cold")
ROUTE = [
    "-m",
    "app.cli",
    "route",
    "--region",
    "columbus",
    "--from",
    "39.9981,-83.0400",
    "--to",
    "40.0309,-83.0291",
]
NUMPY = ["-c", "import numpy"]


def timed(
    args: list[str], env: dict[str, str] | None = None, root: Path = ROOT
) -> tuple[float, float]:
    """Run ``python ARGS`` in ``root``; (wall time, CPU time of the child) [s]."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, *args],
        cwd=root,
        env=dict(env or os.environ, PYTHONPATH=str(root)),
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--compile", action="store_true", help="also time the first run's compile")
    ap.add_argument("--baseline", default=None, help="git revision whose cold route to time too")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    base = None
    if args.baseline:
        from _report import extract_revision

        rev = subprocess.run(
            ["git", "rev-parse", "--short=10", args.baseline],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        base = extract_revision(rev)
        timed(ROUTE, root=base)
    timed(ROUTE)  # the graph cache and .pyc files are warm from here on
    route_w, route_c, np_w, np_c, base_w, base_c = [], [], [], [], [], []
    for _ in range(args.repeat):
        w, c = timed(NUMPY)
        np_w.append(w)
        np_c.append(c)
        w, c = timed(ROUTE)
        route_w.append(w)
        route_c.append(c)
        if base is not None:
            w, c = timed(ROUTE, root=base)
            base_w.append(w)
            base_c.append(c)
    load_cold = os.getloadavg()[0]
    rows = [
        "| measure | wall [s] | CPU [s] | load (1 min) |",
        "|---|---|---|---|",
        f'| `python -c "import numpy"` (median of {args.repeat}) | {np.median(np_w):.3f} | '
        f"{np.median(np_c):.3f} | {load_cold:.1f} |",
        f"| cold `phev-planner route` (median of {args.repeat}) | {np.median(route_w):.3f} | "
        f"{np.median(route_c):.3f} | |",
        f"| **route / import numpy** | **{np.median(route_w) / np.median(np_w):.2f}x** | "
        f"**{np.median(route_c) / np.median(np_c):.2f}x** | target <= 1.5x |",
    ]
    if base is not None:
        rows += [
            f"| cold `phev-planner route` of `{args.baseline}` (before) | "
            f"{np.median(base_w):.3f} | {np.median(base_c):.3f} | |",
            f"| before / import numpy | {np.median(base_w) / np.median(np_w):.2f}x | "
            f"{np.median(base_c) / np.median(np_c):.2f}x | |",
        ]
    if args.compile:
        for label, extra in (
            ("two processes (the default)", {}),
            (
                "one process (`PHEV_PRECOMPILE_SERIAL=1`)",
                {"PHEV_PRECOMPILE_SERIAL": "1"},
            ),
        ):
            with tempfile.TemporaryDirectory(prefix="phev-numba-cold-") as tmp:
                env = dict(os.environ, NUMBA_CACHE_DIR=tmp, **extra)
                load0 = os.getloadavg()[0]
                w1, c1 = timed(["-m", "tests.precompile"], env)
                load1 = os.getloadavg()[0]
                w2, c2 = timed(["-m", "tests.precompile"], env)
            rows += [
                f"| first run after a clone, {label}: `python -m tests.precompile`, empty numba "
                f"cache | {w1:.1f} | {c1:.1f} | {load0:.1f} -> {load1:.1f} |",
                f"| the same, numba cache warm | {w2:.1f} | {c2:.1f} | {os.getloadavg()[0]:.1f} |",
            ]
    table = "\n".join(rows)
    print(table)
    if args.no_write:
        return 0
    section = "\n".join(
        [
            START,
            "## Cold start (`bench/bench_cold.py`)",
            "",
            f"Run {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC on {machine()}; the machine was "
            "shared (load beside each number): compare the ratios, not the absolute times. "
            "CPU time is the child's user + system time, which the load changes less than "
            "the wall time.",
            "",
            table,
            END,
        ]
    )
    write_section("bench_cold", section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
