"""The parts of a revision: the rest of the route, the SOC references, the eco profile ahead
as JSON, the arrival estimate (:mod:`app.services.replan`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.services.replan_context import REFERENCE_POINTS, PlanContext, _reference_distances_m


def rest_geojson(ctx: PlanContext, d_poly: float, lat_s: float, lon_s: float) -> dict[str, Any]:
    k = int(np.searchsorted(ctx.poly_m, d_poly, side="right"))
    coords = [[round(lon_s, 7), round(lat_s, 7)]] + np.round(
        np.column_stack((ctx.lon_deg[k:], ctx.lat_deg[k:])), 7
    ).tolist()
    return {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": coords},
        "properties": {
            "length_m": float(ctx.poly_m[-1] - d_poly),
            "rerouted": False,
            "from_poly_m": float(d_poly),
        },
    }


def _arrival(
    ctx: PlanContext,
    time_s: float,
    late_s: float,
    window_time_s: float,
    t_window: float,
    t_rest: float,
    t_trip_end: float,
) -> dict[str, float]:
    """When the vehicle arrives if it drives the window's eco profile and the later windows
    recover what is left of its delay (as far as the plan's rest can: an estimate).

    After the window the delay is ``late_s - (t_window - window_time_s)``. What the rest can
    make up is estimated from the whole trip: the plan's eco time less its fastest profile
    (``eco.trip_time_s - eco.min_time_s``), in proportion to the plan's time after the
    window. ``arrival_s`` is then ``time_s + window_time_s + (t_rest - t_window) -`` that
    recovery, and ``arrival_delay_s`` its difference from the plan's arrival (> 0: later).
    """
    e = ctx.eco
    spare_trip = max(float(e.trip_time_s) - float(e.min_time_s), 0.0)
    trip_time = max(float(e.trip_time_s), 1e-9)
    t_after = max(t_rest - t_window, 0.0)
    late_after = late_s - (t_window - window_time_s)
    recover_after = min(max(late_after, 0.0), spare_trip * t_after / trip_time)
    arrival = time_s + window_time_s + t_after - recover_after
    return {
        "late_after_window_s": late_after,
        "arrival_s": arrival,
        "arrival_delay_s": arrival - t_trip_end,
    }


def _eco_factor_now(ctx: PlanContext, factor_now: float) -> float:
    """The eco DP's factor for the rest of the trip: the plan's eco factor (free starts, as the
    eco DP's stage cost: :func:`app.services.eco.eco_equivalence_factor`) moved by the same
    ratio as the vehicle's factor since the plan (a second search for it would double the
    factor's share of an update; the two factors price the same scarcity of battery energy)."""
    if not ctx.factor or not factor_now:
        return float(ctx.eco.equivalence_factor)
    return float(ctx.eco.equivalence_factor) * float(factor_now) / float(ctx.factor)


def _soc_references(
    pr: Any,
    cd: Any,
    soc: float,
    start_m: float,
    end_m: float,
    *,
    scale: float,
    from_step: int = 0,
) -> dict[str, Any]:
    """The revision's SOC references from ``start_m`` to ``end_m`` [m along the road; x
    ``scale`` along ``pr``'s cycle], as JSON.

    ``soc_reference``: the charge-depletion plan's SOC path (``cd``, from step ``from_step``),
    what the revision's factor was found for. ``soc_reference_linear``: thesis eq. 4.6
    re-anchored at the current SOC, capped where even all-electric driving could not spend
    that much (:func:`simcore.replan.reachable_soc_reference`), for a vehicle that wants the
    thesis's line; an A-ECMS following it instead winds up on the difference with eq. 4.7's
    feedback (simcore/replan.py Notes).
    """
    from simcore.replan import plan_soc_reference, reachable_soc_reference

    ref_d = _reference_distances_m(start_m, end_m)
    now_m = start_m * scale
    ref = plan_soc_reference(pr, ref_d * scale, cd, from_step=from_step, distance_now_m=now_m)
    lin_d = np.linspace(start_m, end_m, REFERENCE_POINTS)
    lin = reachable_soc_reference(
        pr, lin_d * scale, from_step=from_step, soc_now=soc, distance_now_m=now_m
    )
    return {
        "soc_reference": {
            "distance_m": np.round(ref_d, 1).tolist(),
            "soc": np.round(ref, 6).tolist(),
            "slope_per_km": float((ref[-1] - ref[0]) / max(end_m - start_m, 1e-9) * 1000.0),
            "kind": "plan",
        },
        "soc_reference_linear": {
            "distance_m": np.round(lin_d, 1).tolist(),
            "soc": np.round(np.asarray(lin, dtype=float), 6).tolist(),
            "kind": "eq. 4.6",
        },
    }


def _eco_json(eco: Any, offset_m: float) -> dict[str, Any]:
    return {
        "distance_m": np.round(eco.sample_distance_m + offset_m, 1).tolist(),
        "time_s": np.round(eco.cycle.time_s, 1).tolist(),
        "speed_mps": np.round(eco.cycle.speed_mps, 3).tolist(),
        "trip_time_s": eco.trip_time_s,
        "time_budget_s": eco.time_budget_s,
        "time_budget_met": eco.time_budget_met,
        "equivalence_factor": eco.equivalence_factor,
    }
