"""``phev-planner plan``: route -> grade -> predicted velocity -> strategies -> CO2."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Callable, Iterator
from typing import Any

from app.commands.strategy_flags import (
    add_co2_basis_flags,
    add_lazily,
    add_strategy_flags,
    list_strategy_names,
    strategy_options,
)
from app.vocabulary import DEFAULT_STRATEGIES, ROUTE_COSTS


def latlon(text: str) -> tuple[float, float]:
    try:
        lat, lon = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LAT,LON in degrees, got {text!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"latitude/longitude out of range: {text!r}")
    return lat, lon


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "plan",
        help="plan a trip: route, grade, predicted velocity, power-split strategies, CO2",
        description="Plan a trip on a bundled region: route (distance, time or co2 cost), DEM "
        "grade, a predicted 1 Hz velocity, then each strategy's charge-depletion plan and CO2. "
        "Example (the thesis's 315 North route, 4 round trips): phev-planner plan --thesis-315",
    )
    p.add_argument(
        "--region",
        default=None,
        help="region (bundled: columbus, portland, andorra; yours: phev-planner regions list); "
        "default: the region holding the points",
    )
    p.add_argument("--from", dest="origin", type=latlon, metavar="LAT,LON", help="origin")
    p.add_argument("--to", dest="destination", type=latlon, metavar="LAT,LON", help="destination")
    p.add_argument(
        "--via",
        type=latlon,
        action="append",
        default=[],
        metavar="LAT,LON",
        help="waypoint (repeatable)",
    )
    p.add_argument(
        "--thesis-315",
        action="store_true",
        help="the thesis's 315 North trip (Kinnear Rd -> Kenny Rd -> Ackerman Rd -> SR 315 "
        "-> North Broadway, 4 round trips) unless --from/--to/--round-trips are given",
    )
    p.add_argument("--cost", default="distance", choices=ROUTE_COSTS, help="route cost")
    p.add_argument(
        "--strategies",
        default=",".join(DEFAULT_STRATEGIES),
        help="comma-separated strategy names",
    )
    p.add_argument(
        "--round-trips",
        type=int,
        default=None,
        help="make it N round trips (velocity and grade reversed)",
    )
    p.add_argument("--no-grade", action="store_true", help="ignore the DEM (grade 0)")
    p.add_argument(
        "--allow-gaps",
        action="store_true",
        help="where the route leaves the DEM, hold the nearest valid elevation (the plan reports "
        "the length without DEM) instead of failing",
    )
    p.add_argument("--driver", default="typical", help="driver preset: calm, typical, brisk")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the velocity model's signal rule and of the preview noise",
    )
    p.add_argument(
        "--control-step-w",
        type=float,
        default=None,
        help="control resolution of the power split [W] (default 1000)",
    )
    p.add_argument(
        "--soc-init", type=float, default=None, help="initial SOC [-] (default the vehicle's)"
    )
    p.add_argument(
        "--soc-min", type=float, default=None, help="lowest SOC [-] (default the vehicle's)"
    )
    p.add_argument(
        "--vehicle",
        default="challenge_x_phev",
        metavar="ID_OR_FILE",
        help="bundled or stored vehicle id, or a vehicle TOML file (phev-planner vehicles new)",
    )
    p.add_argument(
        "--grid-co2-g-per-kwh",
        type=float,
        default=None,
        metavar="G",
        help="grid CO2 intensity [g/kWh] of the battery energy (default 567 g/kWh, thesis 3.3)",
    )
    add_co2_basis_flags(p)
    p.add_argument(
        "--compare-routes",
        action="store_true",
        help="also show the CO2 of the distance, time and co2 routes side by side",
    )
    p.add_argument(
        "--full-velocity",
        action="store_true",
        help="include the full 1 Hz velocity (predicted, and eco with --eco) in --json",
    )
    p.add_argument(
        "--eco",
        action="store_true",
        help="also plan the CO2-optimal (eco-driving) velocity and run every strategy on it",
    )
    p.add_argument(
        "--time-slack",
        type=float,
        default=None,
        metavar="FRACTION",
        help="with --eco: arrive no later than the predicted drive x (1 + FRACTION); default 0",
    )
    p.add_argument("--json", action="store_true", help="print the whole Plan as JSON")
    p.add_argument(
        "--audit",
        action="store_true",
        help="also print each strategy's energy audit (always in --json, strategies.*.energy_audit)",
    )
    add_lazily(p, lambda q: add_strategy_flags(q, exclude=("seed", "control_step_w")))
    add_lazily(p, lambda q: list_strategy_names(q, "strategies"))
    p.set_defaults(func=run)


def trip_points(args: argparse.Namespace) -> tuple[Any, Any, Any, str, int | None]:
    """Origin, destination, via points, region and round trips of a trip command's arguments
    (``--thesis-315`` fills what is not given; the region is the one holding the points)."""
    from app.services.planner import PlanOptionError
    from app.services.presets import THESIS_315_NORTH

    origin, dest, via, region, round_trips = (
        args.origin,
        args.destination,
        args.via,
        args.region,
        args.round_trips,
    )
    if args.thesis_315:
        t = THESIS_315_NORTH
        origin = origin or t["origin"]
        dest = dest or t["destination"]
        via = via or list(t["via"])
        region = t["region"]
        round_trips = round_trips if round_trips is not None else t["round_trips"]
    if origin is None or dest is None:
        raise PlanOptionError("give --from LAT,LON and --to LAT,LON (or --thesis-315)")
    if region is None:
        from gis.regions import region_for_points

        region = region_for_points([origin, dest, *(via or [])])
    return origin, dest, via, region, round_trips


def run(args: argparse.Namespace) -> int:
    from app.services.planner import PlanOptionError, PlanOptions, plan

    origin, dest, via, region, round_trips = trip_points(args)
    opts = PlanOptions(
        region=region,
        route_cost=args.cost,
        via=via,
        strategies=[s.strip() for s in args.strategies.split(",") if s.strip()],
        seed=args.seed,
        control_step_w=args.control_step_w,
        soc_init=args.soc_init,
        soc_min=args.soc_min,
        vehicle=args.vehicle,
        grid_co2_g_per_kwh=args.grid_co2_g_per_kwh,
        co2_basis=args.co2_basis,
        charger_efficiency=args.charger_efficiency,
        round_trips=round_trips,
        use_grade=not args.no_grade,
        allow_gaps=args.allow_gaps,
        driver=args.driver,
        compare_routes=args.compare_routes,
        full_velocity=args.full_velocity,
        strategy_options=strategy_options(args, exclude=("seed", "control_step_w")),
        eco_time_slack=(0.0 if args.time_slack is None else args.time_slack) if args.eco else None,
    )
    from pathlib import Path

    vehicle = None
    if Path(args.vehicle).suffix == ".toml" or Path(args.vehicle).is_file():
        from simcore.vehicle import load_vehicle

        vehicle = load_vehicle(args.vehicle)
    if args.time_slack is not None and not args.eco:
        raise PlanOptionError("--time-slack needs --eco")
    if sys.stderr.isatty():
        with stage_bar() as progress:
            result = plan(origin, dest, opts, progress=progress, vehicle=vehicle).to_dict()
    else:

        def log_stage(stage: str, frac: float) -> None:
            if not args.json:  # a log (pipe or file) gets one line per stage
                print(f"[{frac:4.0%}] {stage}", file=sys.stderr, flush=True)

        result = plan(origin, dest, opts, progress=log_stage, vehicle=vehicle).to_dict()
    result.pop("traces", None)  # the compact per-step store of the API's trace.csv
    _print(result, as_json=args.json, audit=args.audit)
    return 0


def _print(result: dict[str, Any], *, as_json: bool, audit: bool) -> None:
    """The plan as JSON or as the table, and each strategy's energy audit when asked."""
    if as_json:
        print(json.dumps(result))
        return
    print(format_plan(result))
    if audit:
        from app.commands.audit_format import format_audit

        for name, s in result["strategies"].items():
            if s.get("energy_audit"):
                print()
                print(format_audit(s["energy_audit"], name))


