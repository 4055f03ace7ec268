"""``phev-planner evaluate``: a plan's strategies on N realized drives of its trip (issue #24)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from app.commands.strategy_flags import add_co2_basis_flags
from app.vocabulary import ROUTE_COSTS


def register(subparsers: Any) -> None:
    from app.commands.plan import latlon

    p = subparsers.add_parser(
        "evaluate",
        help="evaluate a plan on N realized drives: each strategy's CO2 against the DP in hindsight",
        description="Plan a trip as `plan` does (route, grade, predicted velocity, the DP plan), "
        "then draw N realized drives of the same route (signal states, queues, the driver's "
        "launches, braking and cruise speed; simcore/velocity/realize.py) and run each strategy "
        "on each as the vehicle would, with the DP in hindsight as the lower bound. Example: "
        "phev-planner evaluate --thesis-315 --realizations 20 --seed 1",
    )
    p.add_argument("--region", default=None, help="region (default: the one holding the points)")
    p.add_argument("--from", dest="origin", type=latlon, metavar="LAT,LON", help="origin")
    p.add_argument("--to", dest="destination", type=latlon, metavar="LAT,LON", help="destination")
    p.add_argument(
        "--via", type=latlon, action="append", default=[], metavar="LAT,LON", help="waypoint"
    )
    p.add_argument(
        "--thesis-315",
        action="store_true",
        help="the thesis's 315 North trip (4 round trips) unless --from/--to/--round-trips are given",
    )
    p.add_argument("--cost", default="distance", choices=ROUTE_COSTS, help="route cost")
    p.add_argument("--round-trips", type=int, default=None, help="make it N round trips")
    p.add_argument("--no-grade", action="store_true", help="ignore the DEM (grade 0)")
    p.add_argument(
        "--allow-gaps",
        action="store_true",
        help="hold the elevation where the route leaves the DEM",
    )
    p.add_argument("--driver", default="typical", help="driver preset: calm, typical, brisk")
    p.add_argument(
        "--control-step-w", type=float, default=None, help="control resolution [W] (default 1000)"
    )
    p.add_argument("--soc-init", type=float, default=None, help="initial SOC [-]")
    p.add_argument("--soc-min", type=float, default=None, help="lowest SOC [-]")
    p.add_argument(
        "--vehicle", default="challenge_x_phev", metavar="ID_OR_FILE", help="vehicle id or TOML"
    )
    p.add_argument(
        "--grid-co2-g-per-kwh", type=float, default=None, metavar="G", help="grid CO2 [g/kWh]"
    )
    add_co2_basis_flags(p)
    p.add_argument(
        "--realizations", type=int, default=20, metavar="N", help="realized drives (default 20)"
    )
    p.add_argument(
        "--seed", type=int, default=0, metavar="S", help="seed of the realizations (default 0)"
    )
    p.add_argument(
        "--variability-scale",
        type=float,
        default=1.0,
        metavar="K",
        help="scale of every fitted spread (0: each realized drive is the predicted one)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes (default the cores; 0: in this process)",
    )
    p.add_argument(
        "--no-hindsight", action="store_true", help="skip the hindsight DP (faster, no regret)"
    )
    p.add_argument("--json", action="store_true", help="print the whole evaluation as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from app.commands.plan import trip_points
    from app.services.evaluation import evaluate_trip
    from app.services.planner import PlanOptions

    origin, dest, via, region, round_trips = trip_points(args)
    opts = PlanOptions(
        region=region,
        route_cost=args.cost,
        via=via,
        strategies=["ev_cs"],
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
    )
    vehicle = None
    if Path(args.vehicle).suffix == ".toml" or Path(args.vehicle).is_file():
        from simcore.vehicle import load_vehicle

        vehicle = load_vehicle(args.vehicle)

    def log_stage(stage: str, frac: float) -> None:
        if not args.json:
            print(f"[{frac:4.0%}] {stage}", file=sys.stderr, flush=True)

    result = evaluate_trip(
        origin,
        dest,
        opts,
        realizations=args.realizations,
        seed=args.seed,
        variability_scale=args.variability_scale,
        workers=args.workers,
        vehicle=vehicle,
        hindsight=not args.no_hindsight,
        progress=log_stage,
    )
    if args.json:
        print(json.dumps(result))
    else:
        print(format_evaluation(result))
    return 0


def format_evaluation(r: dict[str, Any]) -> str:
    """The evaluation as a table: per strategy the CO2 spread, the end SOC and the regret."""
    from simcore.units import M_PER_KM

    t = r["trip"]
    rmse = r["speed_rmse_mps"]
    lines = [
        f"{r['realizations']} realized drives of {t['region']} "
        f"({t['predicted_distance_m'] / M_PER_KM:.2f} km predicted, {t['driver']} driver), "
        f"seed {r['seed']}, variability x{r['variability_scale']:g}",
        f"speed RMSE against the prediction: mean {sum(rmse) / len(rmse):.2f} m/s",
        "",
        f"{'strategy':<18} {'plan':>7} {'mean':>7} {'sd':>6} {'p5':>7} {'p95':>7} "
        f"{'SOC end':>8} {'regret':>7} {'regret%':>8}   (CO2 g/mi)",
    ]
    rows = list(r["strategies"].items())
    for name, s in rows:
        st = s["stats"]
        c = st["co2_g_per_mi"]
        reg = st.get("regret_g_per_mi")
        share = st.get("regret_share")
        lines.append(
            f"{name:<18} {s['plan']['co2_g_per_mi']:7.1f} {c['mean']:7.1f} {c['sd']:6.1f} "
            f"{c['p5']:7.1f} {c['p95']:7.1f} {st['soc_end']['mean']:8.3f} "
            + (f"{reg['mean']:7.1f} {100 * share['mean']:7.2f}%" if reg else f"{'-':>7} {'-':>8}")
        )
    if "hindsight_dp" in r:
        h = r["hindsight_dp"]["stats"]["co2_g_per_mi"]
        plan_h = r["hindsight_dp"]["plan"] or {}
        lines.append(
            f"{'hindsight DP':<18} {plan_h.get('co2_g_per_mi', float('nan')):7.1f} "
            f"{h['mean']:7.1f} {h['sd']:6.1f} {h['p5']:7.1f} {h['p95']:7.1f}"
        )
    lines.append(f"executor: {r['executor']}, {r['timings_s']['total_s']:.1f} s")
    return "\n".join(lines)
