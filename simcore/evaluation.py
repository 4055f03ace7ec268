r"""What a plan is worth when the drive differs from the prediction (issue #24 item 2).

A plan is made on the *predicted* drive of a route; the vehicle then drives a *realized* one
(:mod:`simcore.velocity.realize`). :func:`make_plan` does the cloud's part once, on the
prediction; :func:`evaluate_realization` runs every strategy on one realized drive as the
vehicle would, with only what the plan handed it, and the DP in hindsight on that drive.

Strategies (the keys of the result):

* ``ev_cs`` -- the rule-based baseline; needs no plan.
* ``aecms_linear`` -- A-ECMS on eq. 4.6, linear in distance to the floor over the route's
  length (the vehicle knows the route). Every A-ECMS here runs the strategy's default
  feedback law (since #23 item 3: proportional, kp 40), so the references are compared under
  one law; ``reproduce``'s thesis studies keep eq. 4.7 at kp 2.
* ``aecms_energy`` -- A-ECMS on the ``energy`` reference of the *predicted* drive
  (:mod:`simcore.strategies._reference`), handed by distance.
* ``aecms_dp`` -- A-ECMS on the DP plan's SOC path on the predicted drive, handed by distance
  (:func:`simcore.replan.with_soc_reference`): what the cloud planner hands the vehicle.
* ``aecms_preview_dp`` -- finite-horizon A-ECMS (60 s) on the same DP reference, its preview
  taken from the prediction, not from the realized future: the predicted speed at the same
  time since departure (the plan's schedule; after the predicted arrival the preview stands).
* ``ecms_dp_factor`` -- constant-factor ECMS (no penalty) at the DP plan's equivalence factor
  (its co-state at the start, :func:`simcore.strategies.dp.costate_equivalence_factor`; a
  negative co-state, on a trip within the all-electric range, is clipped to 0).
* ``aecms_replan`` -- the vehicle re-plans every :data:`REPLAN_EVERY_M` (4 km): from where it
  is (its distance along the route, matched to the predicted drive in proportion to the
  route's length) and its SOC, the cloud solves the charge-depletion factor of the rest of the
  *predicted* drive (:func:`simcore.replan.charge_depletion_factor`) and hands its SOC path
  (:func:`simcore.replan.plan_soc_reference`) and factor; the vehicle drives A-ECMS on them
  until the next re-plan (the legs joined as ``scripts/replan_legs.py`` joins them: the SOC
  carried over, engine starts counted over the joined steps).

The lower bound ``hindsight_dp`` is the DP on the realized drive with its end free (priced by
the grid term, ``terminal="free"``): every strategy above is a control sequence on the same
drive, within the same SOC window, priced the same way (fuel CO2 plus the grid CO2 of the
battery energy spent), so the DP's optimum over all end SOCs bounds each of them -- up to the
DP's own grid error, which the converged DP states (``hindsight_dp_convergence``).
Regret = strategy CO2 minus the hindsight DP's, per realized drive [g/mi].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from simcore.cycles import DriveCycle
from simcore.problem import StrategyResult, TripProblem
from simcore.vehicle import Vehicle

__all__ = [
    "EVALUATED_STRATEGIES",
    "EvaluationPlan",
    "evaluate_cycle",
    "evaluate_realization",
    "make_plan",
    "preview_on_schedule",
    "speed_on_distance_grid",
    "speed_rmse_mps",
    "summarize",
]

#: The strategies run on each realized drive (module notes), in report order.
EVALUATED_STRATEGIES: tuple[str, ...] = (
    "ev_cs",
    "aecms_linear",
    "aecms_energy",
    "aecms_dp",
    "aecms_preview_dp",
    "ecms_dp_factor",
    "aecms_replan",
)

#: How often the vehicle re-plans in ``aecms_replan`` [m] ("every few km", issue #24).
REPLAN_EVERY_M = 4000.0

#: Common distance grid of the speed comparison [m].
RMSE_GRID_M = 10.0


@dataclass(frozen=True)
class EvaluationPlan:
    """The cloud's plan on the predicted drive: what the vehicle is handed.

    ``predicted`` the predicted cycle; ``problem_kwargs`` the keywords of
    :meth:`TripProblem.create` (SOC window, CO2 settings, control step); the energy and DP
    references by distance along the predicted drive [m] -> SOC [-]; ``dp_equivalence_factor``
    the DP plan's co-state factor [-]; ``dp_options`` / ``hindsight_options`` the DP options of
    the plan and of the hindsight bound.
    """

    predicted: DriveCycle
    vehicle: Vehicle
    problem_kwargs: dict[str, Any]
    energy_ref_distance_m: np.ndarray
    energy_ref_soc: np.ndarray
    dp_ref_distance_m: np.ndarray
    dp_ref_soc: np.ndarray
    dp_equivalence_factor: float
    dp_co2_g_per_mi: float
    hindsight_options: dict[str, Any] = field(default_factory=dict)

    def problem(self, cycle: DriveCycle) -> TripProblem:
        """Return the trip problem of a drive with the plan's SOC window and CO2 settings."""
        return TripProblem.create(cycle, self.vehicle, **self.problem_kwargs)


