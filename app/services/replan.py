"""Re-planning a stored plan from the vehicle's position, SOC and elapsed time.

A vehicle on its way reports where it is (``lat_deg``/``lon_deg`` or ``distance_m`` along the
trip), its ``soc`` and the elapsed ``time_s``. The answer (a *revision* of the plan):

* **where** (matching): a ``distance_m`` is taken as it is; a lat/lon is placed on the trip's
  polyline by its time (:func:`_match`). Out and back every place is on the polyline once per
  leg (near a turnaround twice within a few hundred metres), so of the candidates the vehicle
  can have reached since the previous report (not more than :data:`BACKTRACK_M` back, not
  faster than :func:`_max_speed_mps` on average) the one wins at which its lateness against
  the plan's eco schedule changed least. Farther than :data:`OFF_ROUTE_M` from the polyline,
  a new route from there to the end of the current leg followed by the rest of the trip;
* **checks**: a report the previous one (or the start at 0 s) makes implausible is refused
  with a :class:`ProgressError` that says what is wrong (a time before the previous report's,
  farther than the vehicle can have driven since, more than :data:`MAX_LATE_S` behind the
  schedule, a position far from any road); at or past the destination the revision is
  ``status: arrived`` with nothing left to plan;
* **the equivalence factor to use now**: the constant factor of the charge-depletion plan for
  the rest of the trip from the current SOC (:func:`simcore.replan.charge_depletion_factor`:
  the ECMS the vehicle runs, paying its engine starts);
* **the SOC reference** from the current SOC to the floor at the destination: that plan's SOC
  path (:func:`simcore.replan.plan_soc_reference`), every :data:`REFERENCE_SPACING_M` or
  closer, so that the vehicle's A-ECMS, started from the factor, keeps it while the vehicle
  drives as predicted (eq. 4.6's line is not the optimum's path, and eq. 4.7's feedback
  winds up on the difference: :mod:`simcore.replan` Notes);
* **the eco velocity ahead** over :data:`HORIZON_M` (to the first stop beyond it, or the
  end): the eco DP from the vehicle's speed to the plan's standstill there, within the time
  the plan's eco profile takes over that stretch (to its departure from the stretch's last
  stop: the stretch holds that dwell) less the stretch's share of any delay so far (its share
  of the plan's time left: a delay is made up over the whole rest of the trip, falling
  linearly with plan time); the stretch's fastest profile if even that share cannot be made
  up. ``schedule.arrival_s`` / ``arrival_delay_s`` say when the vehicle arrives that way
  (:func:`_arrival`). Off the route, the eco velocity covers the whole new rest within the
  time left.

The plan's own data (route, road profile, predicted and eco velocity, candidate tables) is
rebuilt once per process from the stored plan's options and kept in a bounded cache shared by
plans made from the same inputs (:mod:`app.services.replan_context`), so an update on the route
costs a snap, a few ECMS runs and one short DP. Split by seam: the context and the constants
(:mod:`~app.services.replan_context`), matching and the plausibility checks
(:mod:`~app.services.replan_match`), the parts of a revision (:mod:`~app.services.replan_rest`),
re-routing (:mod:`~app.services.replan_reroute`); the names are re-exported here.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from app.services.replan_context import (
    ARRIVED_M,
    BACKTRACK_M,
    HORIZON_M,
    MAX_LATE_S,
    MAX_SPEED_FACTOR,
    OFF_ROUTE_M,
    POSITION_TOLERANCE_M,
    REFERENCE_POINTS,
    REFERENCE_SPACING_M,
    PlanContext,
    ProgressError,
    cached_context,
    detour_of,
    plan_context,
)
from app.services.replan_match import (
    PreviousReport,
    _candidates,
    _eco_at,
    _match,
    _plan_clock,
    _poly_to_road_m,
    _snap,
    check_distance,
    check_late,
    check_straight_line,
    check_time,
)
from app.services.replan_reroute import _as_detour, _rerouted
from app.services.replan_rest import (
    _arrival,
    _eco_factor_now,
    _eco_json,
    _soc_references,
    rest_geojson,
)

#: Half-width of the factor's first bracket around the previous report's factor [-]
#: (bench/bench_replan.py: the factor moves by ~0.01-0.05 between reports ~1 km apart).
GUESS_WIDTH = 0.05

__all__ = [
    "ARRIVED_M",
    "BACKTRACK_M",
    "HORIZON_M",
    "MAX_LATE_S",
    "MAX_SPEED_FACTOR",
    "OFF_ROUTE_M",
    "POSITION_TOLERANCE_M",
    "REFERENCE_POINTS",
    "REFERENCE_SPACING_M",
    "check_distance",
    "check_late",
    "check_straight_line",
    "check_time",
    "rest_geojson",
    "_arrival",
    "_eco_factor_now",
    "_eco_json",
    "_poly_to_road_m",
    "_soc_references",
    "_as_detour",
    "_rerouted",
    "PlanContext",
    "PreviousReport",
    "ProgressError",
    "cached_context",
    "plan_context",
    "progress",
    "warm_eco",
    "_candidates",
    "_eco_at",
    "_match",
    "_plan_clock",
    "_snap",
]


def _arrived(
    ctx: PlanContext,
    soc: float,
    time_s: float | None,
    lat_s: float,
    lon_s: float,
    off: float,
    timings: dict[str, float],
    t0: float,
) -> dict[str, Any]:
    """The revision of a vehicle at (or past) the destination: nothing is left to plan."""
    trip_m = ctx.road.length_m
    t_end = _eco_at(ctx, trip_m)[1]
    if time_s is None:
        time_s = t_end
    timings["total"] = time.perf_counter() - t0
    return {
        "status": "arrived",
        "position": {
            "lat_deg": float(ctx.lat_deg[-1]),
            "lon_deg": float(ctx.lon_deg[-1]),
            "distance_m": trip_m,
            "off_route_m": off,
            "on_route": True,
        },
        "rerouted": False,
        "soc": soc,
        "time_s": time_s,
        "rest": {"distance_m": 0.0, "route": None},
        "soc_reference": None,
        "soc_reference_linear": None,
        "equivalence_factor": None,
        "within_all_electric_range": None,
        "schedule": {
            "plan_time_s": t_end,
            "late_s": time_s - t_end,
            "time_budget_s": ctx.time_budget_s,
            "time_left_s": 0.0,
            "arrival_s": time_s,
            "arrival_delay_s": time_s - t_end,
        },
        "eco_ahead": None,
        "timings_s": timings,
    }


def progress(
    ctx: PlanContext,
    *,
    soc: float,
    time_s: float | None,
    lat_deg: float | None = None,
    lon_deg: float | None = None,
    distance_m: float | None = None,
    speed_mps: float | None = None,
    last_distance_m: float = 0.0,
    horizon_m: float = HORIZON_M,
    previous: dict[str, Any] | PreviousReport | None = None,
    plan_id: str | None = None,
) -> dict[str, Any]:
    """One re-plan (module docstring); returns the revision as a JSON-ready dict.

    ``previous`` is the plan's last stored revision (or its :class:`PreviousReport`): a
    lat/lon report is matched to the trip from it (:func:`_match`), and a report it makes
    implausible is refused (:func:`check_report`). Without it, ``last_distance_m`` [m] is
    where the vehicle was last known (and the start at 0 s bounds how far it can be).
    ``plan_id``: whose detour to keep and follow (contexts are shared by plans made from the
    same inputs); without it, on ``ctx`` itself."""
    from simcore.eco_velocity import eco_velocity
    from simcore.replan import charge_depletion_factor

    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    pr = ctx.problem
    if not pr.soc_min <= soc <= pr.soc_max + 1e-9:
        raise ProgressError(
            f"soc {soc} lies outside the plan's SOC window [{pr.soc_min}, {pr.soc_max}]"
        )
    prev = previous if isinstance(previous, PreviousReport) or previous is None else None
    if prev is None and isinstance(previous, dict):
        prev = PreviousReport.of(previous)
    if prev is None and last_distance_m > 0:
        prev = PreviousReport(None, 0.0, float(last_distance_m), None, None, None)
    check_time(ctx, time_s, prev)
    rerouted = False
    if distance_m is not None:
        d_poly = (
            float(np.clip(distance_m, 0.0, ctx.poly_m[-1]))
            * float(ctx.poly_m[-1])
            / max(ctx.road.length_m, 1e-9)
        )
        k = int(np.clip(np.searchsorted(ctx.poly_m, d_poly), 0, ctx.poly_m.size - 1))
        lat_s, lon_s, off = float(ctx.lat_deg[k]), float(ctx.lon_deg[k]), 0.0
        check_distance(ctx, float(distance_m), time_s, prev)
    else:
        assert lat_deg is not None and lon_deg is not None
        check_straight_line(ctx, lat_deg, lon_deg, time_s, prev)
        if time_s is None:  # no time: the first match ahead of the last known position
            last_m = 0.0 if prev is None or prev.distance_m is None else prev.distance_m
            d_poly, lat_s, lon_s, off = _snap(ctx, lat_deg, lon_deg, last_m)
        else:
            d_poly, lat_s, lon_s, off = _match(ctx, lat_deg, lon_deg, time_s, prev)
        rerouted = off > OFF_ROUTE_M
    timings["snap"] = time.perf_counter() - t0
    if time_s is not None:
        check_late(ctx, _poly_to_road_m(ctx, d_poly), time_s)
    if rerouted:
        assert lat_deg is not None and lon_deg is not None
        det = detour_of(ctx, plan_id)
        if det is not None and time_s is not None:
            d_det, _, _, off_det = _snap(det, lat_deg, lon_deg, 0.0)
            if off_det <= OFF_ROUTE_M and time_s >= det.time_offset_s:
                # still on the detour it was given: re-plan along it (no new route)
                rev = progress(
                    det,
                    soc=soc,
                    time_s=time_s - det.time_offset_s,
                    lat_deg=lat_deg,
                    lon_deg=lon_deg,
                    speed_mps=speed_mps,
                    horizon_m=horizon_m,
                )
                return _as_detour(rev, det, time_s, timings, t0)
        return _rerouted(
            ctx,
            lat_deg,
            lon_deg,
            d_poly,
            soc,
            _eco_at(ctx, _poly_to_road_m(ctx, d_poly))[1] if time_s is None else time_s,
            timings,
            t0,
            off,
            plan_id=plan_id,
        )
    d_road = _poly_to_road_m(ctx, d_poly)
    trip_m = ctx.road.length_m
    if d_road >= trip_m - ARRIVED_M or (distance_m is not None and distance_m >= trip_m):
        return _arrived(ctx, soc, time_s, lat_s, lon_s, off, timings, t0)
    # rest of the predicted velocity: the first step that ends beyond the position (the one
    # under way there; at a sample's distance, within a micrometre of rounding, the step that
    # starts from it)
    k_step = int(
        np.clip(
            np.searchsorted(
                pr.steps.distance_end_m, d_road * pr.trip_distance_m / trip_m + 1e-6, side="right"
            ),
            0,
            pr.steps.dt_s.size - 1,
        )
    )
    t = time.perf_counter()
    # the search starts around the factor of the previous report (it moves little from one
    # report to the next; #25 item 7), else the plan's
    last_factor = None if prev is None or prev.distance_m is None else prev.equivalence_factor
    cd = charge_depletion_factor(
        pr,
        from_step=k_step,
        soc_now=soc,
        tolerance=0.01,
        guess=ctx.factor if last_factor is None else float(last_factor),
        guess_width=0.25 if last_factor is None else GUESS_WIDTH,
    )
    s_eco = _eco_factor_now(ctx, cd.equivalence_factor)
    timings["equivalence_factor"] = time.perf_counter() - t
    references = _soc_references(
        pr, cd, soc, d_road, trip_m, scale=pr.trip_distance_m / trip_m, from_step=k_step
    )
    # eco velocity ahead: the horizon, joined to the plan's eco speed at its end
    t = time.perf_counter()
    _, t_plan_now = _eco_at(ctx, d_road)
    tail, cut = ctx.road.tail(d_road)
    v_now = (
        _eco_at(ctx, cut)[0] if speed_mps is None else float(speed_mps)
    )  # the plan's speed at the cut node
    # the horizon ends at the first stop beyond horizon_m: a standstill in the plan too, so
    # the stretch joins the plan exactly (or at the plan's speed there, if no stop follows)
    stops_after = tail.distance_m[tail.stop & (tail.distance_m >= min(horizon_m, tail.length_m))]
    ahead = tail.head(float(stops_after[0]) if stops_after.size else tail.length_m)
    end_m = cut + ahead.length_m
    v_plan_end, t_plan_end = _eco_at(ctx, end_m, depart=True)  # with the dwell at its end:
    # the window holds that dwell (``ahead.dwell_s[-1]``), so the DP's time counts it too
    if time_s is None:  # on schedule
        time_s = t_plan_now
    late_s = time_s - t_plan_now
    # the plan's time over the window: from the cut (its wait there is not in the window, the
    # tail starts moving) to the departure from the window's last node
    t_plan_cut = _eco_at(ctx, cut, depart=True)[1]
    t_window = t_plan_end - t_plan_cut
    t_trip_end = _eco_at(ctx, trip_m)[1]  # the plan's arrival
    t_rest = max(t_trip_end - t_plan_cut, t_window, 1e-9)
    # a late vehicle catches up over the whole rest of the trip, not all inside the window:
    # the window recovers the delay in proportion to its share of the plan's time left, so
    # re-planned window after window a delay falls linearly with plan time, to 0 at arrival
    recover_s = max(late_s, 0.0) * t_window / t_rest
    budget = t_window - recover_s
    eco = eco_velocity(
        ahead,
        ctx.vehicle,
        equivalence_factor=s_eco,
        time_budget_s=max(budget, 1.0),
        driver=ctx.opts.driver,
        soc_min=pr.soc_min,
        soc_max=pr.soc_max,
        if_infeasible="fastest",
        start_speed_mps=v_now,
        end_speed_mps=v_plan_end,
        kinetic_step_j_per_kg=ctx.eco.options["kinetic_step_j_per_kg"],
        price_tolerance=0.02,
        time_tolerance_s=2.0,  # a horizon of a few minutes: 2 s of its budget may stay unused
        cost_tolerance=2e-3,
        price_guess=ctx.eco.time_price_g_per_s or None,
        # the plan's own profile ahead centres the tube (no coarse solve; same grid)
        tube_centre=(ctx.eco.distance_m - cut, ctx.eco.speed_mps),
        name="eco ahead",
    )
    timings["eco_velocity"] = time.perf_counter() - t
    arrival = _arrival(ctx, time_s, late_s, eco.trip_time_s, t_window, t_rest, t_trip_end)
    timings["total"] = time.perf_counter() - t0
    return {
        "status": "en_route",
        "position": {
            "lat_deg": lat_s,
            "lon_deg": lon_s,
            "distance_m": d_road,
            "off_route_m": off,
            "on_route": True,
        },
        "rerouted": False,
        "soc": soc,
        "time_s": time_s,
        "rest": {"distance_m": trip_m - d_road, "route": rest_geojson(ctx, d_poly, lat_s, lon_s)},
        **references,
        "equivalence_factor": cd.equivalence_factor,
        "within_all_electric_range": cd.within_all_electric_range,
        "schedule": {
            "plan_time_s": t_plan_now,
            "late_s": late_s,
            "time_budget_s": ctx.time_budget_s,
            "time_left_s": ctx.time_budget_s - time_s,
            "recover_in_window_s": recover_s,
            **arrival,
        },
        "eco_ahead": _eco_json(eco, offset_m=cut),
        "timings_s": timings,
    }


def warm_eco(vehicle_ids: list[str] | None = None) -> float:
    """Load (or compile) the eco-velocity and re-planning kernels and build each vehicle's
    cost-surface hulls (a few seconds per vehicle the first time in a process), so that the
    first progress update or eco plan a server answers does not pay for them. Returns the
    time it took [s]."""
    from simcore.cycles import DriveCycle
    from simcore.eco_velocity import eco_road_from_constraints, eco_velocity
    from simcore.problem import TripProblem
    from simcore.replan import charge_depletion_factor, plan_soc_reference
    from simcore.vehicle import list_vehicles, load_vehicle

    t0 = time.perf_counter()
    fs = np.arange(0.0, 400.0 + 1e-9, 2.0)
    road = eco_road_from_constraints(fs, np.full(fs.size, 15.0), [], [], [0.0, 400.0], [0.0, 0.0])
    t = np.arange(61.0)
    v = np.minimum(np.minimum(t, 60.0 - t), 10.0)
    for vid in vehicle_ids if vehicle_ids is not None else list_vehicles():
        veh = load_vehicle(vid)
        pr = TripProblem.create(DriveCycle("warm-up", t, v, np.zeros_like(t)), veh)
        cd = charge_depletion_factor(pr, from_step=10, soc_now=pr.soc_init, tolerance=0.05)
        plan_soc_reference(pr, [0.0, 100.0], cd, from_step=10)
        free = eco_velocity(road, veh, equivalence_factor=cd.equivalence_factor)
        eco_velocity(
            road,
            veh,
            equivalence_factor=cd.equivalence_factor,
            time_budget_s=0.5 * (free.trip_time_s + free.min_time_s),
        )
        tail, _ = road.tail(100.0)
        eco_velocity(
            tail.head(200.0),
            veh,
            equivalence_factor=cd.equivalence_factor,
            start_speed_mps=10.0,
            end_speed_mps=10.0,
        )
    return time.perf_counter() - t0
