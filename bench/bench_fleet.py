"""A fleet on the planning service (issue #29 item 2): N simulated vehicles re-planning at once.

Run:  python bench/bench_fleet.py [--vehicles 1000] [--duration-s 60] [--every-s 5]
                                  [--compression 10] [--replicas 1] [--url URL] [--no-write]

Starts ``phev-planner serve`` (``--replicas`` of them on one SQLite store, or ``PHEV_DATABASE_URL``
from the environment for PostgreSQL) on free loopback ports with a throw-away store, unless
``--url`` names a running service. Then:

1. **plans**: one ``POST /v1/plans`` per trip of :data:`TRIPS` (a mix of the bundled trips:
   315 North with its vias out and back 4 times, Kinnear Rd -> North Broadway one way and twice
   out and back, a Portland trip), and copies of those plans under new ids in the store (each
   vehicle its own stored plan; planning 1,000 trips is #29 item 3's benchmark, not this one);
2. **vehicles**: each drives its plan on its own clock, time compressed (``--compression``
   trip seconds per wall second, less on trips too short for the run), starting at a random
   point of its trip, late or early by a random few seconds, its SOC a straight line to the
   floor with noise; every ``--every-s`` wall seconds (at its own phase) it reports where it is:
   half the fleet by ``distance_m``, half by lat/lon on its trip's own polyline;
3. **measured**: offered and served reports/s, latency p50/p95/p99 (from send to answer),
   errors (any status other than 201, or a transport error or a 30 s timeout), answer bytes,
   the store's growth per revision and per hour, the server processes' CPU (cores used), and a
   baseline in the same run: ``GET /v1/plans/{id}`` one at a time before the fleet starts.

Writes its section between ``<!-- bench_fleet start -->`` and ``<!-- bench_fleet end -->`` in
docs/benchmarks.md. :func:`run_fleet` is what tests/app/test_fleet.py runs (small and short).
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import io
import json
import math
import os
import random
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import psutil

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, markers, write_section  # noqa: E402

START, END = markers("bench_fleet")
KINNEAR = {"lat_deg": 39.9981, "lon_deg": -83.0400}
BROADWAY = {"lat_deg": 40.0309, "lon_deg": -83.0291}
#: The mix of bundled trips (share of the fleet, request).
TRIPS: list[tuple[float, dict[str, Any]]] = [
    (
        0.4,
        {
            "region": "columbus",
            "origin": KINNEAR,
            "destination": BROADWAY,
            "via": [
                {"lat_deg": 40.0114, "lon_deg": -83.0364},
                {"lat_deg": 40.0186, "lon_deg": -83.0347},
            ],
            "round_trips": 4,
            "eco_velocity": {"time_slack": 0.05},
        },
    ),
    (
        0.2,
        {
            "region": "columbus",
            "origin": KINNEAR,
            "destination": BROADWAY,
            "eco_velocity": {"time_slack": 0.0},
        },
    ),
    (
        0.2,
        {
            "region": "columbus",
            "origin": KINNEAR,
            "destination": BROADWAY,
            "round_trips": 2,
            "eco_velocity": {"time_slack": 0.05},
        },
    ),
    (
        0.2,
        {
            "region": "portland",
            "origin": {"lat_deg": 45.5152, "lon_deg": -122.6500},
            "destination": {"lat_deg": 45.5122, "lon_deg": -122.6587},
            "eco_velocity": {"time_slack": 0.05},
        },
    ),
]
FLOOR = 0.25


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(port: int, store: Path, extra_env: dict[str, str] | None = None):
    env = {
        **os.environ,
        "PHEV_STORE_PATH": str(store),
        "PHEV_WORKERS": os.environ.get("PHEV_WORKERS", "1"),
        "PHEV_MAX_PENDING": "4000",
        "PHEV_LIMIT_CONCURRENCY": "4000",
        "PHEV_RATE_LIMIT_PER_MIN": "1000000",
        **(extra_env or {}),
    }
    log = open(store.parent / f"server-{port}.log", "ab")  # noqa: SIM115 -- the child's
    return subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(port)]
        + ["--log-level", "warning"],
        cwd=ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )


def wait_ready(url: str, timeout_s: float = 1800.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/readyz", timeout=5).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.5)
    raise RuntimeError(f"{url} not ready within {timeout_s:.0f} s")


@dataclass
class Trip:
    """One planned trip: its plan id, and what a vehicle needs to drive it."""

    request: dict[str, Any]
    plan_id: str
    time_s: np.ndarray  # the plan's eco schedule (1 Hz)
    cycle_m: np.ndarray  # distance along its cycle at those times
    road_m: float  # trip length along the road [m] (what distance_m counts)
    lon_deg: np.ndarray  # the trip's polyline (out and back for round trips)
    lat_deg: np.ndarray
    poly_m: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])

    def where(self, t_s: float) -> tuple[float, float, float]:
        """(distance_m along the road, lat, lon) at trip time ``t_s`` on the schedule."""
        d_cycle = float(np.interp(t_s, self.time_s, self.cycle_m))
        d_road = d_cycle * self.road_m / max(float(self.cycle_m[-1]), 1e-9)
        a = d_road * float(self.poly_m[-1]) / self.road_m
        return (
            d_road,
            float(np.interp(a, self.poly_m, self.lat_deg)),
            float(np.interp(a, self.poly_m, self.lon_deg)),
        )


def _polyline(coords: list[list[float]], round_trips: int | None):
    from gis.geodesy import polyline_cumulative_m

    lon = np.array([c[0] for c in coords], dtype=float)
    lat = np.array([c[1] for c in coords], dtype=float)
    if round_trips:
        lon = np.concatenate((lon, lon[-2::-1]))
        lat = np.concatenate((lat, lat[-2::-1]))
        lon = np.concatenate([lon] + [lon[1:]] * (round_trips - 1))
        lat = np.concatenate([lat] + [lat[1:]] * (round_trips - 1))
    return lon, lat, polyline_cumulative_m(lon, lat)


def plan_trips(url: str, trips=TRIPS, timeout_s: float = 900.0) -> list[Trip]:
    """Plan each trip through the API (``ev_cs``; the eco velocity comes with every plan) and
    read back its route and eco schedule."""
    out = []
    with httpx.Client(base_url=url, timeout=timeout_s) as c:
        for _, req in trips:
            r = c.post("/v1/plans", json={**req, "strategies": ["ev_cs"]})
            if r.status_code == 202:  # became a job
                job = r.json()["links"]["self"]
                while (j := c.get(job).json())["status"] not in ("succeeded", "failed"):
                    time.sleep(1.0)
                if j["status"] != "succeeded":
                    raise RuntimeError(f"planning {req} failed: {j}")
                pid = j["id"]
            elif r.status_code == 201:
                pid = r.json()["id"]
            else:
                raise RuntimeError(f"planning {req}: {r.status_code} {r.text[:300]}")
            plan = c.get(f"/v1/plans/{pid}").json()
            eco = c.get(f"/v1/plans/{pid}/trace.csv", params={"strategy": "eco"}).text
            rows = list(csv.DictReader(io.StringIO(eco)))
            t = np.array([float(x["time_s"]) for x in rows])
            d = np.array([float(x["distance_m"]) for x in rows])
            coords = plan["route"]["geojson"]["geometry"]["coordinates"]
            lon, lat, poly = _polyline(coords, req.get("round_trips"))
            # the trip's road length: what a first report says (position + rest)
            r0 = c.post(
                f"/v1/plans/{pid}/progress", json={"distance_m": 0.0, "soc": 0.9, "time_s": 0.0}
            ).json()
            road = float(r0["position"]["distance_m"] + r0["rest"]["distance_m"])
            out.append(Trip(req, pid, t, d, road, lon, lat, poly))
    return out


def copy_plans(
    store_target: str, trips: list[Trip], n: int, shares: list[float], seed: int = 1
) -> list[tuple[str, int]]:
    """``n`` stored plans (id, trip index) copied from the planned ones, drawn by ``shares``."""
    from app.store import Store, new_id

    rng = random.Random(seed)
    store = Store(store_target)
    docs = {}
    for i, t in enumerate(trips):
        got = store.get_plan(t.plan_id)
        assert got is not None
        docs[i] = got[1]
    out = []
    for _ in range(n):
        i = rng.choices(range(len(trips)), weights=shares)[0]
        pid = new_id()
        store.save_plan(pid, {**trips[i].request, "strategies": ["ev_cs"]}, docs[i])
        out.append((pid, i))
    store.close()
    return out


@dataclass
class Result:
    sent: int = 0
    ok: int = 0
    errors: dict[str, int] = field(default_factory=dict)
    latency_s: list[float] = field(default_factory=list)
    bytes_: list[int] = field(default_factory=list)
    arrived: int = 0
    first_errors: list[str] = field(default_factory=list)


async def _vehicle(
    client: httpx.AsyncClient,
    pid: str,
    trip: Trip,
    rng: random.Random,
    t_start: float,
    duration_s: float,
    every_s: float,
    compression: float,
    by_distance: bool,
    res: Result,
) -> None:
    start_trip_s = rng.uniform(0.0, 0.3) * trip.duration_s
    # on a trip too short for the run at this compression: slower, so that it does not arrive
    c = min(compression, max(0.7 * trip.duration_s - start_trip_s, 1.0) / duration_s)
    late_s = rng.uniform(-5.0, 20.0)
    soc0 = rng.uniform(0.8, 0.95)
    phase = rng.uniform(0.0, every_s)
    k = 0
    while True:
        wall = t_start + phase + k * every_s
        if wall - t_start >= duration_s or time.perf_counter() - t_start >= duration_s:
            return  # the run is over (a vehicle held up by slow answers sends fewer reports)
        await asyncio.sleep(max(0.0, wall - time.perf_counter()))
        t_trip = start_trip_s + c * (wall - t_start)
        d, lat, lon = trip.where(max(t_trip - late_s, 0.0))
        frac = d / trip.road_m
        soc = soc0 - (soc0 - FLOOR - 0.01) * frac + rng.uniform(-0.01, 0.01)
        body: dict[str, Any] = {"soc": round(min(max(soc, FLOOR + 0.005), 0.95), 4)}
        body["time_s"] = round(t_trip, 1)
        if by_distance:
            body["distance_m"] = round(d, 1)
        else:
            body["lat_deg"], body["lon_deg"] = lat, lon
        res.sent += 1
        t0 = time.perf_counter()
        try:
            r = await client.post(f"/v1/plans/{pid}/progress", json=body)
            dt = time.perf_counter() - t0
            if r.status_code == 201:
                res.ok += 1
                res.latency_s.append(dt)
                res.bytes_.append(len(r.content))
                if r.json().get("status") == "arrived":
                    res.arrived += 1
            else:
                key = str(r.status_code)
                res.errors[key] = res.errors.get(key, 0) + 1
                if len(res.first_errors) < 5:
                    res.first_errors.append(f"{r.status_code} {r.text[:300]} for {body}")
        except httpx.HTTPError as exc:
            key = type(exc).__name__
            res.errors[key] = res.errors.get(key, 0) + 1
            if len(res.first_errors) < 5:
                res.first_errors.append(f"{key}: {exc}")
        k += 1


async def _drive(
    urls: list[str],
    vehicles: list[tuple[str, int]],
    trips: list[Trip],
    duration_s: float,
    every_s: float,
    compression: float,
    seed: int,
    timeout_s: float = 30.0,
) -> tuple[Result, float]:
    res = Result()
    limits = httpx.Limits(max_connections=400, max_keepalive_connections=400)
    clients = [httpx.AsyncClient(base_url=u, timeout=timeout_s, limits=limits) for u in urls]
    rng = random.Random(seed)
    t_start = time.perf_counter() + 1.0

    async def monitor() -> None:
        while True:
            await asyncio.sleep(10.0)
            print(
                f"[fleet {time.perf_counter() - t_start:5.0f} s] sent {res.sent}, served "
                f"{res.ok}, errors {sum(res.errors.values())}",
                file=sys.stderr,
                flush=True,
            )

    watch = asyncio.create_task(monitor())
    try:
        await asyncio.gather(
            *(
                _vehicle(
                    clients[j % len(clients)],
                    pid,
                    trips[i],
                    random.Random(rng.random()),
                    t_start,
                    duration_s,
                    every_s,
                    compression,
                    j % 2 == 0,
                    res,
                )
                for j, (pid, i) in enumerate(vehicles)
            )
        )
    finally:
        watch.cancel()
        for c in clients:
            await c.aclose()
    return res, time.perf_counter() - t_start


def store_bytes(target: str) -> int:
    """The store's size: the SQLite file (and what is left of its WAL after a checkpoint), or
    PostgreSQL's database size."""
    if "://" in target:
        from sqlalchemy import create_engine, text

        from app.store import database_url

        eng = create_engine(database_url(target))
        with eng.connect() as conn:
            n = int(conn.execute(text("SELECT pg_database_size(current_database())")).scalar_one())
        eng.dispose()
        return n
    import sqlite3

    p = Path(target)
    with sqlite3.connect(p, timeout=60) as con:  # the WAL's page churn folded in first
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    return sum(q.stat().st_size for q in (p, Path(f"{p}-wal")) if q.exists())


