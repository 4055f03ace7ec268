"""Evaluate a plan on realized drives (issue #24): the trip of ``plan``, N realized drives,
every strategy on each, the hindsight DP, the issue's JSON.

Chain: :func:`app.services.trip.plan_trip` (route, road profile, predicted drive) ->
:func:`simcore.evaluation.make_plan` (the DP plan on the prediction: the references and the
factor the vehicle is handed) -> one task per realization,
:func:`simcore.evaluation.evaluate_realization`, on the executor
(:mod:`app.services.executors`: the process pool, or Dask when ``PHEV_EXECUTOR=dask``; serial
in this process with ``workers=0``) -> :func:`simcore.evaluation.summarize`.

Round trips: each pass of the road (out, back, out, ...) is its own realization; the return
passes are driven back as the plan's predicted round trip is (:func:`simcore.velocity.realize.
join_passes`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from app.errors import UserError

#: The most realizations one evaluation may ask for (each runs seven strategies).
MAX_REALIZATIONS = 1000

__all__ = ["MAX_REALIZATIONS", "EvaluationOptionError", "evaluate_route", "evaluate_trip"]


class EvaluationOptionError(UserError):
    """A user's evaluation argument is out of range (the message says what to change)."""

    problem_type = "invalid-option"
    title = "Invalid option"


def _serial_map(fn: Callable[..., Any], args: list[tuple]) -> list[Any]:
    return [fn(*a) for a in args]


def _executor_map(workers: int, fn: Callable[..., Any], args: list[tuple]) -> tuple[list[Any], str]:
    """Run ``fn(*a)`` for every ``a`` on the configured executor; results in order."""
    from app.services.executors import make_executor
    from app.services.jobs import init_worker
    from app.settings import get_settings

    settings = get_settings()
    kind = "process" if settings.executor == "thread" else settings.executor
    ex = make_executor(
        kind, workers, warm=False, dask_scheduler=settings.dask_scheduler, init=init_worker
    )
    ex.start()
    try:
        futures = [ex.submit(fn, *a) for a in args]
        return [f.result() for f in futures], f"{kind} x{workers}"
    finally:
        ex.shutdown()


def check_counts(realizations: Any, seed: Any, variability_scale: Any, most: int) -> None:
    """Refuse out-of-range counts with a message saying what to change."""
    if isinstance(realizations, bool) or not 1 <= int(realizations) <= most:
        raise EvaluationOptionError(f"realizations must be 1 … {most}, got {realizations!r}")
    if not 0 <= int(seed) <= 2**31 - 1:
        raise EvaluationOptionError(f"seed must be 0 … 2^31-1, got {seed!r}")
    if not 0.0 <= float(variability_scale) <= 3.0:
        raise EvaluationOptionError(
            f"variability_scale must be 0 … 3 (1: the fitted spreads), got {variability_scale!r}"
        )


@dataclass
class Prepared:
    """An evaluation up to its realizations: the plan on the predicted drive, its own run, one
    argument tuple per realization (for :func:`simcore.evaluation.evaluate_realization`) and
    what :func:`assemble` adds to the result. Picklable: a worker prepares it for the API."""

    plan: Any
    plan_run: dict[str, Any]
    args: list[tuple]
    hindsight: bool
    meta: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict)


