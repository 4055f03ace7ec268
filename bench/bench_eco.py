"""Benchmarks of eco velocity and re-planning (issue #14): eco DP time on a 5 km route and on
the 315 North trip at ~40 mi, the resolution study (default grid against 4x finer ones), and
the latency of progress updates against a live loopback server.

* **Eco DP**: :func:`simcore.eco_velocity.eco_velocity` with the trip's eco factor
  (:func:`app.services.eco.eco_equivalence_factor`) and a budget of the predicted time x 1.05, warm (JIT compiled, candidate hulls of the
  vehicle cached), in the default tube against the whole grid at the same steps (same run,
  ratio); the one-off hull build of a new process is reported beside it.
* **Resolution**: CO2 on the eco profile (the DP's own estimate, the DP power split and
  A-ECMS replayed on it) at the default grid (10 m, 1.25 J/kg, tube) against the whole grid,
  a grid 4x finer in both steps (tube and whole), the old default (20 m, 2.5 J/kg) and 5 m /
  0.625 J/kg, on one round trip of 315 North; default against 4x finer on the 43.6 mi trip.
* **Progress**: ``phev-planner serve`` on a free port with a throw-away store; one plan of
  315 North x 7 round trips (43.6 mi) with the eco velocity; then ``POST
  /v1/plans/{id}/progress`` at 60 positions along the trip (distance or lat/lon in turn, the
  lat/lon of the same trip position), on the plan's schedule but every fourth report a
  minute late, one client, back to back. The first update builds the plan's re-planning context (route,
  profile, predicted and eco velocity) and is reported apart.

Writes its section of docs/benchmarks.md (``python bench/bench_eco.py``; ``--no-write`` to
only print).
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench._report import machine, markers, write_section  # noqa: E402

ROUND_TRIPS_40MI = 7


def _trip(round_trips):
    from app.services.planner import PlanOptions, cycle_from_profile, join_profiles, route_legs
    from app.services.presets import THESIS_315_NORTH as T
    from gis.regions import load_region
    from simcore.vehicle import load_vehicle

    region, vehicle = load_region("columbus"), load_vehicle("challenge_x_phev")
    opts = PlanOptions(round_trips=round_trips)
    pts = (
        [T["origin"], *T["via"], T["destination"]]
        if round_trips
        else [T["origin"], T["destination"]]
    )
    prof = join_profiles(region, route_legs(region, pts, "distance", vehicle, None), True)
    return prof, cycle_from_profile(prof, opts, "315"), vehicle


def _timed(fn, repeats):
    times, res = [], None
    for _ in range(repeats + 1):
        t = time.perf_counter()
        res = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times[1:]), res


def eco_dp_times(repeats: int) -> dict[str, object]:
    from app.services.eco import eco_equivalence_factor, trip_eco_road, trip_eco_velocity
    from simcore import eco_velocity as E
    from simcore.problem import TripProblem

    out: dict[str, object] = {}
    t = time.perf_counter()
    E.cost_surface(
        __import__("simcore.vehicle", fromlist=["load_vehicle"]).load_vehicle("challenge_x_phev"),
        2.3,
        speed_max_mps=30.0,
        power_min_w=-250e3,
    )
    out["hull_build_s"] = time.perf_counter() - t
    for label, rt, slack in (
        ("5 km (Kinnear Rd -> N Broadway, one way), slack 5 %", None, 0.05),
        (f"315 North x {ROUND_TRIPS_40MI} round trips, slack 5 %", ROUND_TRIPS_40MI, 0.05),
        ("315 North preset (x 4 round trips), slack 0 (grid refined)", 4, 0.0),
    ):
        prof, cycle, veh = _trip(rt)
        pr = TripProblem.create(cycle, veh)
        s = eco_equivalence_factor(pr).equivalence_factor
        budget = cycle.duration_s * (1.0 + slack)
        if slack > 0:
            road = trip_eco_road(prof, "typical", None, rt)

            def run(road=road, s=s, veh=veh, budget=budget):
                return E.eco_velocity(
                    road, veh, equivalence_factor=s, time_budget_s=budget, if_infeasible="fastest"
                )

            def run_whole(road=road, s=s, veh=veh, budget=budget):
                return E.eco_velocity(
                    road,
                    veh,
                    equivalence_factor=s,
                    time_budget_s=budget,
                    if_infeasible="fastest",
                    tube_j_per_kg=None,
                )

            median, res = _timed(run, repeats)
            base, res_b = _timed(run_whole, repeats)
            extra = {
                "baseline_s": base,
                "baseline_solves": res_b.solves,
                "baseline_cells": res_b.options["cells"],
                "cells": res.options["cells"],
                "co2_model_g": res.co2_model_g,
                "baseline_co2_model_g": res_b.co2_model_g,
            }
        else:

            def run_ref(prof=prof, veh=veh, s=s, budget=budget, pr=pr, rt=rt):
                return trip_eco_velocity(
                    prof,
                    veh,
                    driver="typical",
                    seed=None,
                    round_trips=rt,
                    equivalence_factor=s,
                    time_budget_s=budget,
                    soc_min=pr.soc_min,
                    soc_max=pr.soc_max,
                    name="eco",
                )[1]

            median, res = _timed(run_ref, repeats)
            extra = {"refined": res.options["refined"]}
        out[label] = {
            "km": res.distance_m[-1] / 1000,
            "median_s": median,
            "solves": res.solves,
            "nodes": res.options["nodes"],
            "states": res.options["states"],
            "budget_met": res.time_budget_met,
            **extra,
        }
    return out


RESOLUTION_GRIDS = (  # (distance step [m], kinetic-energy step [J/kg], tube?)
    (10.0, 1.25, True),  # the default
    (10.0, 1.25, False),
    (2.5, 0.3125, True),  # 4x finer in both steps
    (2.5, 0.3125, False),
    (20.0, 2.5, False),  # the default before the tube
    (5.0, 0.625, False),
)


def resolution(round_trips: int, grids=RESOLUTION_GRIDS) -> list[dict[str, object]]:
    """CO2 on the eco profile at each grid: the DP's own estimate, the DP power split and
    A-ECMS replayed on it at 1 Hz (the numbers a plan reports)."""
    from app.services.eco import eco_equivalence_factor, trip_eco_road
    from simcore import eco_velocity as E
    from simcore.problem import TripProblem
    from simcore.strategies import get_strategy

    prof, cycle, veh = _trip(round_trips)
    s = eco_equivalence_factor(TripProblem.create(cycle, veh)).equivalence_factor
    budget = cycle.duration_s * 1.05
    rows = []
    for ds, de, tube in grids:
        road = trip_eco_road(prof, "typical", None, round_trips, ds)
        t = time.perf_counter()
        res = E.eco_velocity(
            road,
            veh,
            equivalence_factor=s,
            time_budget_s=budget,
            kinetic_step_j_per_kg=de,
            if_infeasible="fastest",
            tube_j_per_kg=E.TUBE_J_PER_KG if tube else None,
        )
        dt = time.perf_counter() - t
        pr = TripProblem.create(res.cycle, veh)
        rows.append(
            {
                "ds": ds,
                "de": de,
                "tube": tube,
                "co2_aecms_g": get_strategy("aecms").solve(pr).co2.co2_g,
                "co2_dp_g": get_strategy("dp").solve(pr).co2.co2_g,
                "co2_model_g": res.co2_model_g,
                "time_s": dt,
                "trip_s": res.trip_time_s,
                "met": res.time_budget_met,
                "cells": res.options["cells"],
                "binding": res.options.get("tube_binding", False),
            }
        )
    return rows


def resolution_lines(title: str, rows: list[dict[str, object]]) -> list[str]:
    base = rows[0]

    def rel(r, k):
        return f"{100 * (r[k] / base[k] - 1):+.2f} %"

    lines = [
        title,
        "",
        "| distance step | kinetic-energy step | solved in | DP model CO2 | vs default | DP split on it | vs default "
        "| A-ECMS on it | vs default | trip time | cells | DP time |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        where = ("tube" + (" (binding)" if r["binding"] else "")) if r["tube"] else "whole grid"
        lines.append(
            f"| {r['ds']:g} m | {r['de']:g} J/kg | {where} | {r['co2_model_g']:.1f} g | {rel(r, 'co2_model_g')} "
            f"| {r['co2_dp_g']:.1f} g | {rel(r, 'co2_dp_g')} | {r['co2_aecms_g']:.1f} g | {rel(r, 'co2_aecms_g')} "
            f"| {r['trip_s']:.0f} s | {r['cells'] / 1e6:.1f} M | {r['time_s']:.2f} s |"
        )
    return lines


def free_port() -> int:
    with socket.socket() as sck:
        sck.bind(("127.0.0.1", 0))
        return sck.getsockname()[1]


def _trip_position(rest_route: dict, from_m: float):
    """lat/lon at a trip distance, on the trip's own polyline: the ``rest.route`` of a revision
    made at ``from_m`` (the plan's ``route`` geometry is one way and simplified: tens of metres
    off the road, where a report would snap to another pass)."""
    from gis.geodesy import polyline_cumulative_m

    c = np.asarray(rest_route["geometry"]["coordinates"], dtype=float)
    along = polyline_cumulative_m(c[:, 0], c[:, 1])
    scale = along[-1] / float(rest_route["properties"]["length_m"])

    def at(d_m: float) -> tuple[float, float]:
        x = (d_m - from_m) * scale
        return float(np.interp(x, along, c[:, 1])), float(np.interp(x, along, c[:, 0]))

    return at


def progress_latency(n: int) -> dict[str, float]:
    from app.services.presets import THESIS_315_NORTH as T

    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        env = {
            **os.environ,
            "PHEV_STORE_PATH": str(Path(tmp) / "plans.sqlite"),
            "PHEV_WORKERS": "1",
            "PYTHONPATH": str(ROOT),
        }
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "app.cli",
                "serve",
                "--port",
                str(port),
                "--log-level",
                "warning",
            ],
            cwd=ROOT,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        url = f"http://127.0.0.1:{port}"
        try:
            for _ in range(600):
                try:
                    if httpx.get(url + "/readyz", timeout=2).status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                time.sleep(0.2)
            body = {
                "origin": {"lat_deg": T["origin"][0], "lon_deg": T["origin"][1]},
                "destination": {"lat_deg": T["destination"][0], "lon_deg": T["destination"][1]},
                "via": [{"lat_deg": a, "lon_deg": b} for a, b in T["via"]],
                "region": "columbus",
                "round_trips": ROUND_TRIPS_40MI,
                "strategies": ["aecms"],
                "eco_velocity": {"time_slack": 0.05},
            }
            with httpx.Client(base_url=url, timeout=300) as c:
                r = c.post("/v1/plans", json=body, headers={"Prefer": "respond-async"})
                pid = r.json()["id"]
                while c.get(f"/v1/jobs/{pid}").json()["status"] in ("queued", "running"):
                    time.sleep(0.5)
                p = c.get(f"/v1/plans/{pid}").json()
                trip_m = p["trip"]["distance_m"]
                t = time.perf_counter()
                first = c.post(
                    f"/v1/plans/{pid}/progress",
                    json={"distance_m": 100.0, "soc": 0.95, "time_s": 10},
                )
                first_s = time.perf_counter() - t
                assert first.status_code == 201, first.text
                lat_ms, base_ms, timing_ms = [], [], []
                position = _trip_position(first.json()["rest"]["route"], 100.0)
                for i in range(n):
                    frac = (i + 1) / (n + 2)
                    soc = 0.95 - 0.65 * frac
                    # on schedule, but every fourth report a minute late
                    time_s = frac * p["eco"]["eco_time_s"] + (60.0 if i % 4 == 3 else 0.0)
                    if i % 2:  # the lat/lon of the trip position (the route is driven out and back)
                        lat, lon = position(frac * trip_m)
                        q = {"lat_deg": lat, "lon_deg": lon, "soc": soc, "time_s": time_s}
                    else:
                        q = {"distance_m": frac * trip_m, "soc": soc, "time_s": time_s}
                    t = time.perf_counter()
                    r = c.post(f"/v1/plans/{pid}/progress", json=q)
                    lat_ms.append(1000 * (time.perf_counter() - t))
                    assert r.status_code == 201, r.text
                    timing_ms.append(1000 * r.json()["timings_s"]["total"])
                    t = time.perf_counter()  # same-run baseline: the cheapest request there is
                    c.get("/healthz")
                    base_ms.append(1000 * (time.perf_counter() - t))
        finally:
            proc.terminate()
            proc.wait(timeout=30)
    a = np.array(lat_ms)
    return {
        "healthz_p50_ms": float(np.percentile(base_ms, 50)),
        "compute_p50_ms": float(np.percentile(timing_ms, 50)),
        "first_s": first_s,
        "p50_ms": float(np.percentile(a, 50)),
        "p95_ms": float(np.percentile(a, 95)),
        "max_ms": float(a.max()),
        "n": n,
        "trip_mi": trip_m / 1609.344,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--updates", type=int, default=60)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    from simcore.eco_velocity import TUBE_J_PER_KG as TUBE

    load0 = os.getloadavg()[0]
    eco = eco_dp_times(args.repeats)
    res_1 = resolution(1)
    res_40 = resolution(ROUND_TRIPS_40MI, [g for g in RESOLUTION_GRIDS if g[2]])
    prog = progress_latency(args.updates)
    load1 = os.getloadavg()[0]
    start, end = markers("eco")
    lines = [
        start,
        "## Eco velocity and re-planning (`bench/bench_eco.py`)",
        "",
        f"{date.today().isoformat()}, {machine()}; the machine was shared with other work: 1-minute load "
        f"average {load0:.1f} at the start and {load1:.1f} at the end on 2 cores, so these times are upper "
        "bounds (several times a quiet machine's); ratios within one run hold.",
        "",
        "| eco DP (budget = predicted x (1 + slack)) | length | nodes x states | solves | median time | target |",
        "|---|---|---|---|---|---|",
    ]
    for label, r in eco.items():
        if isinstance(r, dict):
            target = "<= 100 ms" if r["km"] < 10 else ("<= 1 s" if r["km"] > 60 else "")
            if "baseline_s" in r:
                note = (
                    f" ({r['cells'] / 1e6:.1f} M cells); whole grid: {r['baseline_solves']} solves, "
                    f"{r['baseline_cells'] / 1e6:.1f} M cells, {1000 * r['baseline_s']:.0f} ms "
                    f"(ratio {r['median_s'] / r['baseline_s']:.2f}), DP CO2 "
                    f"{100 * (r['co2_model_g'] / r['baseline_co2_model_g'] - 1):+.3f} % tube vs whole"
                )
            else:
                note = (
                    f"; grid refined x{r['refined']} (default grid: budget out of reach)"
                    if r["refined"] > 1
                    else "; the default grid meets the predicted time"
                )
            lines.append(
                f"| {label} | {r['km']:.1f} km | {r['nodes']} x {r['states']} | {r['solves']}{note} | "
                f"{1000 * r['median_s']:.0f} ms | {target} |"
            )
    lines += [
        "",
        f"One-off per process and vehicle: the candidate hulls of the cost surface, "
        f"{eco['hull_build_s']:.2f} s (cached; a new equivalence factor then costs ~1 ms).",
        "",
        "Resolution: CO2 on the eco profile, 5 % slack, against the default grid (10 m, 1.25 J/kg, "
        f"in a tube of +-{TUBE:g} J/kg around the 20 m / 2.5 J/kg profile). A-ECMS on a profile is "
        "the number a plan reports, but its run (integral SOC feedback, starts) jumps by a few "
        "tenths of a per cent between nearly equal profiles; the DP power split on the same "
        "profile is the smooth measure of the profile itself.",
        "",
    ]
    lines += resolution_lines(
        f"315 North x {ROUND_TRIPS_40MI} round trips ({res_40[0]['trip_s'] / 60:.0f} min):", res_40
    )
    lines += [""]
    lines += resolution_lines("315 North, one round trip:", res_1)
    lines += [
        "",
        f"Progress updates, live loopback server, plan of {prog['trip_mi']:.1f} mi with eco velocity: "
        f"p50 **{prog['p50_ms']:.0f} ms**, p95 {prog['p95_ms']:.0f} ms, max {prog['max_ms']:.0f} ms over "
        f"{prog['n']} updates (on the plan's schedule, every fourth a minute late; target p50 <= 50 ms), of which the re-plan itself (snap, factor, "
        f"reference, eco DP ahead) p50 {prog['compute_p50_ms']:.0f} ms; same-run baseline `GET /healthz` "
        f"p50 {prog['healthz_p50_ms']:.1f} ms (ratio {prog['p50_ms'] / prog['healthz_p50_ms']:.0f}x). "
        f"The first update of a plan in a process builds its context: {prog['first_s']:.2f} s "
        "(the kernels and cost surfaces are warm from start-up; /readyz waits for them).",
        end,
    ]
    section = "\n".join(lines)
    print(section)
    if not args.no_write:
        write_section("eco", section)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
