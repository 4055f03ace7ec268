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
    from app.services.trip import plan_trip, problem_kwargs, road_arguments, trip_points
    from app.services.user_vehicles import lookup_vehicle
    from gis.regions import load_region
    from simcore.evaluation import evaluate_cycle, evaluate_realization, make_plan, summarize
    from simcore.velocity.realize import DriveVariability

    if isinstance(realizations, bool) or not 1 <= int(realizations) <= MAX_REALIZATIONS:
        raise EvaluationOptionError(
            f"realizations must be 1 … {MAX_REALIZATIONS}, got {realizations!r}"
        )
    if not 0 <= int(seed) <= 2**31 - 1:
        raise EvaluationOptionError(f"seed must be 0 … 2^31-1, got {seed!r}")
    if not 0.0 <= float(variability_scale) <= 3.0:
        raise EvaluationOptionError(
            f"variability_scale must be 0 … 3 (1: the fitted spreads), got {variability_scale!r}"
        )
    report = progress or (lambda stage, frac: None)
    t_all = time.perf_counter()
    timings: dict[str, float] = {}
    opts.check(vehicle)
    report("route", 0.0)
    region = load_region(opts.region)
    veh = vehicle if vehicle is not None else lookup_vehicle(opts.vehicle)
    trip = plan_trip(region, veh, trip_points(origin, destination, opts), opts)
    timings["route_s"] = time.perf_counter() - t_all

    report("plan", 0.1)
    t = time.perf_counter()
    kw = problem_kwargs(opts)
    plan = make_plan(trip.cycle, veh, kw)
    plan_run = evaluate_cycle(plan, trip.cycle, hindsight=hindsight)
    timings["plan_s"] = time.perf_counter() - t

    report("realizations", 0.2)
    t = time.perf_counter()
    variability = DriveVariability().scaled(float(variability_scale))
    road = {k: v for k, v in road_arguments(trip.profile).items()}
    args = [
        (plan, road, int(seed), i, opts.driver, variability, opts.round_trips)
        for i in range(int(realizations))
    ]
    n_workers = default_workers() if workers is None else int(workers)
    if n_workers == 0 or len(args) == 1:
        runs = [evaluate_realization(*a, hindsight=hindsight) for a in args]
        where = "serial (this process)"
    else:
        fn = evaluate_realization if hindsight else _no_hindsight
        runs, where = _executor_map(n_workers, fn, args)
    timings["realizations_s"] = time.perf_counter() - t
    timings["total_s"] = time.perf_counter() - t_all
    report("done", 1.0)

    out = summarize(runs, plan_run)
    out["seed"] = int(seed)
    out["variability_scale"] = float(variability_scale)
    out["variability"] = {k: getattr(variability, k) for k in variability.__dataclass_fields__}
    out["trip"] = {
        "region": region.name,
        "origin": [float(origin[0]), float(origin[1])],
        "destination": [float(destination[0]), float(destination[1])],
        "via": [list(map(float, p)) for p in getattr(opts, "via", [])],
        "round_trips": opts.round_trips,
        "driver": opts.driver,
        "predicted_distance_m": float(trip.cycle.distance_m[-1]),
        "predicted_duration_s": float(trip.cycle.time_s[-1]),
    }
    out["plan"] = {
        "dp_co2_g_per_mi": plan.dp_co2_g_per_mi,
        "dp_equivalence_factor": plan.dp_equivalence_factor,
        "speed_rmse_mps": plan_run["speed_rmse_mps"],
    }
    out["executor"] = where
    out["timings_s"] = timings
    out["attribution"] = region.attribution
    return out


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
