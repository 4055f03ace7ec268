"""Benchmark of the default (refining) DP's CPU time, before and after, and of its tube width
(issue #28, the DP rows).

Run:  python bench/bench_dp_refine.py [--baseline REV] [--rounds 2] [--no-write]

* **default DP** (1401 points, then 40,001 in a tube, doubling while the CO2 changes by more
  than 0.1 %): CPU time (``time.process_time``, best of 3 after a warm-up) and CO2 on
  UDDS x 6 and on one UDDS from SOC 0.32 (the floor binds), with ``terminal`` floor (the plan's
  DP) and free (the plan's free-end DP); with ``--baseline REV`` the same in a process of that
  revision (``git archive``), alternating, so the ratio is of one run.
* **tube width**: the first refinement's tube (``TUBE_AUTO``, 0.02) at 0.01 and 0.005 on
  UDDS x 6: CPU time and CO2, to see what a narrower tube would cost in optimality.

Replaces its own section of ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = Path(os.environ.get("PHEV_BENCH_ROOT", HERE.parent)).resolve()
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(HERE))
from _report import machine, markers, write_section  # noqa: E402

START, END = markers("bench_dp_refine")


def _cases() -> dict:
    from simcore.cycles import load_cycle
    from simcore.problem import TripProblem

    return {
        "UDDS x 6": TripProblem.create(load_cycle("udds").repeat(6)),
        "UDDS from SOC 0.32": TripProblem.create(load_cycle("udds"), soc_init=0.32),
    }


def _best_cpu(fn, repeat: int = 3) -> tuple[float, object]:
    out = fn()
    best = float("inf")
    for _ in range(repeat):
        c = time.process_time()
        out = fn()
        best = min(best, time.process_time() - c)
    return best, out


def measure(tubes: bool) -> dict:
    import simcore.strategies.dp as dpm
    from simcore.strategies import get_strategy

    res: dict = {"default": {}, "tube": {}, "load": 0.0}
    cases = _cases()
    for name, p in cases.items():
        for term in ("floor", "free"):
            s = get_strategy("dp", terminal=term)
            t, r = _best_cpu(lambda s=s, p=p: s.solve(p))
            res["default"][f"{name}, {term}"] = {"cpu_ms": t * 1e3, "co2_g": r.co2.co2_g}
    if tubes:
        p = cases["UDDS x 6"]
        keep = dpm.TUBE_AUTO
        try:
            for tube in (0.02, 0.01, 0.005):
                dpm.TUBE_AUTO = tube
                for term in ("floor", "free"):
                    s = get_strategy("dp", terminal=term)
                    t, r = _best_cpu(lambda s=s: s.solve(p), repeat=1)
                    res["tube"][f"{tube}, {term}"] = {"cpu_ms": t * 1e3, "co2_g": r.co2.co2_g}
        finally:
            dpm.TUBE_AUTO = keep
    res["load"] = os.getloadavg()[0]
    return res


def _child(root: Path, tubes: bool) -> dict:
    env = dict(os.environ, PHEV_BENCH_ROOT=str(root), PYTHONPATH=str(root))
    cmd = [sys.executable, str(HERE / "bench_dp_refine.py"), "--child"]
    if tubes:
        cmd.append("--tubes")
    out = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(f"child {root} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--baseline", default=None)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--tubes", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(measure(args.tubes)))
        return 0
    from _report import extract_revision

    trees = {"current": HERE.parent}
    base_rev = None
    if args.baseline:
        base_rev = subprocess.run(
            ["git", "rev-parse", "--short=10", args.baseline],
            cwd=HERE.parent,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        trees = {"base": extract_revision(base_rev), "current": HERE.parent}
    runs: dict[str, list[dict]] = {}
    for i in range(args.rounds):
        for label, root in trees.items():
            r = _child(root, tubes=(label == "current" and i == 0))
            runs.setdefault(label, []).append(r)
            print(label, json.dumps(r), flush=True)

    def best(label: str, key: str) -> float:
        return min(r["default"][key]["cpu_ms"] for r in runs[label])

    keys = list(runs["current"][0]["default"])
    labels = list(trees)
    lines = [
        "| default DP | "
        + " | ".join(f"CPU {lb} [ms]" for lb in labels)
        + (" | base / current" if base_rev else "")
        + " | CO2 "
        + " / ".join(labels)
        + " [g] |",
        "|---|" + "---|" * (len(labels) + (1 if base_rev else 0) + 1),
    ]
    for k in keys:
        cells = [f"{best(lb, k):.0f}" for lb in labels]
        if base_rev:
            cells.append(f"{best('base', k) / best('current', k):.2f}")
        cells.append(" / ".join(f"{runs[lb][0]['default'][k]['co2_g']:.3f}" for lb in labels))
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    lines.append(
        "| load average (1 min), end of process | "
        + " | ".join(f"{max(r['load'] for r in runs[lb]):.1f}" for lb in labels)
        + " |"
    )
    tube = runs["current"][0]["tube"]
    lines += [
        "",
        "| UDDS x 6, first refinement's tube, terminal | CPU [ms] | CO2 [g] |",
        "|---|---|---|",
    ]
    for k, v in tube.items():
        lines.append(f"| {k} | {v['cpu_ms']:.0f} | {v['co2_g']:.3f} |")
    table = "\n".join(lines)
    print(table)
    if args.no_write:
        return 0
    section = "\n".join(
        [
            START,
            "## The default DP's CPU time (`bench/bench_dp_refine.py`)",
            "",
            f"Run {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC on {machine()}; load average "
            f"{os.getloadavg()[0]:.1f} at the end. CPU time (best of 3 after a warm-up), which the "
            "shared machine changes less than the wall time"
            + (f"; base `{base_rev}` and the current tree alternate" if base_rev else "")
            + ". Targets (issue #28): thesis resolution <= 0.3 s, default <= 0.1 s on UDDS x 6.",
            "",
            table,
            END,
        ]
    )
    write_section("bench_dp_refine", section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
