"""Batch planning for fleets (issue #29 item 3): many trips planned as one job.

A *task* is one trip of a :class:`app.schemas_batch.BatchRequest` as plain data (its index,
points, vehicle, initial SOC, strategies); a *row* is its answer: per strategy the CO2, fuel,
grid energy and end SOC (``status: ok``), or a problem with a type (``status: error``). A trip
that cannot be planned never fails the batch: its error becomes its row.

Each trip runs the planner's own stages (:func:`app.services.trip.plan_trip`: route -> road
profile -> predicted velocity, then :func:`app.services.trip.trip_problem` and each strategy)
-- what :func:`app.services.planner.plan` computes for a single plan, without what only a
stored plan needs (traces, the free-end DP beside a terminal-constrained DP, the JSON body).

Trips are cut into chunks and run by :func:`run_trips` on the job machinery's executor
(:mod:`app.services.executors`: the worker processes, or the Dask cluster with
``PHEV_EXECUTOR=dask``). :func:`execute` keeps at most one chunk per worker in flight, so a
single plan posted during a batch waits for one chunk, not for the batch. The server side
(:func:`start_batch`) writes each chunk's rows and the progress into the store
(:mod:`app.store.batches`); the CLI (``phev-planner batch``) and the benchmark run the same
:func:`execute` on a local pool (:func:`run_local`) with a progress bar.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from app.schemas_batch import BatchRequest

log = logging.getLogger("phev_planner.batch")

#: Per strategy, the headline fields of a row (units in the names; the edge's g, gal, kWh).
RESULT_FIELDS = (
    "co2_g",
    "co2_g_per_mi",
    "fuel_g",
    "fuel_gal",
    "grid_energy_kwh",
    "battery_energy_kwh",
    "soc_final",
    "engine_starts",
    "compute_time_s",
)
#: Columns of the CSV and Parquet downloads: one line per trip and strategy (an error row:
#: one line, no strategy).
TABLE_COLUMNS = (
    "index",
    "trip_id",
    "status",
    "problem_type",
    "problem_detail",
    "region",
    "vehicle",
    "soc_init",
    "distance_m",
    "duration_s",
    "strategy",
    *RESULT_FIELDS,
)
_TEXT_COLUMNS = {"trip_id", "status", "problem_type", "problem_detail", "region", "vehicle"}
_INT_COLUMNS = {"index", "engine_starts"}
LEASE_RENEW_S = 5.0


# ---- tasks and rows ------------------------------------------------------------------------
def trip_tasks(req: BatchRequest, limits: Any = None) -> list[dict[str, Any]]:
    """The request's trips as plain tasks (picklable for a worker or a Dask task).

    ``limits``: the settings whose ``max_profile_points`` and ``dp_max_cells`` bound each trip
    as they bound a single plan (default :class:`app.settings.Settings`' defaults); a trip over
    them is an error row (``profile-too-long``, ``dp-grid-too-large``)."""
    if limits is None:
        from app.settings import Settings

        fields = Settings.model_fields
        bounds = {k: fields[k].default for k in ("max_profile_points", "dp_max_cells")}
    else:
        bounds = {k: getattr(limits, k) for k in ("max_profile_points", "dp_max_cells")}
    strategies = [str(s) for s in req.strategies]
    out = []
    for i, t in enumerate(req.trips):
        out.append(
            {
                "index": i,
                "trip_id": t.trip_id,
                "origin": t.origin.pair(),
                "destination": t.destination.pair(),
                "via": [v.pair() for v in t.via],
                "vehicle": t.vehicle,
                "soc_init": t.soc_init,
                "strategies": [str(s) for s in t.strategies] if t.strategies else strategies,
                "region": req.region,
                "use_grade": req.use_grade,
                "limits": bounds,
            }
        )
    return out


def problem(type_: str, title: str, detail: str, status: int = 422) -> dict[str, Any]:
    """A problem as stored in a row (RFC 9457 fields)."""
    return {
        "type": f"urn:phev-planner:problem:{type_}",
        "title": title,
        "status": status,
        "detail": detail,
    }


def error_row(task: dict[str, Any], prob: dict[str, Any]) -> dict[str, Any]:
    return {
        "index": task["index"],
        "trip_id": task.get("trip_id"),
        "status": "error",
        "region": task.get("region"),
        "vehicle": task.get("vehicle"),
        "soc_init": task.get("soc_init"),
        "distance_m": None,
        "duration_s": None,
        "results": {},
        "problem": prob,
    }


def _region_of(task: dict[str, Any]) -> str | dict[str, Any]:
    """The region holding all the trip's points, or the problem saying which point is off."""
    from gis.regions import list_regions, regions_containing

    if task.get("region"):
        return str(task["region"])
    labelled = [("origin", task["origin"])]
    labelled += [(f"via point {k + 1}", p) for k, p in enumerate(task.get("via") or [])]
    labelled.append(("destination", task["destination"]))
    names = regions_containing([p for _, p in labelled])
    if names:
        return names[0]
    known = ", ".join(list_regions())
    for label, p in labelled:
        if not regions_containing([p]):
            return problem(
                "outside-region",
                "Point outside every region",
                f"the {label} ({p[0]:.5f}, {p[1]:.5f}) is on no region's map ({known}); "
                "move it onto a region or add the region (phev-planner regions add)",
            )
    return problem(
        "outside-region",
        "Points in different regions",
        f"the trip's points lie in different regions ({known}); plan each region's part as "
        "its own trip",
    )


def _strategy_row(summary: dict[str, Any]) -> dict[str, Any]:
    from app.services.planner import _clean

    return _clean({k: summary.get(k) for k in RESULT_FIELDS})


def run_trip(task: dict[str, Any]) -> dict[str, Any]:
    """One trip's row; never raises (a user's error is the row's problem, a bug is logged
    and the row is an ``internal-error``)."""
    from app.problems import internal_problem, problem_for
    from app.schemas import PlanOptions
    from app.services.preflight import check_dp, check_steps
    from app.services.trip import plan_trip, trip_points, trip_problem
    from app.services.user_vehicles import lookup_vehicle
    from gis.regions import load_region
    from simcore.errors import InvalidOptionError, UnknownVehicleError
    from simcore.problem import soc_window
    from simcore.strategies import get_strategy

    t0, c0 = time.perf_counter(), time.process_time()
    try:
        where = _region_of(task)
        if isinstance(where, dict):
            return error_row(task, where)
        task = {**task, "region": where}
        try:
            vehicle = lookup_vehicle(task["vehicle"])
        except UnknownVehicleError as exc:
            return error_row(task, problem("unknown-vehicle", "Unknown vehicle", str(exc), 404))
        try:
            soc_init, _, _ = soc_window(vehicle, soc_init=task.get("soc_init"))
        except InvalidOptionError as exc:
            return error_row(
                task, problem("soc-out-of-range", "Initial SOC out of range", str(exc))
            )
        opts = PlanOptions(
            region=where,
            vehicle=task["vehicle"],
            soc_init=task.get("soc_init"),
            strategies=task["strategies"],
            via=task.get("via") or [],
            use_grade=task.get("use_grade", True),
        )
        region = load_region(where)
        points = trip_points(task["origin"], task["destination"], opts)
        trip = plan_trip(region, vehicle, points, opts)
        limits = task.get("limits")
        if limits:  # the single plan's limits (app.services.preflight)
            n = int(trip.cycle.time_s.shape[0])
            check_steps(n, int(limits["max_profile_points"]), "the predicted velocity of this trip")
            check_dp(opts.strategies, None, n, SimpleNamespace(**limits))  # type: ignore[arg-type]
        prob = trip_problem(trip.cycle, vehicle, opts)
        t1 = time.perf_counter()
        results = {}
        for name in opts.strategies:
            res = get_strategy(name, **opts.strategy_kwargs(name)).solve(prob)
            results[str(name)] = _strategy_row(res.summary())
        t2 = time.perf_counter()
        return {
            "index": task["index"],
            "trip_id": task.get("trip_id"),
            "status": "ok",
            "region": where,
            "vehicle": task["vehicle"],
            "soc_init": float(soc_init),
            "distance_m": float(prob.trip_distance_m),
            "duration_s": float(trip.cycle.duration_s),
            "results": results,
            "problem": None,
            "timings_s": {  # wall [s] of the trip's stages in the worker, and its CPU time
                "route_profile_velocity": t1 - t0,
                "strategies": t2 - t1,
                "cpu": time.process_time() - c0,
            },
        }
    except Exception as exc:  # noqa: BLE001 -- every trip's failure is its row
        p = problem_for(exc)
        if p is None:
            log.error("batch trip %s failed:\n%s", task.get("index"), traceback.format_exc())
            p = internal_problem()
        return error_row(task, p.to_dict())


def run_trips(tasks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Worker: a chunk of trips, one row each, in order; never raises."""
    return [run_trip(t) for t in tasks]


def chunks_of(tasks: list[dict[str, Any]], workers: int) -> list[list[dict[str, Any]]]:
    """Chunks of 1-8 trips, about 8 per worker: a chunk is seconds of work (not one task per
    trip's milliseconds of overhead), and progress moves often."""
    size = max(1, min(8, math.ceil(len(tasks) / max(1, 8 * workers))))
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


# ---- running -------------------------------------------------------------------------------
def execute(
    submit: Callable[..., Future],
    tasks: list[dict[str, Any]],
    workers: int,
    on_rows: Callable[[list[dict[str, Any]], int], bool | None],
    *,
    tick: Callable[[], bool | None] | None = None,
    tick_s: float = LEASE_RENEW_S,
) -> int:
    """Run ``tasks`` in chunks through ``submit(run_trips, chunk)``, at most ``workers`` chunks
    in flight. ``on_rows(rows, done)`` takes each finished chunk's rows (a chunk whose worker
    died: error rows ``worker-crashed``); ``tick()`` runs at least every ``tick_s`` (a lease
    renewal). Either returning False stops the run (no more chunks are submitted). Returns the
    number of trips done."""
    pending = list(reversed(chunks_of(tasks, workers)))
    inflight: dict[Future, list[dict[str, Any]]] = {}
    done = 0
    while pending or inflight:
        while pending and len(inflight) < max(1, workers):
            chunk = pending.pop()
            inflight[submit(run_trips, chunk)] = chunk
        finished, _ = wait(list(inflight), timeout=tick_s, return_when=FIRST_COMPLETED)
        for fut in finished:
            chunk = inflight.pop(fut)
            try:
                rows = fut.result()
            except BaseException as exc:  # noqa: BLE001 -- the worker died (or the pool stopped and
                # cancelled the chunk): its trips are error rows
                detail = (
                    f"the worker process planning this trip stopped ({exc}); plan it again, "
                    "alone or in a smaller batch"
                )
                prob = problem("worker-crashed", "Worker crashed", detail, 503)
                rows = [error_row(t, prob) for t in chunk]
            done += len(rows)
            if on_rows(rows, done) is False:
                return done
        if tick is not None and tick() is False:
            return done
    return done


def run_local(
    tasks: list[dict[str, Any]],
    workers: int,
    progress: Callable[[int, int], None] | None = None,
    scheduler: str | None = None,
) -> list[dict[str, Any]]:
    """The trips' rows, in order, computed here: in this process (``workers=0``), on
    ``workers`` warm-less worker processes of the job machinery (:class:`ProcessSlots`), or on
    the Dask cluster at ``scheduler`` (the job machinery's :class:`DaskCluster`, its threads
    as the workers). ``progress(n, failed)``: n more trips finished, ``failed`` of them error
    rows."""
    rows: list[dict[str, Any]] = []

    def take(new: list[dict[str, Any]], _done: int) -> None:
        rows.extend(new)
        if progress is not None:
            progress(len(new), sum(r["status"] != "ok" for r in new))

    if workers <= 0 and scheduler is None:
        for t in tasks:
            take([run_trip(t)], len(rows) + 1)
    else:
        import functools

        from app.paths import catalogue_paths
        from app.services.executors import make_executor
        from app.services.jobs import init_worker

        store_file, regions_folder = catalogue_paths()
        init = functools.partial(init_worker, catalogue=(str(store_file), str(regions_folder)))
        kind = "process" if scheduler is None else "dask"
        ex = make_executor(kind, max(1, workers), warm=False, dask_scheduler=scheduler, init=init)
        try:
            ex.start()
            execute(ex.submit, tasks, ex.workers, take)
        finally:
            ex.shutdown()
    rows.sort(key=lambda r: r["index"])
    return rows


def start_batch(
    svc: Any,
    batch_id: str,
    tasks: list[dict[str, Any]],
    slot: Any,
    *,
    total: int | None = None,
    done: int = 0,
) -> threading.Thread:
    """Run a stored batch on the server's executor in a background thread: rows and progress
    into the store, the lease renewed while it runs, the admission ``slot`` released at the end.
    ``total``/``done``: the batch's trips and those with a row already (default: ``tasks``, 0).
    A server stopping leaves the batch to the lease rule (failed as interrupted)."""
    from app.store import batches as store_batches

    runner, store, s = svc.runner, svc.store, svc.settings
    total = len(tasks) + done if total is None else total
    before = done

    def take(rows: list[dict[str, Any]], n: int) -> bool:
        if runner.stopping:
            return False
        return store_batches.add_rows(store, batch_id, rows, before + n, total, s.job_lease_s)

    def tick() -> bool:
        if runner.stopping:
            return False
        return store_batches.renew_batch(store, batch_id, s.job_lease_s)

    def main() -> None:
        t0 = time.perf_counter()
        try:
            n = execute(runner.submit, tasks, runner.workers, take, tick=tick, tick_s=LEASE_RENEW_S)
            if runner.stopping:  # the lease ends now: the lease rule fails it as interrupted
                store_batches.release_batch(store, batch_id)
            elif before + n == total:
                store_batches.finish_batch(store, batch_id, total)
                svc.metrics.jobs.labels("succeeded").inc()
                log.info("batch %s: %d trips in %.1f s", batch_id, total, time.perf_counter() - t0)
        except Exception:  # noqa: BLE001 -- a bug or the store failing: the batch fails, logged
            log.error("batch %s failed:\n%s", batch_id, traceback.format_exc())
            from app.problems import internal_problem

            try:
                store_batches.fail_batch(store, batch_id, internal_problem().to_dict())
            except Exception:  # noqa: BLE001 -- the lease then expires: interrupted
                log.error("could not record the failure of batch %s", batch_id)
            svc.metrics.jobs.labels("failed").inc()
        finally:
            slot.release()

    th = threading.Thread(target=main, name=f"phev-batch-{batch_id[:8]}", daemon=True)
    th.start()
    return th


# ---- tables --------------------------------------------------------------------------------
def table_records(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows as flat records (:data:`TABLE_COLUMNS`): one per trip and strategy, one per error."""
    out = []
    for r in rows:
        base = {
            "index": r["index"],
            "trip_id": r.get("trip_id"),
            "status": r["status"],
            "problem_type": (r.get("problem") or {}).get("type", "").rsplit(":", 1)[-1] or None,
            "problem_detail": (r.get("problem") or {}).get("detail"),
            "region": r.get("region"),
            "vehicle": r.get("vehicle"),
            "soc_init": r.get("soc_init"),
            "distance_m": r.get("distance_m"),
            "duration_s": r.get("duration_s"),
        }
        empty = dict.fromkeys(RESULT_FIELDS)
        if not r.get("results"):
            out.append(base | {"strategy": None} | empty)
        for name, res in (r.get("results") or {}).items():
            out.append(base | {"strategy": name} | empty | {k: res.get(k) for k in RESULT_FIELDS})
    return out


def to_csv(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as CSV (:data:`TABLE_COLUMNS`; an empty cell is a missing value; floats in
    ``repr`` form, so they read back exactly)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=TABLE_COLUMNS, lineterminator="\n")
    w.writeheader()
    for rec in table_records(rows):
        w.writerow(
            {
                k: "" if v is None else (repr(v) if isinstance(v, float) else v)
                for k, v in rec.items()
            }
        )
    return buf.getvalue()


def to_parquet(rows: Sequence[dict[str, Any]]) -> bytes:
    """The rows as Parquet (:data:`TABLE_COLUMNS`, typed: text, int64 and float64 columns)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    recs = table_records(rows)
    fields = [
        pa.field(
            c,
            pa.string()
            if c in _TEXT_COLUMNS or c == "strategy"
            else pa.int64()
            if c in _INT_COLUMNS
            else pa.float64(),
        )
        for c in TABLE_COLUMNS
    ]
    schema = pa.schema(fields)
    table = pa.table({c: [rec[c] for rec in recs] for c in TABLE_COLUMNS}, schema=schema)
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()
