"""Batch planning for fleets (issue #29 item 3): N Columbus/Portland trips with ev_cs + aecms
+ dp through the batch service code on W worker processes, against the same trips planned one
by one through :func:`app.services.planner.plan` in this process (the baseline, measured in the
same run on a subset of the trips and scaled per trip).

Trips: origin and destination are random road-graph nodes of one region (Columbus and
Portland alternately, fixed seed), 2-12 km apart in a straight line; initial SOC uniform in
0.5-0.95; the bundled vehicle. The batch runs the service's :func:`execute` on the job
machinery's worker processes, started and warmed first with one trip each (that cold start is
reported apart); the baseline's plan() runs warm too. Each row's CPU time in its worker gives
what the same batch needs on otherwise idle cores (the machine is shared).

Run:  python bench/bench_batch.py [--trips 1000] [--workers 2] [--baseline-trips 30] [--no-write]

Writes its section of docs/benchmarks.md (machine, date, load average before and after).
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._report import machine, markers, write_section  # noqa: E402

STRATEGIES = ["ev_cs", "aecms", "dp"]


def draw_trips(n: int, seed: int = 29) -> list[dict]:
    """``n`` trips, Columbus and Portland alternately, ends 2-12 km apart (straight line)."""
    from gis.regions import load_region

    rng = np.random.default_rng(seed)
    graphs = {name: load_region(name).graph for name in ("columbus", "portland")}
    out: list[dict] = []
    while len(out) < n:
        name = ("columbus", "portland")[len(out) % 2]
        g = graphs[name]
        i, j = rng.integers(0, g.n_nodes, 2)
        a = (float(g.node_lat_deg[i]), float(g.node_lon_deg[i]))
        b = (float(g.node_lat_deg[j]), float(g.node_lon_deg[j]))
        dy = (a[0] - b[0]) * 111_195.0
        dx = (a[1] - b[1]) * 111_195.0 * math.cos(math.radians(a[0]))
        if not 2000.0 <= math.hypot(dx, dy) <= 12000.0:
            continue
        out.append(
            {
                "trip_id": f"{name}-{len(out)}",
                "origin": {"lat_deg": a[0], "lon_deg": a[1]},
                "destination": {"lat_deg": b[0], "lon_deg": b[1]},
                "soc_init": round(float(rng.uniform(0.5, 0.95)), 3),
            }
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trips", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--baseline-trips", type=int, default=30)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()

    from app.schemas_batch import BatchRequest
    from app.services.fleet_batch import run_trip, trip_tasks
    from app.services.planner import PlanOptions, plan

    load0 = os.getloadavg()
    trips = draw_trips(args.trips)
    req = BatchRequest.model_validate({"trips": trips, "strategies": STRATEGIES})
    tasks = trip_tasks(req)

    # baseline: the first trips one by one through plan() here (warm), then the same trips
    # through the batch's own per-trip code here (what plan() adds: the free-end DP, JSON)
    sub = tasks[: args.baseline_trips]
    run_trip(sub[0])  # warm: kernels, regions, snapping indexes
    plan(sub[0]["origin"], sub[0]["destination"], PlanOptions(region=run_trip(sub[0])["region"]))
    t0 = time.perf_counter()
    for t in sub:
        region = "columbus" if t["trip_id"].startswith("columbus") else "portland"
        opts = PlanOptions(region=region, strategies=STRATEGIES, soc_init=t["soc_init"])
        try:
            plan(t["origin"], t["destination"], opts).to_dict()
        except Exception:  # noqa: BLE001, S110 -- a trip the batch reports as an error row
            pass
    plan_per_trip = (time.perf_counter() - t0) / len(sub)
    t0 = time.perf_counter()
    serial_rows = [run_trip(t) for t in sub]
    batch_serial_per_trip = (time.perf_counter() - t0) / len(sub)
    share: dict[str, float] = {}
    for r in serial_rows:
        for name, res in r["results"].items():
            share[name] = share.get(name, 0.0) + float(res.get("compute_time_s") or 0.0)

    # the batch: the service's own execute() on the job machinery's worker processes; first
    # started and warmed with one trip each (the cold start is reported apart), then timed
    import functools
    from concurrent.futures import wait as wait_all

    from app.paths import catalogue_paths
    from app.services.executors import make_executor
    from app.services.fleet_batch import execute, run_trips
    from app.services.jobs import init_worker

    store_file, regions_folder = catalogue_paths()
    init = functools.partial(init_worker, catalogue=(str(store_file), str(regions_folder)))
    ex = make_executor("process", args.workers, warm=False, dask_scheduler=None, init=init)
    t0 = time.perf_counter()
    ex.start()
    wait_all([ex.submit(run_trips, [tasks[k]]) for k in range(args.workers)])
    cold_s = time.perf_counter() - t0
    rows: list[dict] = []
    try:
        t0 = time.perf_counter()
        execute(ex.submit, tasks, args.workers, lambda new, _n: rows.extend(new))
        wall = time.perf_counter() - t0
    finally:
        ex.shutdown()
    rows.sort(key=lambda r: r["index"])
    load1 = os.getloadavg()
    ok = [r for r in rows if r["status"] == "ok"]
    errors: dict[str, int] = {}
    for r in rows:
        if r["status"] != "ok":
            kind = r["problem"]["type"].rsplit(":", 1)[-1]
            errors[kind] = errors.get(kind, 0) + 1
    strat_s = {
        n: sum(float(r["results"][n]["compute_time_s"] or 0) for r in ok) for n in STRATEGIES
    }
    total_strat = sum(strat_s.values())
    km = sum(r["distance_m"] for r in ok) / 1000.0
    baseline_total = plan_per_trip * len(tasks)
    cpu = sum(r["timings_s"]["cpu"] for r in ok)
    stages = sum(r["timings_s"]["route_profile_velocity"] for r in ok)
    strat_wall = sum(r["timings_s"]["strategies"] for r in ok)
    per_1000_quiet = cpu / len(ok) * 1000 / args.workers if ok else math.nan
    lines = [
        f"- {len(tasks)} trips ({len(ok)} ok, {sum(errors.values())} error rows"
        + (f": {', '.join(f'{k} {v}' for k, v in sorted(errors.items()))}" if errors else "")
        + f"), {km:.0f} km in all, strategies {' + '.join(STRATEGIES)}",
        f"- **batch on {args.workers} worker processes: {wall:.1f} s** "
        f"({wall / len(tasks) * 1000:.0f} ms per trip, so {wall / len(tasks) * 1000:.0f} s for "
        f"1,000 trips at this load; target <= 60 s for 1,000 trips on 2 cores), after "
        f"{cold_s:.1f} s to start and warm the workers (numba cache, one trip each)",
        f"- CPU time in the workers: {cpu / max(1, len(ok)) * 1000:.0f} ms per trip, so "
        f"**projected ~{per_1000_quiet:.0f} s for 1,000 trips on {args.workers} otherwise idle "
        "cores** (a projection from CPU time, which the other work on the machine does not add "
        "to, though it may slow it through shared caches; not measured on an idle machine; "
        f"wall in the workers: route + profile + "
        f"velocity {100 * stages / max(1e-9, stages + strat_wall):.0f} %, strategies "
        f"{100 * strat_wall / max(1e-9, stages + strat_wall):.0f} %)",
        f"- baseline, the same trips one by one through plan() in one process (warm, measured on "
        f"{len(sub)} of them): {plan_per_trip * 1000:.0f} ms per trip -> {baseline_total:.0f} s "
        f"for {len(tasks)}; **ratio batch / one-by-one = {wall / baseline_total:.2f}**",
        f"- the batch's per-trip code in one process on the same {len(sub)} trips: "
        f"{batch_serial_per_trip * 1000:.0f} ms per trip ({batch_serial_per_trip / plan_per_trip:.2f} "
        "of plan(): no free-end DP beside the terminal DP, no plan JSON or traces)",
        "- strategy time over the batch's ok trips (workers' compute_time_s): "
        + ", ".join(f"{n} {100 * v / total_strat:.0f} %" for n, v in strat_s.items())
        + (
            f"; **the DP dominates** ({strat_s['dp']:.0f} of {total_strat:.0f} s in the workers)"
            if strat_s.get("dp", 0) > 0.5 * total_strat
            else ""
        ),
        f"- load average (1/5/15 min) before {load0[0]:.1f}/{load0[1]:.1f}/{load0[2]:.1f}, after "
        f"{load1[0]:.1f}/{load1[1]:.1f}/{load1[2]:.1f}: the machine is shared with other work, "
        "the timings are upper bounds of a quiet machine",
    ]
    print("\n".join(lines))
    if args.no_write:
        return
    start, end = markers("bench_batch")
    section = "\n".join(
        [
            start,
            "## Batch planning for fleets (`bench/bench_batch.py`)",
            "",
            f"{dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC, {machine()}. "
            f"`python bench/bench_batch.py --trips {args.trips} --workers {args.workers} "
            f"--baseline-trips {args.baseline_trips}`. Trips: random graph nodes 2-12 km apart, "
            "Columbus and Portland alternately (seed 29), initial SOC 0.5-0.95.",
            "",
            *lines,
            end,
        ]
    )
    write_section("bench_batch", section)


if __name__ == "__main__":
    main()