def prepare(
    origin: Sequence[float],
    destination: Sequence[float],
    opts: Any,
    *,
    realizations: int,
    seed: int,
    variability_scale: float = 1.0,
    vehicle: Any = None,
    hindsight: bool = True,
    most: int = MAX_REALIZATIONS,
    progress: Callable[[str, float], None] | None = None,
    trip: Any = None,
) -> Prepared:
    """Route, predicted drive and the DP plan of the trip (:func:`evaluate_trip`'s first part);
    ``trip``: the preflight's :class:`app.services.trip.Trip` of these options, if there is one."""
    from app.services.trip import plan_trip, problem_kwargs, road_arguments, trip_points
    from app.services.user_vehicles import lookup_vehicle
    from gis.regions import load_region
    from simcore.evaluation import evaluate_cycle, make_plan
    from simcore.velocity.realize import DriveVariability

    check_counts(realizations, seed, variability_scale, most)
    report = progress or (lambda stage, frac: None)
    t_all = time.perf_counter()
    timings: dict[str, float] = {}
    opts.check(vehicle)
    report("route", 0.0)
    region = load_region(opts.region)
    veh = vehicle if vehicle is not None else lookup_vehicle(opts.vehicle)
    if trip is None:
        trip = plan_trip(region, veh, trip_points(origin, destination, opts), opts)
    timings["route_s"] = time.perf_counter() - t_all

    report("plan", 0.1)
    t = time.perf_counter()
    plan = make_plan(trip.cycle, veh, problem_kwargs(opts))
    plan_run = evaluate_cycle(plan, trip.cycle, hindsight=hindsight)
    timings["plan_s"] = time.perf_counter() - t

    variability = DriveVariability().scaled(float(variability_scale))
    road = dict(road_arguments(trip.profile))
    args = [
        (plan, road, int(seed), i, opts.driver, variability, opts.round_trips)
        for i in range(int(realizations))
    ]
    meta = {
        "seed": int(seed),
        "variability_scale": float(variability_scale),
        "variability": {k: getattr(variability, k) for k in variability.__dataclass_fields__},
        "trip": {
            "region": region.name,
            "origin": [float(origin[0]), float(origin[1])],
            "destination": [float(destination[0]), float(destination[1])],
            "via": [list(map(float, p)) for p in getattr(opts, "via", [])],
            "round_trips": opts.round_trips,
            "driver": opts.driver,
            "predicted_distance_m": float(trip.cycle.distance_m[-1]),
            "predicted_duration_s": float(trip.cycle.time_s[-1]),
        },
        "plan": {
            "dp_co2_g_per_mi": plan.dp_co2_g_per_mi,
            "dp_equivalence_factor": plan.dp_equivalence_factor,
            "speed_rmse_mps": plan_run["speed_rmse_mps"],
        },
        "attribution": region.attribution,
    }
    return Prepared(plan, plan_run, args, hindsight, meta, timings)


def realization_task(prepared: Prepared) -> Callable[..., dict[str, Any]]:
    """The function one realization runs (a module-level one: it is pickled to workers)."""
    from simcore.evaluation import evaluate_realization

    return evaluate_realization if prepared.hindsight else _no_hindsight


def assemble(
    prepared: Prepared, runs: list[dict[str, Any]], where: str, total_s: float
) -> dict[str, Any]:
    """The issue's JSON (:func:`simcore.evaluation.summarize`) with the seed, the trip, the
    plan's own numbers, the executor and the timings."""
    from simcore.evaluation import summarize

    out = summarize(runs, prepared.plan_run)
    m = prepared.meta
    for key in ("seed", "variability_scale", "variability", "trip", "plan"):
        out[key] = m[key]
    out["executor"] = where
    out["timings_s"] = {**prepared.timings, "total_s": total_s}
    out["attribution"] = m["attribution"]
    return out


def evaluate_trip(
    origin: Sequence[float],
    destination: Sequence[float],
    opts: Any,
    *,
    realizations: int,
    seed: int,
    variability_scale: float = 1.0,
    workers: int | None = None,
    vehicle: Any = None,
    hindsight: bool = True,
    progress: Callable[[str, float], None] | None = None,
) -> dict[str, Any]:
    """Evaluate the plan of a trip on ``realizations`` realized drives from ``seed``.

    ``opts`` are the plan's options (:class:`app.schemas.PlanOptions`: region, route, driver,
    round trips, SOC window, CO2 settings); ``variability_scale`` scales every spread of
    :class:`simcore.velocity.realize.DriveVariability` (0: each realized drive is the
    predicted one); ``workers`` 0 runs in this process, None uses the machine's cores.
    Returns the issue's JSON shape (:func:`simcore.evaluation.summarize`) with ``seed``, the
    plan's own numbers per strategy, the trip and the timings.
    """
    from app.services.batch.runner import default_workers

    report = progress or (lambda stage, frac: None)
    t_all = time.perf_counter()
    prep = prepare(
        origin,
        destination,
        opts,
        realizations=realizations,
        seed=seed,
        variability_scale=variability_scale,
        vehicle=vehicle,
        hindsight=hindsight,
        progress=report,
    )
    report("realizations", 0.2)
    t = time.perf_counter()
    fn = realization_task(prep)
    n_workers = default_workers() if workers is None else int(workers)
    if n_workers == 0 or len(prep.args) == 1:
        runs = [fn(*a) for a in prep.args]
        where = "serial (this process)"
    else:
        runs, where = _executor_map(n_workers, fn, prep.args)
    prep.timings["realizations_s"] = time.perf_counter() - t
    report("done", 1.0)
    return assemble(prep, runs, where, time.perf_counter() - t_all)


