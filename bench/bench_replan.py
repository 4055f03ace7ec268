"""A short, bounded benchmark of one re-plan (issue #25 item 7): in process, no server.

The 315 North plan (4 round trips, its two vias, 5 % eco slack): the first update of a plan
this process has not re-planned yet (its re-planning context: route, profile, predicted and
eco velocity, factor; then the update), and ``--updates`` updates after it along the trip
(lat/lon on the trip's own polyline and distances in turn, on the plan's eco schedule, every
fourth a minute late, each checked against the previous one as the API does), with the
breakdown each revision reports (``timings_s``: matching, factor, eco DP ahead). Targets
(issue #25): p50 <= 10 ms, the first update <= 200 ms.

``python bench/bench_replan.py [--updates 20] [--profile N] [--no-write]``; prints, and
writes its section of docs/benchmarks.md (``bench_replan``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=20)
    ap.add_argument("--slack", type=float, default=0.05)
    ap.add_argument(
        "--profile", type=int, default=0, help="print the N functions the updates spend most in"
    )
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    from app.services import replan as R
    from app.services.presets import THESIS_315_NORTH as T

    t = time.perf_counter()
    R.warm_eco(["challenge_x_phev"])  # what a server does before /readyz
    warm_s = time.perf_counter() - t
    plan = {  # what plan_context reads of a stored plan
        "options": {
            "region": T["region"],
            "via": [list(v) for v in T["via"]],
            "round_trips": T["round_trips"],
            "eco_time_slack": args.slack,
            "strategies": ["aecms"],
        },
        "origin": {"lat_deg": T["origin"][0], "lon_deg": T["origin"][1]},
        "destination": {"lat_deg": T["destination"][0], "lon_deg": T["destination"][1]},
        "eco": {"time_slack": args.slack},
    }
    t = time.perf_counter()
    ctx = R.plan_context("bench-replan", plan)
    context_s = time.perf_counter() - t
    t = time.perf_counter()
    prev = R.progress(ctx, soc=0.95, time_s=10.0, distance_m=100.0)
    first_update_s = time.perf_counter() - t
    prev["revision"] = 1
    trip = ctx.road.length_m
    n = args.updates
    wall: list[float] = []
    parts: dict[str, list[float]] = {}
    revs: list[dict] = []
    prof = None
    if args.profile:
        import cProfile

        prof = cProfile.Profile()
        prof.enable()
    for i in range(n):
        frac = (i + 1) / (n + 2)
        d = frac * trip
        time_s = R._eco_at(ctx, d)[1] + (60.0 if i % 4 == 3 else 0.0)
        soc = 0.95 - 0.65 * frac
        if i % 2:
            a = d * float(ctx.poly_m[-1]) / trip
            where = {
                "lat_deg": float(np.interp(a, ctx.poly_m, ctx.lat_deg)),
                "lon_deg": float(np.interp(a, ctx.poly_m, ctx.lon_deg)),
            }
        else:
            where = {"distance_m": d}
        t = time.perf_counter()
        rev = R.progress(ctx, soc=soc, time_s=time_s, previous=prev, **where)
        wall.append(1000 * (time.perf_counter() - t))
        rev["revision"] = i + 2
        revs.append(rev)
        prev = rev
        for k, v in rev["timings_s"].items():
            parts.setdefault(k, []).append(1000 * v)
    if prof is not None:
        import pstats

        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(args.profile)
        pstats.Stats(prof).sort_stats("tottime").print_stats(args.profile)
    sizes = revision_sizes(revs)
    w = np.array(wall)
    # the baseline, same run: one constant-factor ECMS run over the whole trip (fixed work)
    from simcore.replan import charge_depletion_factor

    base = []
    for _ in range(5):
        t = time.perf_counter()
        charge_depletion_factor(ctx.problem, tolerance=100.0, guess=None)  # 2 runs: 0, s_max
        base.append(500 * (time.perf_counter() - t))
    base_ms = float(np.median(base))
    lines = []
    load = os.getloadavg()
    lines.append(f"warm-up (kernels, cost surfaces) {warm_s:.1f} s")
    lines.append(
        f"first update of an uncached plan: context {context_s:.2f} s + update "
        f"{1000 * first_update_s:.0f} ms = {context_s + first_update_s:.2f} s (target 0.2 s)"
    )
    lines.append(
        f"{n} updates: p50 {np.percentile(w, 50):.1f} ms, p95 {np.percentile(w, 95):.1f} ms, "
        f"max {w.max():.1f} ms (target p50 10 ms)"
    )
    lines.append(
        "  of which (p50): "
        + ", ".join(f"{k} {np.percentile(v, 50):.1f} ms" for k, v in parts.items())
    )
    lines.append(
        f"revision size, {len(revs)} revisions: on the wire (JSON) full "
        f"{sizes['wire_full'] / 1000:.1f} KB -> compact {sizes['wire_compact'] / 1000:.2f} KB "
        f"(p50); store growth per revision (SQLite file + WAL, after a checkpoint) full "
        f"{sizes['store_full'] / 1000:.1f} KB -> compact {sizes['store_compact'] / 1000:.2f} KB "
        "(targets 4 KB and 2 KB)"
    )
    lines.append(
        f"baseline (same run): one constant-factor ECMS run over the whole trip {base_ms:.1f} ms;"
        f" update p50 / baseline = {np.percentile(w, 50) / base_ms:.1f}"
    )
    print("\n".join(lines))
    if not args.no_write:
        from datetime import UTC, datetime

        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _report import machine, markers, write_section

        start, end = markers("bench_replan")
        now = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
        body = [
            start,
            "## Re-planning one vehicle (bench/bench_replan.py, issues #25 item 7 and #29 item 1)",
            "",
            f"Machine: {machine()}; {now}; load average {load[0]:.1f} at the start, "
            f"{os.getloadavg()[0]:.1f} at the end (shared machine). In process, no server: the "
            f"315 North plan (4 round trips, two vias, {args.slack:g} eco slack).",
            "",
            *[f"* {x}" for x in lines],
            end,
        ]
        write_section("bench_replan", "\n".join(body))
    return 0


def revision_sizes(revs: list[dict]) -> dict[str, float]:
    """Median JSON bytes of the revisions, full and compact, and what storing them grows an
    SQLite store by per revision (each form in a store of its own)."""
    import json
    import tempfile

    from app.store import Store
    from app.store.revisions_compact import compact_revision

    out = {
        "wire_full": float(np.median([len(json.dumps(r)) for r in revs])),
        "wire_compact": float(np.median([len(json.dumps(compact_revision(r))) for r in revs])),
    }
    request = {"distance_m": 1000.0, "soc": 0.8, "time_s": 100.0}
    for name, form in (("store_full", lambda r: r), ("store_compact", compact_revision)):
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "s.sqlite"
            store = Store(path)

            store.add_revision("warm", request, form(revs[0]))
            before = _sqlite_size(path)
            for k, r in enumerate(revs * 5):
                store.add_revision(f"p{k % 7}", request, form(r))
            out[name] = (_sqlite_size(path) - before) / (5 * len(revs))
            store.close()
    return out


def _sqlite_size(path: Path) -> int:
    import sqlite3

    with sqlite3.connect(path) as con:  # the WAL folded into the file first
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    return path.stat().st_size


if __name__ == "__main__":
    raise SystemExit(main())