def _by_distance(cycle: DriveCycle, soc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return an SOC path per sample as a curve of distance (the last sample of each)."""
    d = np.asarray(cycle.distance_m, dtype=float)
    keep = np.concatenate((np.diff(d) > 0.0, [True]))
    return d[keep].copy(), np.asarray(soc, dtype=float)[keep].copy()


def make_plan(
    predicted: DriveCycle,
    vehicle: Vehicle,
    problem_kwargs: dict[str, Any] | None = None,
    *,
    dp_options: dict[str, Any] | None = None,
    hindsight_options: dict[str, Any] | None = None,
) -> EvaluationPlan:
    """Make the plan on the predicted drive.

    The DP plan, its SOC path and equivalence factor, and the energy reference (module notes).
    """
    from simcore.strategies import get_strategy
    from simcore.strategies._kernels import start_fuel_g
    from simcore.strategies._reference import soc_reference_by_sample

    kw = dict(problem_kwargs or {})
    prob = TripProblem.create(predicted, vehicle, **kw)
    dp = get_strategy("dp", **(dp_options or {})).solve(prob)
    e_ref = soc_reference_by_sample(prob, "energy", start_fuel_g(prob, None))
    ed, es = _by_distance(predicted, e_ref)
    dd, ds = _by_distance(predicted, dp.soc)
    return EvaluationPlan(
        predicted=predicted,
        vehicle=vehicle,
        problem_kwargs=kw,
        energy_ref_distance_m=ed,
        energy_ref_soc=es,
        dp_ref_distance_m=dd,
        dp_ref_soc=ds,
        dp_equivalence_factor=float(dp.extras["equivalence_factor"]),
        dp_co2_g_per_mi=float(dp.co2.co2_g_per_mi),
        hindsight_options={"terminal": "free", **(hindsight_options or {})},
    )


def preview_on_schedule(predicted: DriveCycle, driven: DriveCycle) -> DriveCycle:
    """Return the prediction on the driven cycle's time base.

    The predicted speed and grade at the same time since departure, standing (speed 0, last
    grade) after the predicted arrival.
    """
    n = driven.time_s.size
    m = min(n, predicted.time_s.size)
    v = np.zeros(n)
    g = np.full(n, float(predicted.grade[-1]))
    v[:m] = predicted.speed_mps[:m]
    g[:m] = predicted.grade[:m]
    if not np.allclose(
        predicted.time_s[:m] - predicted.time_s[0], driven.time_s[:m] - driven.time_s[0]
    ):
        raise ValueError("the preview needs both cycles at the same time step")
    return DriveCycle(f"{predicted.name} on schedule", driven.time_s, v, g)


def _referenced(
    problem: TripProblem, d: np.ndarray, soc: np.ndarray, length_m: float
) -> TripProblem:
    """``problem`` with a reference handed by distance, scaled to this drive's length."""
    from simcore.replan import with_soc_reference

    scale = problem.trip_distance_m / length_m if length_m > 0 else 1.0
    return with_soc_reference(problem, d * scale, soc)


def _run(
    name: str, plan: EvaluationPlan, problem: TripProblem, cycle: DriveCycle
) -> StrategyResult | _Joined:
    from simcore.strategies import get_strategy

    length = float(plan.predicted.distance_m[-1])
    if name == "ev_cs":
        return get_strategy("ev_cs").solve(problem)
    if name == "aecms_linear":
        return get_strategy("aecms", soc_reference="linear").solve(problem)
    if name == "aecms_energy":
        p = _referenced(problem, plan.energy_ref_distance_m, plan.energy_ref_soc, length)
        return get_strategy("aecms", soc_reference="energy").solve(p)
    if name == "aecms_dp":
        p = _referenced(problem, plan.dp_ref_distance_m, plan.dp_ref_soc, length)
        return get_strategy("aecms", soc_reference="dp").solve(p)
    if name == "aecms_preview_dp":
        p = _referenced(problem, plan.dp_ref_distance_m, plan.dp_ref_soc, length)
        prev = preview_on_schedule(plan.predicted, cycle)
        return get_strategy("aecms_preview", soc_reference="dp", preview_cycle=prev).solve(p)
    if name == "aecms_replan":
        return _replanned(plan, problem)
    if name == "ecms_dp_factor":
        # a negative co-state (a trip within the all-electric range: battery energy is worth
        # nothing at the margin) is clipped to 0, the ECMS factor's lower bound
        s0 = max(0.0, plan.dp_equivalence_factor)
        return get_strategy("ecms", equivalence_factor=s0, penalty=False).solve(problem)
    raise ValueError(
        f"unknown evaluated strategy {name!r}; known: {', '.join(EVALUATED_STRATEGIES)}"
    )


@dataclass(frozen=True)
class _Joined:
    """The headline of a drive made of re-planned legs (what :func:`evaluate_cycle` reads)."""

    co2: Any
    soc_final: float
    engine_starts: int
    soc_floor_violation_steps: int


def _replanned(plan: EvaluationPlan, problem: TripProblem) -> _Joined:
    """A-ECMS re-planned every :data:`REPLAN_EVERY_M` on the predicted drive (module notes)."""
    from simcore.co2 import trip_co2
    from simcore.problem import engine_start_steps
    from simcore.replan import charge_depletion_factor, plan_soc_reference, with_soc_reference
    from simcore.strategies import get_strategy
    from simcore.strategies._kernels import start_fuel_g

    pred = plan.problem(plan.predicted)
    d_pred = np.asarray(plan.predicted.distance_m, dtype=float)
    cyc = problem.cycle
    d = np.asarray(cyc.distance_m, dtype=float)
    total, total_pred = float(d[-1]), float(d_pred[-1])
    legs = max(1, int(round(total / REPLAN_EVERY_M)))
    bounds = [int(np.searchsorted(d, total * i / legs)) for i in range(legs)] + [d.size - 1]
    start_g = start_fuel_g(problem, None)
    soc, guess = problem.soc_init, max(0.0, plan.dp_equivalence_factor)
    rate, kind, drag, low = [], [], [], 0
    for leg in range(legs):
        k0, k1 = bounds[leg], bounds[leg + 1]
        if k1 <= k0:
            continue
        d_now_pred = float(d[k0]) * total_pred / total
        kp = min(int(np.searchsorted(d_pred, d_now_pred)), d_pred.size - 2)
        cd = charge_depletion_factor(pred, from_step=kp, soc_now=soc, guess=guess)
        guess = cd.equivalence_factor
        rest_pred = np.linspace(d_now_pred, total_pred, 200)
        ref = plan_soc_reference(pred, rest_pred, cd, from_step=kp, distance_now_m=d_now_pred)
        rest = DriveCycle(
            "rest", cyc.time_s[k0:] - cyc.time_s[k0], cyc.speed_mps[k0:], cyc.grade[k0:]
        )
        prr = TripProblem.create(rest, problem.vehicle, **{**plan.problem_kwargs, "soc_init": soc})
        scale = prr.trip_distance_m / max(total_pred - d_now_pred, 1e-9)
        res = get_strategy("aecms", equivalence_factor=cd.equivalence_factor).solve(
            with_soc_reference(prr, (rest_pred - d_now_pred) * scale, ref)
        )
        n = k1 - k0
        rate.append(res.steps["fuel_rate_g_s"][:n])
        kind.append(res.steps["kind"][:n])
        drag.append(res.steps["engine_drag_w"][:n] > 0.0)
        low += int(np.count_nonzero(res.soc[1 : n + 1] < problem.soc_min - 1e-9))
        soc = float(res.soc[n])
    fuel_rate = np.concatenate(rate)
    starts = int(
        np.count_nonzero(engine_start_steps(fuel_rate, np.concatenate(kind), np.concatenate(drag)))
    )
    fuel = float(np.sum(fuel_rate * problem.steps.dt_s)) + start_g * starts
    co2 = trip_co2(
        problem.vehicle,
        fuel_g=fuel,
        soc_initial=problem.soc_init,
        soc_final=soc,
        distance_m=problem.trip_distance_m,
        grid_co2_g_per_kwh=problem.grid_co2_g_per_kwh,
        co2_basis=problem.co2_basis,
        charger_efficiency=problem.charger_efficiency,
    )
    return _Joined(co2=co2, soc_final=soc, engine_starts=starts, soc_floor_violation_steps=low)


def speed_on_distance_grid(cycle: DriveCycle, grid_m: np.ndarray) -> np.ndarray:
    """Return the cycle's speed at distances ``grid_m`` [m/s] (the last sample of each)."""
    d, v = _by_distance(cycle, cycle.speed_mps)
    return np.interp(grid_m, d, v)


def speed_rmse_mps(realized: DriveCycle, predicted: DriveCycle) -> float:
    """RMS difference of the two speeds on a common 10 m distance grid [m/s]."""
    end = min(float(realized.distance_m[-1]), float(predicted.distance_m[-1]))
    grid = np.arange(0.0, end + 1e-9, RMSE_GRID_M)
    diff = speed_on_distance_grid(realized, grid) - speed_on_distance_grid(predicted, grid)
    return float(np.sqrt(np.mean(diff**2)))


def evaluate_cycle(
    plan: EvaluationPlan,
    cycle: DriveCycle,
    strategies: tuple[str, ...] = EVALUATED_STRATEGIES,
    *,
    hindsight: bool = True,
) -> dict[str, Any]:
    """Every strategy on one drive, and the hindsight DP (module notes).

    Returns ``{"strategies": {name: {co2_g_per_mi, soc_end, engine_starts,
    soc_floor_violation_steps}}, "hindsight_dp": {co2_g_per_mi, soc_end, convergence_change},
    "speed_rmse_mps", "distance_m", "duration_s"}``.
    """
    from simcore.strategies import get_strategy

    problem = plan.problem(cycle)
    out: dict[str, Any] = {"strategies": {}}
    for name in strategies:
        r = _run(name, plan, problem, cycle)
        out["strategies"][name] = {
            "co2_g_per_mi": float(r.co2.co2_g_per_mi),
            "soc_end": r.soc_final,
            "engine_starts": r.engine_starts,
            "soc_floor_violation_steps": r.soc_floor_violation_steps,
        }
    if hindsight:
        h = get_strategy("dp", **plan.hindsight_options).solve(problem)
        grid = h.extras.get("grid", {})
        out["hindsight_dp"] = {
            "co2_g_per_mi": float(h.co2.co2_g_per_mi),
            "soc_end": h.soc_final,
            "convergence_change": grid.get("convergence_change"),
        }
    out["speed_rmse_mps"] = speed_rmse_mps(cycle, plan.predicted)
    out["distance_m"] = float(cycle.distance_m[-1])
    out["duration_s"] = float(cycle.time_s[-1] - cycle.time_s[0])
    return out


def _stats(x: np.ndarray) -> dict[str, float]:
    return {
        "mean": float(np.mean(x)),
        "sd": float(np.std(x, ddof=1)) if x.size > 1 else 0.0,
        "p5": float(np.percentile(x, 5)),
        "p95": float(np.percentile(x, 95)),
    }


def summarize(runs: list[dict[str, Any]], plan_run: dict[str, Any]) -> dict[str, Any]:
    """Return the issue's JSON shape from per-realization runs of :func:`evaluate_cycle`.

    ``{"realizations": N, "strategies": {NAME: {"co2_g_per_mi": [N], "soc_end": [N],
    "regret_g_per_mi": [N], "stats": {...}, "plan": {...}}}, "hindsight_dp": {"co2_g_per_mi":
    [N], ...}, "speed_rmse_mps": [N]}`` (the caller adds the seed and the trip).
    """
    names = list(runs[0]["strategies"])
    out: dict[str, Any] = {"realizations": len(runs), "strategies": {}}
    h = (
        np.array([r["hindsight_dp"]["co2_g_per_mi"] for r in runs])
        if "hindsight_dp" in runs[0]
        else None
    )
    for name in names:
        co2 = np.array([r["strategies"][name]["co2_g_per_mi"] for r in runs])
        soc = np.array([r["strategies"][name]["soc_end"] for r in runs])
        entry: dict[str, Any] = {
            "co2_g_per_mi": co2.tolist(),
            "soc_end": soc.tolist(),
            "engine_starts": [r["strategies"][name]["engine_starts"] for r in runs],
            "stats": {"co2_g_per_mi": _stats(co2), "soc_end": _stats(soc)},
            "plan": plan_run["strategies"][name],
        }
        if h is not None:
            regret = co2 - h
            entry["regret_g_per_mi"] = regret.tolist()
            entry["stats"]["regret_g_per_mi"] = _stats(regret)
            entry["stats"]["regret_share"] = _stats(regret / h)
        out["strategies"][name] = entry
    if h is not None:
        out["hindsight_dp"] = {
            "co2_g_per_mi": h.tolist(),
            "soc_end": [r["hindsight_dp"]["soc_end"] for r in runs],
            "convergence_change": [r["hindsight_dp"]["convergence_change"] for r in runs],
            "stats": {"co2_g_per_mi": _stats(h)},
            "plan": plan_run.get("hindsight_dp"),
        }
    out["speed_rmse_mps"] = [r["speed_rmse_mps"] for r in runs]
    out["distance_m"] = [r["distance_m"] for r in runs]
    out["duration_s"] = [r["duration_s"] for r in runs]
    return out


def evaluate_realization(
    plan: EvaluationPlan,
    road: dict[str, Any],
    seed: int,
    index: int,
    driver: Any = "typical",
    variability: Any = None,
    round_trips: int | None = None,
    strategies: tuple[str, ...] = EVALUATED_STRATEGIES,
    hindsight: bool = True,
) -> dict[str, Any]:
    """Draw realization ``index`` of the road from ``seed`` and evaluate it (one task).

    :func:`simcore.velocity.realize.realize_trip` with ``2 * round_trips`` passes (one without
    round trips), joined by :func:`simcore.velocity.realize.join_passes`, then
    :func:`evaluate_cycle`. A top-level function of plain data, so it runs on any executor.
    """
    from simcore.velocity.realize import join_passes, realize_trip

    passes = 2 * int(round_trips) if round_trips else 1
    trip = realize_trip(road, seed, index, driver=driver, variability=variability, passes=passes)
    cycle = join_passes([p.cycle for p in trip], f"realized {index}")
    out = evaluate_cycle(plan, cycle, strategies, hindsight=hindsight)
    out["index"] = int(index)
    out["stops"] = int(sum(p.stop_distance_m.size - 2 for p in trip))
    return out
