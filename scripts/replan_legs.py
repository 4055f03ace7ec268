"""The 315 North plan driven in 10 legs against the single-plan runs and DP (issue 14 item 4).

Prints, with the vehicle's engine start cost (``--free-starts``: every start free): the
charge-depletion factor s0 and its constant-factor ECMS run (the plan), DP and its co-state
factor, A-ECMS over the whole trip from s0 on three references (eq. 4.6, the re-plan's capped
reference from the start, the plan's own SOC), and the 10-leg drive of
``tests/app/test_replan.py::test_ten_legs_land_at_the_floor_with_the_plans_co2``. The drive's
starts are counted over the legs joined (:func:`simcore.problem.engine_start_steps`), so an
engine running across a leg boundary is not started again.

    PYTHONPATH=$PWD .venv/bin/python scripts/replan_legs.py [--no-dp] [--free-starts]
"""

from __future__ import annotations

import sys

import numpy as np

from app.services import replan as R
from app.services.planner import PlanOptions, plan
from app.services.presets import THESIS_315_NORTH as T
from simcore.co2 import trip_co2
from simcore.cycles import DriveCycle
from simcore.problem import TripProblem, engine_start_steps
from simcore.replan import charge_depletion_factor, reachable_soc_reference, with_soc_reference
from simcore.strategies import get_strategy
from simcore.strategies._kernels import start_fuel_g

FLOOR = 0.25


def fuel_g(res, n: int | None = None) -> float:
    """Fuel of a run's first ``n`` steps (all by default), the starts' fuel with it [g]."""
    s = res.steps
    return float(np.sum(s["fuel_rate_g_s"][:n] * s["dt_s"][:n] + s["engine_start_fuel_g"][:n]))


def line(name: str, res) -> None:
    """One result row: final SOC, fuel, CO2, starts."""
    print(
        f"{name:36s} soc_final {res.soc_final:.4f}  fuel {fuel_g(res):6.1f} g"
        f"  co2 {res.co2.co2_g:7.1f} g  starts {res.engine_starts}"
    )


def main(argv: list[str]) -> int:
    """Print the comparison (module docstring)."""
    opts = PlanOptions(
        region=T["region"], via=list(T["via"]), round_trips=T["round_trips"], strategies=["aecms"]
    )
    ctx = R.plan_context("thesis-315", plan(T["origin"], T["destination"], opts).to_dict())
    pr, cycle, veh = ctx.problem, ctx.cycle, ctx.vehicle
    start = {"engine_start_fuel_g": 0.0} if "--free-starts" in argv else {}
    start_g = start_fuel_g(pr, start.get("engine_start_fuel_g"))
    d = cycle.distance_m
    cd = charge_depletion_factor(pr)
    s0 = cd.equivalence_factor
    print(
        f"trip {pr.trip_distance_m / 1609.344:.1f} mi, floor {FLOOR}, start {start_g:.3f} g,"
        f" s0 {s0:.4f} (factor search: soc_final {cd.soc_final:.4f}, {cd.runs} runs)"
    )
    plan_run = get_strategy("ecms", equivalence_factor=s0, penalty=False, **start).solve(pr)
    line("plan: ECMS at s0 (no penalty)", plan_run)
    if "--no-dp" not in argv:
        dp = get_strategy("dp", **start).solve(pr)
        line(f"DP (co-state factor {dp.extras['equivalence_factor']:.4f})", dp)
    line("A-ECMS s0, eq. 4.6", get_strategy("aecms", equivalence_factor=s0, **start).solve(pr))
    capped = reachable_soc_reference(pr, d, from_step=0, soc_now=pr.soc_init)
    aecms = get_strategy("aecms", equivalence_factor=s0, **start)
    line("A-ECMS s0, capped eq. 4.6", aecms.solve(with_soc_reference(pr, d, capped)))
    line("A-ECMS s0, the plan's own SOC", aecms.solve(with_soc_reference(pr, d, plan_run.soc)))
    total = float(d[-1])
    bounds = [int(np.searchsorted(d, total * i / 10)) for i in range(10)] + [d.size - 1]
    soc, rate, kind, drag = pr.soc_init, [], [], []
    for leg in range(10):
        k0, k1 = bounds[leg], bounds[leg + 1]
        rev = R.progress(
            ctx,
            distance_m=float(d[k0]) * ctx.road.length_m / total,
            soc=soc,
            time_s=float(cycle.time_s[k0]),
        )
        rest = DriveCycle(
            "rest", cycle.time_s[k0:] - cycle.time_s[k0], cycle.speed_mps[k0:], cycle.grade[k0:]
        )
        prr = TripProblem.create(rest, veh, soc_init=soc, soc_min=FLOOR)
        ref_d = np.asarray(rev["soc_reference"]["distance_m"]) - rev["position"]["distance_m"]
        ref_d = ref_d * prr.trip_distance_m / ref_d[-1]
        res = get_strategy("aecms", equivalence_factor=rev["equivalence_factor"], **start).solve(
            with_soc_reference(prr, ref_d, np.asarray(rev["soc_reference"]["soc"]))
        )
        n = k1 - k0
        rate.append(res.steps["fuel_rate_g_s"][:n])
        kind.append(res.steps["kind"][:n])
        drag.append(res.steps["engine_drag_w"][:n] > 0.0)
        print(
            f"  leg {leg}: s {rev['equivalence_factor']:.3f}  soc {soc:.4f} -> {res.soc[n]:.4f}"
            f"  fuel {fuel_g(res, n):5.1f} g (starts in the leg's run: "
            f"{int(np.count_nonzero(res.steps['engine_start_fuel_g'][:n] > 0))})"
        )
        soc = float(res.soc[n])
    fuel_rate = np.concatenate(rate)
    starts = int(
        np.count_nonzero(engine_start_steps(fuel_rate, np.concatenate(kind), np.concatenate(drag)))
    )
    fuel = float(np.sum(fuel_rate * pr.steps.dt_s)) + start_g * starts
    co2 = trip_co2(
        veh,
        fuel_g=fuel,
        soc_initial=pr.soc_init,
        soc_final=soc,
        distance_m=pr.trip_distance_m,
        grid_co2_g_per_kwh=pr.grid_co2_g_per_kwh,
    ).co2_g
    print(
        f"{'10 legs (re-planned A-ECMS)':36s} soc_final {soc:.4f}  fuel {fuel:6.1f} g"
        f"  co2 {co2:7.1f} g  starts {starts}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
