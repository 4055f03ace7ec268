"""``phev-planner simulate``: one strategy on one drive cycle, as JSON or a readable table."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from typing import TYPE_CHECKING, Any

from app.commands.strategy_flags import (
    add_co2_basis_flags,
    add_lazily,
    add_strategy_flags,
    list_strategy_names,
    strategy_options,
)

if TYPE_CHECKING:
    from simcore.vehicle import Vehicle


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="simulate a power-split strategy on a drive cycle",
        description="Run the backward Challenge X PHEV model with a power-split strategy on a "
        "bundled cycle (see `phev-planner cycles`) or a CSV file (time_s,speed_mps[,grade]).",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--cycle", default="udds", help="bundled cycle or trace name (default udds)")
    src.add_argument(
        "--cycle-file", metavar="F.csv", help="CSV with columns time_s,speed_mps[,grade]"
    )
    p.add_argument("--repeat", type=int, default=1, help="repeat the cycle N times (default 1)")
    p.add_argument(
        "--round-trip",
        action="store_true",
        help="append the cycle reversed (grade sign flipped): zero net elevation",
    )
    p.add_argument("--strategy", default="ev_cs", help="strategy name (default ev_cs)")
    p.add_argument(
        "--vehicle",
        default="challenge_x_phev",
        metavar="PATH_OR_ID",
        help="bundled or stored vehicle id, or a vehicle TOML file (phev-planner vehicles new)",
    )
    p.add_argument(
        "--soc-init", type=float, default=None, help="initial SOC (default the vehicle's 0.95)"
    )
    p.add_argument(
        "--soc-min", type=float, default=None, help="lowest SOC (default the vehicle's 0.25)"
    )
    p.add_argument(
        "--grid-co2-g-per-kwh",
        type=float,
        default=None,
        help="grid CO2 intensity at the wall (default 567 g/kWh, thesis 3.3)",
    )
    p.add_argument(
        "--control-step-w",
        type=float,
        default=None,
        help="control resolution of the power split [W] (default 1000; DP: its own default)",
    )
    add_co2_basis_flags(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--audit",
        action="store_true",
        help="also print the energy audit: where the fuel's and battery's energy went (always "
        "in --json as energy_audit)",
    )
    p.add_argument(
        "--trace",
        metavar="OUT.csv",
        help="write the per-step series (flows, wheel power, each loss, shortfall) to a CSV file",
    )
    add_lazily(p, lambda q: add_strategy_flags(q, exclude=("control_step_w",)))
    add_lazily(p, lambda q: list_strategy_names(q, "strategy"))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from simcore.cycles import load_cycle, load_cycle_csv
    from simcore.problem import InvalidOptionError, TripProblem
    from simcore.simulate import co2_settings
    from simcore.strategies import get_strategy, select_options

    if args.repeat < 1:
        raise InvalidOptionError(f"--repeat must be >= 1, got {args.repeat}")
    cycle = load_cycle_csv(args.cycle_file) if args.cycle_file else load_cycle(args.cycle)
    if args.round_trip:
        cycle = cycle.round_trip()
    if args.repeat > 1:
        cycle = cycle.repeat(args.repeat)
    given = strategy_options(
        args, exclude=("control_step_w",)
    )  # an option this strategy does not take fails, naming its options
    problem_kw: dict[str, Any] = {}
    if args.control_step_w is not None:
        given.update(select_options(args.strategy, {"control_step_w": args.control_step_w}))
        problem_kw["control_step_w"] = args.control_step_w
    strategy = get_strategy(args.strategy, **given)
    problem = TripProblem.create(
        cycle,
        _vehicle(args.vehicle),
        soc_init=args.soc_init,
        soc_min=args.soc_min,
        co2=co2_settings(args.grid_co2_g_per_kwh, args.co2_basis, args.charger_efficiency),
        **problem_kw,
    )
    result = strategy.solve(problem)
    summary = result.summary()
    if result.audit is not None:
        summary["energy_audit"] = result.audit.as_dict()
    if args.trace:
        write_trace(args.trace, result.trace_columns())
        summary["trace_file"] = args.trace
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
    else:
        print(format_summary(summary))
        if args.audit and "energy_audit" in summary:
            from app.commands.audit_format import format_audit

            print()
            print(
                format_audit(
                    summary["energy_audit"], f"{summary['strategy']} on {summary['cycle']}"
                )
            )
    return 0


def _vehicle(arg: str) -> Vehicle:
    """A vehicle TOML file by path, else a bundled or stored vehicle id."""
    from pathlib import Path

    from simcore.vehicle import load_vehicle

    if Path(arg).suffix == ".toml" or Path(arg).is_file():
        return load_vehicle(arg)
    from app.services.user_vehicles import lookup_vehicle

    return lookup_vehicle(arg)


def write_trace(path: str, columns: dict[str, Any]) -> None:
    names = list(columns)
    n = len(columns[names[0]])
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for k in range(n):
            w.writerow([f"{float(columns[c][k]):.6g}" for c in names])


def format_summary(s: dict[str, Any]) -> str:
    from simcore.co2 import basis_caption
    from simcore.units import M_PER_MI

    rows = [
        ("cycle", s["cycle"]),
        ("strategy", s["strategy"]),
        ("distance", f"{s['distance_m'] / 1000:.3f} km ({s['distance_m'] / M_PER_MI:.2f} mi)"),
        ("duration", f"{s['duration_s']:.0f} s"),
        ("fuel", f"{s['fuel_g']:.1f} g ({s['fuel_gal']:.3f} gal B20)"),
        (
            "battery energy",
            f"{s['battery_energy_kwh']:.3f} kWh spent by the cells"
            + (f", {s['grid_energy_kwh']:.3f} kWh at the wall" if s["co2_basis"] == "wall" else ""),
        ),
        ("CO2", f"{s['co2_g']:.0f} g = {s['fuel_co2_g']:.0f} fuel + {s['grid_co2_g']:.0f} grid"),
        ("CO2 per distance", f"{s['co2_g_per_mi']:.1f} g/mi ({s['co2_g_per_km']:.1f} g/km)"),
        (
            "CO2 basis",
            basis_caption(
                s["co2_basis"], s["charger_efficiency"], s["grid_co2_g_per_kwh"]
            ).removeprefix("CO2 basis: "),
        ),
        (
            "SOC",
            f"{s['soc_initial']:.3f} -> {s['soc_final']:.3f} (MSE vs linear ref {s['soc_ref_mse']:.2e})",
        ),
        ("engine starts", f"{s['engine_starts']}"),
        (
            "SOC floor",
            "held"
            if not s.get("soc_floor_violation_steps")
            else f"BELOW soc_min at {s['soc_floor_violation_steps']} samples, by up to "
            f"{s['soc_floor_violation_depth']:.2e}",
        ),
        (
            "trace followed",
            "yes"
            if s["shortfall_steps"] == 0
            else f"no: {s['shortfall_steps']} steps short, {s['shortfall_energy_j'] / 1000:.1f} kJ missing",
        ),
        ("compute time", f"{s['compute_time_s'] * 1000:.1f} ms"),
    ]
    if "trace_file" in s:
        rows.append(("trace", s["trace_file"]))
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run(argparse.Namespace()))
