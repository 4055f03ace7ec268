"""The re-planning context of a stored plan (its route, road, predicted and eco velocity,
candidate tables, factor), cached per process, and the constants of re-planning
(:mod:`app.services.replan`)."""

from __future__ import annotations

import hashlib
import json
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.errors import UserError

#: Farther than this from the trip's polyline [m], the vehicle is off the route (re-routed).
OFF_ROUTE_M = 50.0
#: Eco velocity is re-planned over this distance ahead [m] while on the route.
HORIZON_M = 5_000.0
#: A position may fall back this far behind the last known one and still be taken [m].
BACKTRACK_M = 150.0
#: Between two reports (or since the start) a vehicle averages at most this many times the
#: trip's highest speed limit [-]: faster is a wrong position or time, refused.
MAX_SPEED_FACTOR = 1.5
#: Slack on the distance between reports for the position's own error [m] (GPS, snapping).
POSITION_TOLERANCE_M = 2 * OFF_ROUTE_M
#: Later than this behind the plan's schedule (or the trip's whole time budget, if longer) a
#: report is refused: it is not this trip any more [s].
MAX_LATE_S = 4 * 3600.0
#: Within this of the destination (or past it) the vehicle has arrived [m].
ARRIVED_M = 25.0
#: Re-planning contexts kept per process by default (``PHEV_REPLAN_CACHE_PLANS``).
CACHE_SIZE = 256
#: Fewest points of the SOC reference handed out (linear between them).
REFERENCE_POINTS = 101
#: Widest spacing of those points [m]: the vehicle's A-ECMS integrates its SOC error against
#: the reference, so the straight lines between points must stay close to the plan's path
#: (315 North in 10 legs: 101 points over its 40 km put the drive's CO2 0.93 % above the
#: constant-factor plan's, 1.45 % above DP's; 100 m apart 0.02 % and 0.54 %;
#: scripts/replan_legs.py).
REFERENCE_SPACING_M = 100.0


def _reference_distances_m(start_m: float, end_m: float) -> np.ndarray:
    """Where the SOC reference is handed out: ``start_m`` to ``end_m`` [m], evenly."""
    n = max(REFERENCE_POINTS, int(math.ceil((end_m - start_m) / REFERENCE_SPACING_M)) + 1)
    return np.linspace(start_m, end_m, n)


class ProgressError(UserError):
    """A progress report that cannot be placed (the message says what to change)."""

    problem_type = "invalid-progress"
    title = "Progress report cannot be placed"


@dataclass
class PlanContext:
    """What re-planning needs of a stored plan, rebuilt from its options."""

    region: Any
    vehicle: Any
    opts: Any
    legs: list
    lon_deg: np.ndarray  # the trip's polyline (out and back, repeated, for round trips)
    lat_deg: np.ndarray
    poly_m: np.ndarray  # cumulative distance along it [m]
    leg_length_m: float  # one way
    road: Any  # EcoRoad of the whole trip
    cycle: Any  # predicted velocity of the whole trip
    problem: Any  # TripProblem on it (candidate table cached)
    eco: Any  # EcoVelocity of the whole trip
    time_slack: float
    time_budget_s: float
    factor: float | None = None  # the plan's charge-depletion factor (the vehicle's, with starts)
    # a detour (this context is then the re-route plus the rest of the trip, see _rerouted)
    time_offset_s: float = 0.0  # trip time at this context's start [s]
    rejoins_trip_at_m: float | None = None  # where the detour meets the original trip [m]
    detour: PlanContext | None = None  # the last detour of this plan, kept for the next update
    clock: tuple[np.ndarray, np.ndarray] | None = None  # the eco schedule (replan_match)


# The cache (issue #25 item 7, #29): a context is a function of what the plan was made from
# (options, origin, destination, eco slack), not of the plan's id, so plans made from the same
# request share one (a fleet on the same trips), keyed by the digest of those inputs. Plans never
# change once stored, so an entry never goes stale: a deleted plan is refused before its
# context is looked up (its id answers 404/410 from the store, on every replica). The detour a
# vehicle was given is per plan (:func:`remember_detour`), not on the shared context.
_LOCK = threading.Lock()
_CONTEXTS: OrderedDict[str, PlanContext] = OrderedDict()  # by digest, least recent first
_PLANS: OrderedDict[tuple[str, float], str] = OrderedDict()  # (plan id, created_at) -> digest
_DETOURS: OrderedDict[str, PlanContext] = OrderedDict()  # plan id -> its last detour
_BUILDING: dict[str, threading.Lock] = {}  # one build per digest at a time
_cache_size = CACHE_SIZE