def count_revisions(target: str) -> int:
    from sqlalchemy import func, select

    from app.store import Store
    from app.store.tables import revisions

    s = Store(target, migrate=False)
    with s._tx() as db:
        n = int(db.execute(select(func.count()).select_from(revisions)).scalar_one())
    s.close()
    return n


def cpu_s(procs: list[psutil.Process]) -> float:
    total = 0.0
    for p in procs:
        try:
            for q in [p, *p.children(recursive=True)]:
                t = q.cpu_times()
                total += t.user + t.system
        except psutil.Error:
            pass
    return total


def baseline_get_ms(url: str, pid: str, n: int = 30) -> float:
    with httpx.Client(base_url=url, timeout=30) as c:
        c.get(f"/v1/plans/{pid}")
        w = []
        for _ in range(n):
            t = time.perf_counter()
            c.get(f"/v1/plans/{pid}", headers={"Cache-Control": "no-cache"})
            w.append(time.perf_counter() - t)
    return 1000 * float(np.median(w))


def run_fleet(
    urls: list[str],
    store_target: str,
    *,
    vehicles: int,
    duration_s: float,
    every_s: float,
    compression: float,
    server_pids: list[int] | None = None,
    seed: int = 1,
    trips=TRIPS,
    timeout_s: float = 30.0,
) -> dict[str, Any]:
    """Plan, copy, warm each trip's context on every server, drive; returns the numbers."""
    print("[fleet] planning the trips", file=sys.stderr, flush=True)
    planned = plan_trips(urls[0], trips)
    print("[fleet] copying the plans, warming the contexts", file=sys.stderr, flush=True)
    fleet = copy_plans(store_target, planned, vehicles, [x for x, _ in trips], seed)
    with httpx.Client(timeout=600) as c:  # every replica builds each trip's context once
        for u in urls:
            for pid, _ in {i: (p, i) for p, i in fleet}.values():
                c.post(
                    f"{u}/v1/plans/{pid}/progress",
                    json={"distance_m": 0.0, "soc": 0.9, "time_s": 0.0},
                ).raise_for_status()
    base_ms = baseline_get_ms(urls[0], planned[0].plan_id)
    procs = [psutil.Process(p) for p in server_pids or []]
    size0, revs0, cpu0 = store_bytes(store_target), count_revisions(store_target), cpu_s(procs)
    load0 = os.getloadavg()[0]
    print("[fleet] driving", file=sys.stderr, flush=True)
    res, wall = asyncio.run(_drive(urls, fleet, planned, duration_s, every_s, compression, seed))
    print("[fleet] measuring the store", file=sys.stderr, flush=True)
    cpu1, load1 = cpu_s(procs), os.getloadavg()[0]
    size1, revs1 = store_bytes(store_target), count_revisions(store_target)
    lat = np.array(res.latency_s) * 1000 if res.latency_s else np.array([math.nan])
    new_revs = revs1 - revs0
    per_rev = (size1 - size0) / new_revs if new_revs else math.nan
    offered = vehicles / every_s
    return {
        "vehicles": vehicles,
        "duration_s": duration_s,
        "every_s": every_s,
        "compression": compression,
        "replicas": len(urls),
        "trips": len(planned),
        "offered_per_s": offered,
        "sent_per_s": res.sent / wall,
        "served_per_s": res.ok / wall,
        "sent": res.sent,
        "ok": res.ok,
        "errors": res.errors,
        "first_errors": res.first_errors,
        "arrived": res.arrived,
        "p50_ms": float(np.percentile(lat, 50)),
        "p95_ms": float(np.percentile(lat, 95)),
        "p99_ms": float(np.percentile(lat, 99)),
        "answer_bytes_p50": float(np.median(res.bytes_)) if res.bytes_ else math.nan,
        "store_growth_bytes": size1 - size0,
        "new_revisions": new_revs,
        "store_bytes_per_revision": per_rev,
        "store_mb_per_hour_at_offered": per_rev * offered * 3600 / 1e6,
        "server_cores": (cpu1 - cpu0) / wall if procs else math.nan,
        "baseline_get_plan_ms": base_ms,
        "load_before": load0,
        "load_after": load1,
    }


