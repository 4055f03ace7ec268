"""``phev-planner replan``: re-plan a stored plan from the vehicle's position and SOC."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from app.errors import UserError


def register(subparsers: Any) -> None:
    from app.commands.plan import latlon

    p = subparsers.add_parser(
        "replan",
        help="re-plan a stored plan from where the vehicle is: rest of the route, SOC reference, factor, eco velocity",
        description="Re-plan a plan stored by the API (the same store, PHEV_STORE_PATH) from the vehicle's "
        "position and SOC, as POST /v1/plans/{id}/progress does, and store it as the plan's next revision. "
        "Example: phev-planner replan 3f2a9c0d1e2b4a5c --at 40.0114,-83.0364 --soc 0.6",
    )
    p.add_argument("plan_id", metavar="PLAN_ID", help="id of a stored plan (from POST /v1/plans)")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--at", type=latlon, metavar="LAT,LON", help="where the vehicle is")
    where.add_argument(
        "--distance-m", type=float, metavar="M", help="or how far along the trip it is [m]"
    )
    p.add_argument("--soc", type=float, required=True, help="battery SOC now [-], e.g. 0.6")
    p.add_argument(
        "--time-s",
        type=float,
        default=None,
        help="time since the trip started [s] (default: on the plan's eco schedule)",
    )
    p.add_argument(
        "--speed-mps",
        type=float,
        default=None,
        help="speed now [m/s] (default: the plan's eco speed)",
    )
    p.add_argument(
        "--horizon-m",
        type=float,
        default=5000.0,
        help="re-plan the eco velocity this far ahead [m]",
    )
    p.add_argument(
        "--store",
        default=None,
        metavar="PATH",
        help="SQLite store file (default PHEV_DATABASE_URL or PHEV_STORE_PATH)",
    )
    p.add_argument("--json", action="store_true", help="print the whole revision as JSON")
    p.set_defaults(func=run)


class ReplanError(UserError):
    """A bad replan request (unknown plan, SOC out of range)."""


def run(args: argparse.Namespace) -> int:
    from app.services.replan import plan_context, progress
    from app.settings import Settings
    from app.store import Store

    settings = Settings() if args.store is None else Settings(store_path=args.store)
    store = Store(settings.store_target)
    stored = store.get_plan(args.plan_id)
    if stored is None:
        raise ReplanError(
            f"no plan with id {args.plan_id!r} in {settings.store_target}; create one with POST /v1/plans"
        )
    if not 0 <= args.soc <= 1:
        raise ReplanError(f"--soc must lie in [0, 1], got {args.soc}")
    if args.time_s is not None and not args.time_s >= 0:
        raise ReplanError(f"--time-s is the time since the trip started, >= 0 s; got {args.time_s}")
    if args.distance_m is not None and not args.distance_m >= 0:
        raise ReplanError(
            f"--distance-m is the distance driven along the trip, >= 0 m; got {args.distance_m}"
        )
    created, plan = stored
    print("[replan] loading the plan's route and velocity", file=sys.stderr, flush=True)
    ctx = plan_context(args.plan_id, plan, created)
    last = store.last_revision(args.plan_id)
    lat, lon = args.at if args.at else (None, None)
    rev = progress(
        ctx,
        soc=args.soc,
        time_s=args.time_s,
        lat_deg=lat,
        lon_deg=lon,
        distance_m=args.distance_m,
        speed_mps=args.speed_mps,
        horizon_m=args.horizon_m,
        previous=last,
    )
    request = {
        "lat_deg": lat,
        "lon_deg": lon,
        "distance_m": args.distance_m,
        "soc": args.soc,
        "time_s": args.time_s,
        "speed_mps": args.speed_mps,
        "horizon_m": args.horizon_m,
    }
    from app.store.revisions_compact import compact_revision

    n, _ = store.add_revision(args.plan_id, request, compact_revision(rev))  # as the API stores it
    if args.json:
        print(json.dumps({"plan_id": args.plan_id, "revision": n, **rev}))
        return 0
    pos, eco = rev["position"], rev["eco_ahead"]
    if rev.get("status") == "arrived":
        sched = rev["schedule"]
        print(f"revision    {n} of plan {args.plan_id}")
        print(
            f"arrived     at the destination, {sched['late_s']:+.0f} s against the plan's eco "
            f"schedule, SOC {rev['soc']:.3f}"
        )
        return 0
    where = (
        "off the route: re-routed to rejoin the trip"
        if rev["rerouted"]
        else f"{pos['distance_m'] / 1000:.2f} km along the trip ({pos['off_route_m']:.0f} m from the route)"
    )
    sched = rev["schedule"]
    late = (
        ""
        if sched["late_s"] is None
        else f", {sched['late_s']:+.0f} s against the plan's eco schedule"
    )
    print(f"revision    {n} of plan {args.plan_id}")
    print(f"position    {where}")
    print(
        f"rest        {rev['rest']['distance_m'] / 1000:.2f} km, {sched['time_left_s'] / 60:.1f} min left{late}"
    )
    print(
        f"SOC ref     {rev['soc']:.3f} now -> {rev['soc_reference']['soc'][-1]:.3f} at the end "
        f"({rev['soc_reference']['slope_per_km']:.4f} per km)"
    )
    print(
        f"factor      {rev['equivalence_factor']:.3f}"
        + (
            " (within the all-electric range: CO2 parity)"
            if rev["within_all_electric_range"]
            else ""
        )
    )
    speeds = eco["speed_mps"]
    print(
        f"eco ahead   {(eco['distance_m'][-1] - eco['distance_m'][0]) / 1000:.2f} km in {eco['trip_time_s'] / 60:.1f} "
        f"min, speed {min(speeds):.1f}-{max(speeds):.1f} m/s"
        + ("" if eco["time_budget_met"] else " (fastest: the schedule cannot be kept)")
    )
    return 0