def _digest(plan: dict[str, Any]) -> str:
    """What a plan's context is built from, hashed."""
    keyed = {
        "options": plan.get("options"),
        "origin": plan.get("origin"),
        "destination": plan.get("destination"),
        "time_slack": (plan.get("eco") or {}).get("time_slack"),
    }
    raw = json.dumps(keyed, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(raw.encode()).hexdigest()


def _remember(key: tuple[str, float], digest: str, ctx: PlanContext | None) -> None:
    with _LOCK:
        _PLANS[key] = digest
        _PLANS.move_to_end(key)
        while len(_PLANS) > 16 * _cache_size:
            _PLANS.popitem(last=False)
        if ctx is not None:
            _CONTEXTS[digest] = ctx
            _CONTEXTS.move_to_end(digest)
            while len(_CONTEXTS) > _cache_size:
                _CONTEXTS.popitem(last=False)


def remember_detour(ctx: PlanContext, plan_id: str | None, detour: PlanContext) -> None:
    """Keep the detour a plan's vehicle was given (for its next updates along it)."""
    if plan_id is None:  # a context of its own (the CLI, tests): on it
        ctx.detour = detour
        return
    with _LOCK:
        _DETOURS[plan_id] = detour
        _DETOURS.move_to_end(plan_id)
        while len(_DETOURS) > _cache_size:
            _DETOURS.popitem(last=False)


def detour_of(ctx: PlanContext, plan_id: str | None) -> PlanContext | None:
    if plan_id is None:
        return ctx.detour
    with _LOCK:
        return _DETOURS.get(plan_id)


def cache_info() -> dict[str, int]:
    """How many contexts, plans and detours this process holds (for /metrics and benchmarks)."""
    with _LOCK:
        return {"contexts": len(_CONTEXTS), "plans": len(_PLANS), "detours": len(_DETOURS)}


def _trip_polyline(legs: Any, round_trips: int | None) -> tuple[np.ndarray, np.ndarray]:
    lon = np.concatenate([leg.lon_deg if i == 0 else leg.lon_deg[1:] for i, leg in enumerate(legs)])
    lat = np.concatenate([leg.lat_deg if i == 0 else leg.lat_deg[1:] for i, leg in enumerate(legs)])
    if round_trips:
        lon = np.concatenate((lon, lon[-2::-1]))
        lat = np.concatenate((lat, lat[-2::-1]))
        lon = np.concatenate([lon] + [lon[1:]] * (round_trips - 1))
        lat = np.concatenate([lat] + [lat[1:]] * (round_trips - 1))
    return lon, lat


def cached_context(plan_id: str, created_at: float) -> PlanContext | None:
    """The re-planning context of a stored plan if this process has it (no store read)."""
    key = (plan_id, float(created_at))
    with _LOCK:
        digest = _PLANS.get(key)
        hit = None if digest is None else _CONTEXTS.get(digest)
        if hit is not None:
            _PLANS.move_to_end(key)
            _CONTEXTS.move_to_end(digest)  # type: ignore[arg-type]
    return hit


def plan_context(
    plan_id: str, plan: dict[str, Any], created_at: float = 0.0, *, cache_size: int | None = None
) -> PlanContext:
    """The re-planning context of a stored plan (cached per process, shared by plans made from
    the same inputs; ``cache_size`` [contexts] bounds the cache, ``PHEV_REPLAN_CACHE_PLANS``)."""
    global _cache_size
    if cache_size is not None:
        _cache_size = int(cache_size)
    key = (plan_id, float(created_at))
    digest = _digest(plan)
    with _LOCK:
        hit = _CONTEXTS.get(digest)
        build = _BUILDING.setdefault(digest, threading.Lock())
    if hit is not None:
        _remember(key, digest, hit)
        return hit
    with build:  # a second request for the same plan waits for the first build
        with _LOCK:
            hit = _CONTEXTS.get(digest)
        if hit is None:
            hit = _build_context(plan)
        _remember(key, digest, hit)
    with _LOCK:
        _BUILDING.pop(digest, None)
    return hit


def _build_context(plan: dict[str, Any]) -> PlanContext:
    from app.schemas import PlanOptions
    from app.services.eco import eco_equivalence_factor, trip_eco_velocity
    from app.services.trip import plan_trip, trip_points, trip_problem
    from app.services.user_vehicles import lookup_vehicle
    from gis.geodesy import polyline_cumulative_m
    from gis.regions import load_region
    from simcore.replan import charge_depletion_factor

    opts = PlanOptions.model_validate(plan["options"])  # every option, as the plan was made
    region = load_region(opts.region)
    vehicle = lookup_vehicle(opts.vehicle)  # bundled or stored (POST /v1/vehicles)
    origin = (plan["origin"]["lat_deg"], plan["origin"]["lon_deg"])
    dest = (plan["destination"]["lat_deg"], plan["destination"]["lon_deg"])
    trip = plan_trip(region, vehicle, trip_points(origin, dest, opts), opts)
    legs, prof, cycle = trip.legs, trip.profile, trip.cycle
    problem = trip_problem(cycle, vehicle, opts)
    slack = float((plan.get("eco") or {}).get("time_slack") or opts.eco_time_slack or 0.0)
    budget = float(cycle.duration_s) * (1.0 + slack)
    cd = eco_equivalence_factor(problem)
    road, eco = trip_eco_velocity(  # the plan's own eco velocity (the same grid refinement)
        prof,
        vehicle,
        driver=opts.driver,
        seed=opts.seed,
        round_trips=opts.round_trips,
        equivalence_factor=cd.equivalence_factor,
        time_budget_s=budget,
        soc_min=problem.soc_min,
        soc_max=problem.soc_max,
        name="eco",
    )
    lon, lat = _trip_polyline(legs, opts.round_trips)
    ctx = PlanContext(
        region=region,
        vehicle=vehicle,
        opts=opts,
        legs=legs,
        lon_deg=lon,
        lat_deg=lat,
        poly_m=polyline_cumulative_m(lon, lat),
        leg_length_m=float(prof.distance_m[-1]),
        road=road,
        cycle=cycle,
        problem=problem,
        eco=eco,
        time_slack=slack,
        time_budget_s=budget,
        factor=charge_depletion_factor(problem, guess=cd.equivalence_factor).equivalence_factor,
    )
    return ctx