def section(r: dict[str, Any]) -> str:
    now = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    ok = r["p95_ms"] <= 1000 and not r["errors"] and r["served_per_s"] >= 0.95 * r["offered_per_s"]
    err = ", ".join(f"{k}: {v}" for k, v in r["errors"].items()) or "0"
    return "\n".join(
        [
            START,
            "## Fleet: many vehicles re-planning at once (bench/bench_fleet.py, issue #29)",
            "",
            f"Machine: {machine()}; {now}; load average {r['load_before']:.1f} before, "
            f"{r['load_after']:.1f} after (the machine is shared; the numbers move with it).",
            "",
            f"{r['vehicles']} vehicles on {r['trips']} bundled trips (each its own stored plan), "
            f"each reporting every {r['every_s']:g} s of wall time, its clock compressed "
            f"{r['compression']:g}x, {r['duration_s']:g} s, against {r['replicas']} "
            "replica(s) of `phev-planner serve` on one SQLite store (`PHEV_WORKERS=1`).",
            "",
            "| measure | value |",
            "|---|---|",
            f"| offered reports/s | {r['offered_per_s']:.0f} (sent {r['sent_per_s']:.1f}) |",
            f"| served re-plans/s | {r['served_per_s']:.1f} |",
            f"| latency p50 / p95 / p99 | {r['p50_ms']:.0f} / {r['p95_ms']:.0f} / "
            f"{r['p99_ms']:.0f} ms |",
            f"| baseline: GET /v1/plans/{{id}} p50, same run, before the fleet | "
            f"{r['baseline_get_plan_ms']:.1f} ms (update p50 / GET p50 = "
            f"{r['p50_ms'] / r['baseline_get_plan_ms']:.1f}) |",
            f"| errors | {err} of {r['sent']} |",
            f"| answer size p50 | {r['answer_bytes_p50'] / 1000:.1f} KB |",
            f"| store growth | {r['store_growth_bytes'] / 1e6:.2f} MB for {r['new_revisions']} "
            f"revisions: {r['store_bytes_per_revision'] / 1000:.2f} KB per revision |",
            f"| store growth per hour at the offered rate | "
            f"{r['store_mb_per_hour_at_offered']:.0f} MB (before retention) |",
            f"| server CPU | {r['server_cores']:.2f} cores |",
            "",
            f"Target (200 reports/s for 60 s, p95 <= 1 s, 0 errors): "
            f"{'met' if ok else 'not met'} in this run.",
            END,
        ]
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=1000)
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--every-s", type=float, default=5.0)
    ap.add_argument("--compression", type=float, default=10.0)
    ap.add_argument("--replicas", type=int, default=1)
    ap.add_argument("--url", help="a running service (its store: --store)")
    ap.add_argument("--store", help="the running service's store (path or PostgreSQL URL)")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    procs: list[subprocess.Popen] = []
    with tempfile.TemporaryDirectory(prefix="bench-fleet-") as tmp:
        if args.url:
            urls, target = [args.url], args.store
            assert target, "--url needs --store"
        else:
            target = os.environ.get("PHEV_DATABASE_URL") or str(Path(tmp) / "plans.sqlite")
            ports = [free_port() for _ in range(args.replicas)]
            for p in ports:
                procs.append(start_server(p, Path(tmp) / "plans.sqlite"))
                time.sleep(2.0)  # let the first migrate
            urls = [f"http://127.0.0.1:{p}" for p in ports]
            for u in urls:
                wait_ready(u)
        try:
            r = run_fleet(
                urls,
                target,
                vehicles=args.vehicles,
                duration_s=args.duration_s,
                every_s=args.every_s,
                compression=args.compression,
                server_pids=[p.pid for p in procs],
            )
        finally:
            for p in procs:
                p.terminate()
            for p in procs:
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()
    print(json.dumps(r, indent=1, default=str))
    text = section(r)
    print(text)
    if not args.no_write:
        write_section("bench_fleet", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