@contextlib.contextmanager
def stage_bar() -> Iterator[Callable[[str, float], None]]:
    """A rich progress bar on stderr for the plan's stages; yields the ``progress`` callback.

    Transient: it disappears when the plan is done, leaving the table (or JSON) alone.
    """
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn

    bar = Progress(
        TextColumn("plan"),
        BarColumn(),
        TaskProgressColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
    )
    task = bar.add_task("route", total=1.0)

    def progress(stage: str, frac: float) -> None:
        bar.update(task, completed=frac, description=stage)

    with bar:
        yield progress


def format_plan(p: dict[str, Any]) -> str:
    from simcore.units import M_PER_MI, MPS_PER_MPH

    r, e, v, trip = p["route"], p["elevation"], p["velocity"], p["trip"]
    roads = " -> ".join(
        dict.fromkeys(i["name"] or i.get("ref") or "(unnamed)" for i in r["itinerary"])
    )
    lines = [
        f"region      {p['region']}   route cost: {r['cost']}",
        f"route       {r['length_m'] / 1000:.2f} km one way, about {r.get('eta_s', r['free_flow_time_s']) / 60:.1f} min "
        f"(free-flow {r['free_flow_time_s'] / 60:.1f})",
        f"roads       {roads}",
        f"grade       source {e['grade_source']}, ascent {e['ascent_m']:.0f} m, descent {e['descent_m']:.0f} m"
        + (
            (
                "; the whole route lies outside the DEM: flat (grade 0)"
                if e["grade_source"] == "none"
                else f"; {e['length_without_dem_m']:.0f} m without DEM (elevation held)"
            )
            if e.get("length_without_dem_m")
            else ""
        ),
        f"trip        {trip['distance_m'] / 1000:.2f} km ({trip['distance_mi']:.2f} mi), {trip['duration_s'] / 60:.1f} min"
        + (f", {trip['round_trips']} round trips" if trip["round_trips"] else ""),
        f"velocity    average moving speed {v['statistics']['average_moving_speed_mps'] / MPS_PER_MPH:.1f} mph, "
        f"{v['statistics']['stops']:.0f} stops, idle {100 * v['statistics']['idle_share']:.0f} %",
        "",
        f"{'strategy':<15}{'CO2 g/mi':>10}{'CO2 kg':>9}{'fuel gal':>10}{'grid kWh':>10}{'SOC end':>9}{'SOC MSE':>10}"
        f"{'starts':>8}{'time s':>8}",
    ]
    for name, s in p["strategies"].items():
        lines.append(
            f"{name:<15}{s['co2_g_per_mi']:>10.1f}{s['co2_g'] / 1000:>9.2f}{s['fuel_gal']:>10.3f}"
            f"{s['grid_energy_kwh']:>10.2f}{s['soc_final']:>9.3f}{s['soc_ref_mse']:>10.2e}"
            f"{s.get('engine_starts', 0):>8d}{p['timings_s']['strategy:' + name]:>8.2f}"
        )
        if s.get("soc_floor_violation_steps"):
            lines.append(
                f"  {name}: SOC below the floor at {s['soc_floor_violation_steps']} samples"
            )
    if p.get("co2"):
        lines.append(p["co2"]["caption"])
    if p.get("charge_depletion"):
        cd = p["charge_depletion"]
        lines.append(cd["note"])
        if cd.get("equivalence_factor") is not None:
            lines.append(
                f"equivalence factor of the DP plan (its co-state): s = {cd['equivalence_factor']:.3f}"
            )
    if p.get("eco"):
        lines += ["", *format_eco(p)]
    if p.get("route_comparison"):
        lines += [
            "",
            f"{'route by':<10}{'length km':>10}{'time min':>10}{'CO2 g/mi':>10}  (strategy {p['route_comparison'][0]['strategy']})",
        ]
        for row in p["route_comparison"]:
            lines.append(
                f"{row['route_cost']:<10}{row['length_m'] / 1000:>10.2f}{row['duration_s'] / 60:>10.1f}"
                f"{row['co2_g'] / (row['length_m'] * (2 * (trip['round_trips'] or 0.5)) / M_PER_MI):>10.1f}"
            )
    if p.get("preset"):
        lines += ["", f"preset: {p['preset']['note']}"]
    lines += ["", p["attribution"]]
    return "\n".join(lines)


def format_eco(p: dict[str, Any]) -> list[str]:
    """The eco-driving lines of the plan's text output."""
    eco = p["eco"]
    lines = [
        f"eco         velocity planned within {eco['time_budget_s'] / 60:.1f} min (predicted "
        f"{eco['predicted_time_s'] / 60:.1f} min x (1 + {eco['time_slack']:g})): arrives in "
        f"{eco['eco_time_s'] / 60:.1f} min; equivalence factor {eco['equivalence_factor']:.3f} "
        f"({eco['equivalence_factor_source'].split(':')[0]})",
        f"{'strategy':<15}{'CO2 g/mi':>10}{'predicted':>11}{'saved g':>9}{'saved %':>9}{'SOC end':>9}",
    ]
    for name, s in eco["strategies"].items():
        sv = eco["co2_saved"].get(name, {})
        pred = p["strategies"].get(name, {}).get("co2_g_per_mi")
        lines.append(
            f"{name:<15}{s['co2_g_per_mi']:>10.1f}{(pred or float('nan')):>11.1f}"
            f"{sv.get('co2_g', float('nan')):>9.0f}{sv.get('percent', float('nan')):>9.1f}"
            f"{s['soc_final']:>9.3f}"
        )
    return lines
