"""Off the route: a new route to the end of the current leg, then the rest of the trip, and the
detour kept as a context of its own (:mod:`app.services.replan`)."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from app.services.replan_context import PlanContext, ProgressError, remember_detour
from app.services.replan_match import _poly_to_road_m
from app.services.replan_rest import _eco_json, _soc_references


def _rerouted(
    ctx: PlanContext,
    lat_deg: float,
    lon_deg: float,
    d_poly: float,
    soc: float,
    time_s: float,
    timings: dict[str, float],
    t0: float,
    off_m: float = math.nan,
    *,
    plan_id: str | None = None,
) -> dict[str, Any]:
    """Off the route: a new route to the end of the current leg, then the rest of the trip."""
    from app.services.eco import eco_equivalence_factor, trip_eco_road
    from app.services.planner import cycle_from_profile, join_profiles
    from gis.errors import GisError, SnapDistanceError
    from gis.routing import route, snap_point, snapper
    from simcore.cycles import DriveCycle
    from simcore.eco_velocity import eco_velocity
    from simcore.problem import TripProblem
    from simcore.replan import charge_depletion_factor

    o = ctx.opts
    leg_m = ctx.leg_length_m
    d_road = _poly_to_road_m(ctx, d_poly)
    n_legs = 2 * (o.round_trips or 0) or 1
    leg = min(int(d_road // leg_m), n_legs - 1)
    outbound = leg % 2 == 0
    first, last = ctx.legs[0], ctx.legs[-1]
    target = (
        (float(last.lat_deg[-1]), float(last.lon_deg[-1]))
        if outbound
        else (float(first.lat_deg[0]), float(first.lon_deg[0]))
    )
    t = time.perf_counter()
    try:  # the route's own snap would call the reported position "origin"
        snap_point(ctx.region, lat_deg, lon_deg, label="the reported position")
    except SnapDistanceError:
        near = snapper(ctx.region).query(lat_deg, lon_deg, 1e6, ()).any_class
        road_m = f"{near.distance_m:.0f} m" if near is not None else "far"
        raise ProgressError(
            f"the reported position ({lat_deg:.6f}, {lon_deg:.6f}) is {road_m} from the nearest "
            f"road of region {ctx.region.name!r} and {off_m:.0f} m from the plan's route: a "
            "vehicle is on a road; check lat_deg and lon_deg (WGS84 degrees)"
        ) from None
    except GisError as exc:  # outside the region: the message says so
        raise ProgressError(f"{exc}; check lat_deg and lon_deg (WGS84 degrees)") from None
    new = route(
        ctx.region,
        (lat_deg, lon_deg),
        target,
        cost=o.route_cost if o.route_cost != "co2" else "distance",
    )
    prof = join_profiles(ctx.region, [new], o.use_grade, o.allow_gaps)
    timings["route"] = time.perf_counter() - t
    boundary = (leg + 1) * leg_m  # where the rest of the original trip starts
    new_road = trip_eco_road(prof, o.driver, o.seed, None)
    new_cycle = cycle_from_profile(
        prof, type(o)(region=o.region, driver=o.driver, seed=o.seed), name="re-route"
    )
    if boundary < ctx.road.length_m - 1.0:
        rest_road, _ = ctx.road.tail(boundary)
        road = new_road.then(rest_road)
        c = ctx.cycle
        k = int(np.searchsorted(c.distance_m, boundary * c.total_distance_m / ctx.road.length_m))
        t_rest = c.time_s[k:] - c.time_s[k]
        cycle = DriveCycle(
            "re-route + rest",
            np.concatenate((new_cycle.time_s, new_cycle.time_s[-1] + t_rest[1:])),
            np.concatenate((new_cycle.speed_mps, c.speed_mps[k + 1 :])),
            np.concatenate((new_cycle.grade, c.grade[k + 1 :])),
        )
    else:
        road, cycle = new_road, new_cycle
    pr = TripProblem.create(
        cycle,
        ctx.vehicle,
        soc_init=max(min(soc, ctx.problem.soc_max), ctx.problem.soc_min + 1e-6),
        soc_min=ctx.problem.soc_min,
        soc_max=ctx.problem.soc_max,
        grid_co2_g_per_kwh=ctx.problem.grid_co2_g_per_kwh,
        co2_basis=ctx.problem.co2_basis,
        charger_efficiency=ctx.problem.charger_efficiency,
    )
    t = time.perf_counter()
    cd = charge_depletion_factor(pr, soc_now=soc, tolerance=0.005, guess=ctx.factor)
    s_eco = eco_equivalence_factor(
        pr, soc_now=soc, tolerance=0.02, guess=ctx.eco.equivalence_factor
    ).equivalence_factor
    timings["equivalence_factor"] = time.perf_counter() - t
    rest_m = road.length_m
    references = _soc_references(pr, cd, soc, 0.0, rest_m, scale=pr.trip_distance_m / rest_m)
    t = time.perf_counter()
    left = ctx.time_budget_s - time_s
    eco = eco_velocity(
        road,
        ctx.vehicle,
        equivalence_factor=s_eco,
        time_budget_s=max(left, 1.0),
        driver=o.driver,
        soc_min=pr.soc_min,
        soc_max=pr.soc_max,
        if_infeasible="fastest",
        name="eco rest",
    )
    timings["eco_velocity"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    geo = new.to_geojson()
    geo.setdefault("properties", {})["rerouted"] = True
    remember_detour(
        ctx, plan_id, _detour_context(ctx, new, road, cycle, pr, eco, boundary, time_s, left)
    )
    return {
        "status": "en_route",
        "position": {
            "lat_deg": lat_deg,
            "lon_deg": lon_deg,
            "distance_m": None,
            "off_route_m": None,
            "on_route": False,
        },
        "rerouted": True,
        "soc": soc,
        "time_s": time_s,
        "rest": {
            "distance_m": rest_m,
            "route": geo,
            "rejoins_trip_at_m": boundary,
            "detour": "new",
        },
        **references,
        "equivalence_factor": cd.equivalence_factor,
        "within_all_electric_range": cd.within_all_electric_range,
        "schedule": {
            "plan_time_s": None,
            "late_s": None,
            "time_budget_s": ctx.time_budget_s,
            "time_left_s": left,
        },
        "eco_ahead": _eco_json(eco, offset_m=0.0),
        "timings_s": timings,
    }


def _detour_context(
    ctx: PlanContext,
    new: Any,
    road: Any,
    cycle: Any,
    problem: Any,
    eco: Any,
    boundary: float,
    time_s: float,
    left_s: float,
) -> PlanContext:
    """The re-route plus the rest of the trip as a context of its own (its polyline, road,
    predicted velocity, problem and eco velocity), so that the next updates along the detour
    re-plan on it like on the route, without routing again."""
    from gis.geodesy import polyline_cumulative_m

    lon, lat = np.asarray(new.lon_deg, dtype=float), np.asarray(new.lat_deg, dtype=float)
    if boundary < ctx.road.length_m - 1.0:  # then the rest of the trip's own polyline
        k = int(np.searchsorted(ctx.poly_m, boundary * float(ctx.poly_m[-1]) / ctx.road.length_m))
        lon = np.concatenate((lon, ctx.lon_deg[k:]))
        lat = np.concatenate((lat, ctx.lat_deg[k:]))
    return PlanContext(
        region=ctx.region,
        vehicle=ctx.vehicle,
        opts=ctx.opts,
        legs=[new],
        lon_deg=lon,
        lat_deg=lat,
        poly_m=polyline_cumulative_m(lon, lat),
        leg_length_m=road.length_m,
        road=road,
        cycle=cycle,
        problem=problem,
        eco=eco,
        time_slack=ctx.time_slack,
        time_budget_s=max(left_s, 1.0),
        time_offset_s=float(time_s),
        rejoins_trip_at_m=float(boundary),
    )


def _as_detour(
    rev: dict[str, Any], det: PlanContext, time_s: float, timings: dict[str, float], t0: float
) -> dict[str, Any]:
    """A re-plan along a kept detour, in the shape of a re-routed revision."""
    off = det.time_offset_s
    rev["rerouted"] = True
    rev["time_s"] = time_s
    rev["position"]["on_route"] = False
    rev["position"]["detour_distance_m"] = rev["position"].pop("distance_m")
    rev["position"]["distance_m"] = None
    rev["rest"]["rejoins_trip_at_m"] = det.rejoins_trip_at_m
    rev["rest"]["detour"] = "kept"
    rev["rest"]["route"].setdefault("properties", {})["rerouted"] = True
    sched = rev["schedule"]
    sched["plan_time_s"] = None if sched["plan_time_s"] is None else sched["plan_time_s"] + off
    sched["time_budget_s"] = det.time_budget_s + off
    sched["time_left_s"] = det.time_budget_s + off - time_s
    rev["timings_s"] = {**timings, **rev["timings_s"], "total": time.perf_counter() - t0}
    return rev