def _no_hindsight(
    plan: Any, road: dict[str, Any], seed: int, index: int, driver: Any, variability: Any, rt: Any
) -> dict[str, Any]:
    """:func:`simcore.evaluation.evaluate_realization` without the hindsight DP (one task)."""
    from simcore.evaluation import evaluate_realization

    return evaluate_realization(plan, road, seed, index, driver, variability, rt, hindsight=False)


def evaluate_route(
    region: str,
    origin: Sequence[float],
    destination: Sequence[float],
    via: Sequence[Sequence[float]],
    round_trips: int | None,
    realizations: int,
    seed: int,
) -> dict[str, Any]:
    """:func:`evaluate_trip` with the default options on a route, as
    :func:`research.robustness.robustness_runs` asks for it (``phev-planner reproduce``)."""
    from app.services.planner import PlanOptions

    opts = PlanOptions(
        region=region,
        via=[tuple(map(float, p)) for p in via],
        round_trips=round_trips,
        strategies=["ev_cs"],
    )
    return evaluate_trip(origin, destination, opts, realizations=realizations, seed=seed)


# ---- the API's background job (POST /v1/evaluations) ---------------------------------------

#: Progress of a job: the route and the plan up to this fraction, the realizations after it.
PLAN_SHARE = 0.1


def prepare_job(
    origin: Sequence[float],
    destination: Sequence[float],
    options: dict[str, Any],
    counts: dict[str, Any],
    trip: Any = None,
) -> dict[str, Any]:
    """Worker: :func:`prepare` for an API job; never raises (``{"ok": False, "problem"}``)."""
    from app.services.jobs import _problem_dict
    from app.services.planner import PlanOptions

    try:
        opts = PlanOptions.model_validate(options)
        prep = prepare(origin, destination, opts, trip=trip, **counts)
        return {"ok": True, "prepared": prep}
    except BaseException as exc:  # noqa: BLE001 -- reported, never raised across the pool
        return {"ok": False, "problem": _problem_dict(exc)}


