"""Eco-driving in a plan: the trip's eco velocity, every strategy on it, the CO2 it saves.

The eco velocity (:mod:`simcore.eco_velocity`) is planned on the same road profile as the
predicted velocity, with the same stops, the trip-time budget ``predicted time x (1 +
time_slack)``, and the equivalence factor of the trip's charge-depletion plan
(:func:`eco_equivalence_factor` on the predicted velocity), so that the velocity and the power
split price battery energy alike. The requested strategies then run on the eco cycle at 1 Hz
exactly as on the predicted one.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from gis.profile import RoadProfile
    from simcore.cycles import DriveCycle
    from simcore.eco_velocity import EcoRoad, EcoVelocity
    from simcore.problem import TripProblem
    from simcore.replan import ChargeDepletionFactor
    from simcore.vehicle import Vehicle

#: Default and largest time slack [-] (1.0: up to twice the predicted drive time).
DEFAULT_TIME_SLACK = 0.0
MAX_TIME_SLACK = 1.0
CHART_POINTS = 1500


def eco_equivalence_factor(problem: TripProblem, **kwargs: Any) -> ChargeDepletionFactor:
    """The factor the eco DP prices battery energy at: the charge-depletion factor of the ECMS
    with free engine starts (:func:`simcore.replan.charge_depletion_factor`,
    ``engine_start_fuel_g=0``; ``kwargs`` go to it).

    The eco DP's stage cost is the best power split of each segment on its own, with no
    engine state, so it is priced at the factor of the controller that has none either. The
    factor of the ECMS that pays its starts is higher (3.10 against 2.61 on 315 North x 7
    round trips): it makes up for starts by pricing battery energy dearer, which a stage cost
    that cannot see starts then takes at its word. Measured there (bench/bench_eco.py, 5 %
    slack, default grid): the eco profile planned at 3.10 costs 7175 g with the DP power
    split and 7820 g with A-ECMS, against 7073 g and 7512 g at 2.61; and at 3.10 the default
    grid's profile is 2.1 % (DP split) above a 4x finer grid's, at 2.61 0.16 %. The vehicle's
    own A-ECMS keeps the factor with starts (the plan's ``charge_depletion`` and each
    revision's ``equivalence_factor``).
    """
    from simcore.replan import charge_depletion_factor

    return charge_depletion_factor(problem, engine_start_fuel_g=0.0, **kwargs)


#: On a budget the default grid cannot meet, finer grids (distance and kinetic-energy steps
#: both divided by 2, 3, ...) are tried while the transition table stays under this many cells
#: (float32: 4 bytes each).
REFINE_MAX_CELLS = 60_000_000


def trip_eco_road(
    prof: RoadProfile,
    driver: str,
    seed: int | None,
    round_trips: int | None,
    distance_step_m: float | None = None,
) -> EcoRoad:
    """The eco DP's road for the whole trip (one way, or out and back ``round_trips`` times)."""
    from app.services.trip import road_arguments
    from simcore.eco_velocity import DISTANCE_STEP_M, eco_road

    road = eco_road(
        **road_arguments(prof),
        driver=driver,
        seed=seed,
        distance_step_m=DISTANCE_STEP_M if distance_step_m is None else distance_step_m,
    )
    if round_trips:
        road = road.round_trip().repeat(round_trips)
    return road


def trip_eco_velocity(
    prof: RoadProfile,
    vehicle: Vehicle,
    *,
    driver: str,
    seed: int | None,
    round_trips: int | None,
    equivalence_factor: float,
    time_budget_s: float,
    soc_min: float,
    soc_max: float,
    name: str,
) -> tuple[EcoRoad, EcoVelocity]:
    """The trip's eco velocity within ``time_budget_s``, and the road it was planned on.

    On the default grid (:data:`simcore.eco_velocity.DISTANCE_STEP_M`,
    :data:`~simcore.eco_velocity.KINETIC_STEP_J_PER_KG`) the fastest profile can be slower than
    the predicted drive (at slack 0 the budget is the predicted time): the acceleration law
    holds at each segment's end speed, so 10 m segments launch more gently than the
    predictor's 2 m steps, and speeds are quantised to the grid. When the default grid cannot
    meet the budget, the grid is refined (both steps divided by 2, 3, ...) while the transition
    table (of the tube, see :func:`simcore.eco_velocity.eco_velocity`) stays under
    :data:`REFINE_MAX_CELLS`; the first grid that meets it is used, else the default grid's
    fastest profile (the plan says so). A short road starts on a finer grid
    (:func:`simcore.eco_velocity.short_road_refinement`). ``eco.options["refined"]`` is the
    divisor used (1: the default grid).
    """
    from simcore.eco_velocity import (
        DISTANCE_STEP_M,
        KINETIC_STEP_J_PER_KG,
        eco_velocity,
        short_road_refinement,
    )

    def solve(k: int) -> tuple[EcoRoad, EcoVelocity]:
        road = trip_eco_road(prof, driver, seed, round_trips, DISTANCE_STEP_M / k)
        eco = eco_velocity(
            road,
            vehicle,
            equivalence_factor=equivalence_factor,
            time_budget_s=time_budget_s,
            driver=driver,
            soc_min=soc_min,
            soc_max=soc_max,
            if_infeasible="fastest",
            kinetic_step_j_per_kg=KINETIC_STEP_J_PER_KG / k,
            name=name,
        )
        eco.options["refined"] = k
        return road, eco

    # a short road starts finer (simcore.eco_velocity.short_road_refinement: within 0.5 % of
    # a grid 4x finer than the default, where the default was 1.1-1.8 % above it)
    k0 = short_road_refinement(trip_eco_road(prof, driver, seed, round_trips), driver)
    road, eco = solve(k0)
    # nodes x states x transitions of the default grid: x k^2 on a grid k times finer
    cells = eco.options["cells"] / (k0 * k0)
    k = k0 + 1
    while not eco.time_budget_met and cells * k * k <= REFINE_MAX_CELLS:
        road_k, eco_k = solve(k)
        if eco_k.time_budget_met:
            return road_k, eco_k
        k += 1
    return road, eco


def trip_speed_limit(prof: RoadProfile, round_trips: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Posted limit against trip distance (mirrored and repeated for round trips)."""
    d = np.asarray(prof.distance_m, dtype=float)
    lim = np.asarray(prof.speed_limit_mps, dtype=float)
    if round_trips:
        length = d[-1]
        d = np.concatenate((d, 2 * length - d[-2::-1]))
        lim = np.concatenate((lim, lim[-2::-1]))
        d = np.concatenate([d] + [k * 2 * length + d[1:] for k in range(1, round_trips)])
        lim = np.concatenate([lim] + [lim[1:]] * (round_trips - 1))
    return d, lim


def _idx(n: int, max_points: int) -> np.ndarray:
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(int))


def _f(x: Any, digits: int = 3) -> list[float]:
    return [round(float(v), digits) for v in np.asarray(x)]


#: The columns of the eco profile's 1 Hz trace (``trace.csv?strategy=eco``).
ECO_TRACE_COLUMNS = {
    "time_s": "time [s], every second",
    "distance_m": "exact position along the trip at that second [m]",
    "speed_mps": "eco speed [m/s]",
    "grade": "road grade there [rise/run]",
}


def eco_trace(eco: EcoVelocity) -> dict[str, Any]:
    """The eco profile's 1 Hz samples in the stored trace encoding
    (:data:`app.services.traces.ENCODING`): one row per second, :data:`ECO_TRACE_COLUMNS`.
    A strategy run on the cycle they make is the plan's eco run (the same samples)."""
    from app.services.traces import ENCODING, _pack

    cols = {
        "time_s": eco.cycle.time_s,
        "distance_m": eco.sample_distance_m,
        "speed_mps": eco.cycle.speed_mps,
        "grade": eco.cycle.grade,
    }
    return {
        "encoding": ENCODING,
        "n_steps": int(eco.cycle.time_s.shape[0]),
        "columns": {k: _pack(v) for k, v in cols.items()},
    }


def eco_section(
    prof: RoadProfile,
    *,
    cycle: DriveCycle,
    problem: TripProblem,
    vehicle: Vehicle,
    time_slack: float,
    driver: str,
    seed: int | None,
    round_trips: int | None,
    strategies: list[str],
    run_strategy: Callable[[str, Any], Any],
    predicted: dict[str, Any],
    problem_kw: dict[str, Any],
    full_velocity: bool = False,
) -> dict[str, Any]:
    """The ``"eco"`` part of a plan (module docstring); ``run_strategy(name, problem)`` runs one
    strategy as the plan does, ``predicted`` holds each strategy's summary on the predicted
    velocity.

    ``velocity`` holds the eco profile every second with ``full_velocity``, else at most
    :data:`CHART_POINTS` of its 1 Hz samples (``downsampled`` says which). ``trace`` is the
    whole 1 Hz profile in the stored trace encoding (:func:`eco_trace`; the plan keeps it with
    its traces, ``GET /v1/plans/{id}/trace.csv?strategy=eco`` serves it). The chart of a round
    trip shows its first lap (``chart.laps`` of them, each ``chart.lap_m`` long): the laps
    repeat the same road."""
    from simcore.problem import TripProblem

    timings: dict[str, float] = {}
    t = time.perf_counter()
    cd = eco_equivalence_factor(problem)
    timings["equivalence_factor"] = time.perf_counter() - t
    t = time.perf_counter()
    budget = float(cycle.duration_s) * (1.0 + time_slack)
    road, eco = trip_eco_velocity(
        prof,
        vehicle,
        driver=driver,
        seed=seed,
        round_trips=round_trips,
        equivalence_factor=cd.equivalence_factor,
        time_budget_s=budget,
        soc_min=problem.soc_min,
        soc_max=problem.soc_max,
        name=f"{cycle.name} eco",
    )
    timings["eco_velocity"] = time.perf_counter() - t
    eco_problem = TripProblem.create(
        eco.cycle,
        vehicle,
        soc_init=problem.soc_init,
        soc_min=problem.soc_min,
        soc_max=problem.soc_max,
        co2=problem.co2_settings,
        **problem_kw,
    )
    results: dict[str, Any] = {}
    saved: dict[str, Any] = {}
    for name in strategies:
        t = time.perf_counter()
        res = run_strategy(name, eco_problem)
        timings[f"strategy:{name}"] = time.perf_counter() - t
        idx = _idx(res.soc.shape[0], 600)
        entry = res.summary()
        entry["soc_trace"] = {
            "distance_m": _f(res.distance_m[idx], 1),
            "soc": _f(res.soc[idx], 6),
            "soc_ref": _f(res.soc_ref[idx], 6),
        }
        results[name] = entry
        pred = predicted.get(name) or {}
        if pred.get("co2_g") is not None:
            d_g = pred["co2_g"] - res.co2.co2_g
            saved[name] = {
                "co2_g": d_g,
                "percent": 100.0 * d_g / pred["co2_g"] if pred["co2_g"] else None,
                "co2_g_per_mi": (pred.get("co2_g_per_mi") or 0.0) - res.co2.co2_g_per_mi,
            }
    # chart: predicted and eco speed against distance, the limits and the stops; a round
    # trip's first lap only (the others repeat its road), at up to CHART_POINTS points
    n_e = eco.cycle.time_s.shape[0]
    ei = np.arange(n_e) if full_velocity else _idx(n_e, CHART_POINTS)
    laps = int(round_trips or 1)
    lap_m = road.length_m / laps
    ld, lim = trip_speed_limit(prof, round_trips)
    stops = road.distance_m[road.stop][1:-1]

    def lap(d: np.ndarray) -> np.ndarray:  # indices on the first lap, thinned
        on = np.flatnonzero(np.asarray(d) <= lap_m + 1e-6)
        return on[_idx(on.size, CHART_POINTS)]

    vi = lap(cycle.distance_m * road.length_m / max(float(cycle.total_distance_m), 1e-9))
    eci, li, ci = lap(eco.sample_distance_m), lap(ld), lap(road.distance_m[:-1])
    chart = {
        "laps": laps,
        "lap_m": lap_m,
        "predicted": {
            "distance_m": _f(cycle.distance_m[vi], 1),
            "speed_mps": _f(cycle.speed_mps[vi]),
        },
        "eco": {
            "distance_m": _f(eco.sample_distance_m[eci], 1),
            "speed_mps": _f(eco.cycle.speed_mps[eci]),
        },
        "speed_limit": {"distance_m": _f(ld[li], 1), "speed_mps": _f(lim[li], 2)},
        "speed_cap": {
            "distance_m": _f(road.distance_m[:-1][ci], 1),
            "speed_mps": _f(road.speed_cap_mps[ci], 2),
        },
        "stop_distance_m": _f(stops[stops <= lap_m + 1e-6], 1),
    }
    return {
        "time_slack": time_slack,
        "time_budget_s": budget,
        "predicted_time_s": float(cycle.duration_s),
        "eco_time_s": float(eco.cycle.duration_s),
        "trip_time_s": eco.trip_time_s,
        "min_time_s": eco.min_time_s,
        "time_budget_met": eco.time_budget_met,
        "time_note": None
        if eco.time_budget_met
        else (
            f"the fastest eco profile on the DP grid takes {eco.min_time_s:.0f} s, "
            f"{100 * (eco.min_time_s / float(cycle.duration_s) - 1):.1f} % more than the predicted drive: "
            f"it is used as it is; a time_slack of at least "
            f"{max(eco.min_time_s / float(cycle.duration_s) - 1, 0) + 0.005:.3f} gives a budget it meets"
        ),
        "time_price_g_per_s": eco.time_price_g_per_s,
        "equivalence_factor": cd.equivalence_factor,
        "equivalence_factor_source": (
            "all-electric range: the floor is out of reach; the largest factor whose "
            "ECMS run still depletes as far as free battery energy would"
            if cd.within_all_electric_range
            else "charge-depletion plan: the constant factor whose ECMS run ends at the floor "
            "(engine starts free, as in the eco DP's stage cost; the vehicle's own factor, "
            "which pays its starts, is in each progress revision)"
        ),
        "within_all_electric_range": cd.within_all_electric_range,
        "mandatory_stops": int(stops.size),
        "velocity": {
            "downsampled": bool(ei.size < n_e),
            "time_s": _f(eco.cycle.time_s[ei], 1),
            "distance_m": _f(eco.sample_distance_m[ei], 1),
            "speed_mps": _f(eco.cycle.speed_mps[ei]),
            "duration_s": float(eco.cycle.duration_s),
            "distance_m_total": float(eco.cycle.total_distance_m),
        },
        "trace": eco_trace(eco),
        "strategies": results,
        "co2_saved": saved,
        "chart": chart,
        "dp": eco.summary(),
        "timings_s": timings,
    }