def run_job(
    runner: Any,
    store: Any,
    job_id: str,
    request: dict[str, Any],
    options: dict[str, Any],
    counts: dict[str, Any],
    attempt: int,
    trip: Any = None,
    done: Callable[[], None] | None = None,
) -> None:
    """The coordinator of one evaluation job (a thread of the server): the route and the plan
    as one task on the runner's executor (worker processes, or Dask), then the realizations
    as one task each, at most as many at once as the executor has workers (a plan posted
    meanwhile waits for one realization, not for all of them); progress after each, the
    result (or the problem) in the store. ``done`` runs at the end (the admission slot)."""
    import traceback

    from app.services.executors import WorkerCrashed
    from app.services.jobs import WORKER_CRASHED, _problem_dict
    from app.store.evaluations import finish_evaluation_job

    t_all = time.perf_counter()
    runner.track(job_id, attempt)
    try:
        store.job_progress(job_id, "route", 0.0, attempt, worker=runner.instance)
        origin = (request["origin"]["lat_deg"], request["origin"]["lon_deg"])
        dest = (request["destination"]["lat_deg"], request["destination"]["lon_deg"])
        res = runner.submit(prepare_job, origin, dest, options, counts, trip).result()
        if not res["ok"]:
            store.fail_job(job_id, res["problem"], attempt)
            return
        prep: Prepared = res["prepared"]
        fn = realization_task(prep)
        n = len(prep.args)
        store.job_progress(job_id, f"realizations 0/{n}", PLAN_SHARE, attempt)
        t = time.perf_counter()
        runs: list[Any] = [None] * n
        window = max(1, int(runner.workers))
        inflight: dict[int, Any] = {}
        nxt = finished = 0
        while finished < n:
            while nxt < n and len(inflight) < window:
                inflight[nxt] = runner.submit(fn, *prep.args[nxt])
                nxt += 1
            first = min(inflight)  # in order: the window moves with the oldest
            runs[first] = inflight.pop(first).result()
            finished += 1
            frac = PLAN_SHARE + (1.0 - PLAN_SHARE) * finished / n
            if not store.job_progress(job_id, f"realizations {finished}/{n}", frac, attempt):
                return  # failed or retried elsewhere meanwhile: stop here
        prep.timings["realizations_s"] = time.perf_counter() - t
        where = f"{runner.kind} x{runner.workers} (server)"
        out = assemble(prep, runs, where, time.perf_counter() - t_all)
        finish_evaluation_job(store, job_id, request, out, attempt)
    except BaseException as exc:  # noqa: BLE001 -- the job fails with the problem; logged if a bug
        from concurrent.futures.process import BrokenProcessPool

        if runner.stopping:
            return  # released at shutdown: the next start (or another replica) decides
        if isinstance(exc, (WorkerCrashed, BrokenProcessPool)):
            problem = WORKER_CRASHED
        else:
            problem = _problem_dict(exc)
        try:
            store.fail_job(job_id, problem, attempt)
        except Exception:  # noqa: BLE001
            import logging

            logging.getLogger("phev_planner.jobs").error(
                "could not record the failure of evaluation %s:\n%s",
                job_id,
                traceback.format_exc(),
            )
    finally:
        runner.untrack(job_id)
        if done is not None:
            done()


def start_job(runner: Any, store: Any, *args: Any, **kw: Any) -> Any:
    """:func:`run_job` on a thread of its own (daemon: a stopping server releases the job)."""
    import threading

    th = threading.Thread(
        target=run_job, args=(runner, store, *args), kwargs=kw, name="phev-evaluation", daemon=True
    )
    th.start()
    return th


def job_arguments(request: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The plan options and the counts of a stored evaluation request (a claimed job)."""
    from app.schemas_evaluation import MAX_API_REALIZATIONS, EvaluationRequest

    body = EvaluationRequest.model_validate(request)
    return body.plan_request().options_dict(), counts_of(body, MAX_API_REALIZATIONS)


def counts_of(body: Any, most: int) -> dict[str, Any]:
    """The keywords of :func:`prepare` an evaluation request gives, beside the trip."""
    return {
        "realizations": body.realizations,
        "seed": body.seed,
        "variability_scale": body.variability_scale,
        "hindsight": body.hindsight,
        "most": most,
    }


def claim_jobs(runner: Any) -> int:
    """Take one queued evaluation job (any replica's: a server that stopped with it running
    returned it to the queue) when a worker and an admission slot are free; the runner's
    heartbeat calls it after claiming plans. Returns the jobs started (0 or 1)."""
    from app.services.jobs import _problem_dict

    if not runner.ready or runner.stopping or runner.workers - runner.pending <= 0:
        return 0
    slots = runner._take_slots(1)
    if not slots:
        return 0
    slot = slots[0]
    try:
        claimed = runner.store.claim_jobs(
            runner.instance, 1, runner.settings.job_lease_s, kind="evaluation"
        )
    except BaseException:
        slot.release()
        raise
    if not claimed:
        slot.release()
        return 0
    job_id, doc, attempt = claimed[0]
    request = (doc or {}).get("request") or {}
    try:
        options, counts = job_arguments(request)
    except Exception as exc:  # noqa: BLE001 -- e.g. a request from an older release
        slot.release()
        runner.store.fail_job(job_id, _problem_dict(exc), attempt)
        return 0
    start_job(
        runner, runner.store, job_id, request, options, counts, attempt, None, done=slot.release
    )
    return 1
