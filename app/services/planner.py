"""The trip plan: origin, destination -> route -> road profile -> predicted velocity ->
each requested strategy -> Plan. The only place where :mod:`gis` and :mod:`simcore` meet.

Stages (each timed in ``Plan["timings_s"]``):

1. **route** -- :func:`gis.routing.route` on the region's road graph by ``distance``,
   ``time`` or ``co2`` (eco-routing: per-edge CO2 from :func:`simcore.eco.edge_co2_g` at each
   edge's predicted speed and mean DEM grade), through optional waypoints (``via``).
2. **profile** -- :func:`gis.profile.road_profile`: elevation, grade, limits, stops, curves.
3. **velocity** -- :func:`simcore.velocity.predict_velocity` for a driver preset; the cycle
   is then made a round trip and repeated when ``round_trips`` is given (velocity and grade
   reversed and appended: zero net elevation, thesis 4.2.2).
4. **strategies** -- one :class:`simcore.simulate.TripProblem` shared by every requested
   strategy; the preview of ``aecms_preview`` is the predicted velocity itself (plus the
   optional noise of the strategy's noise model).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

DEFAULT_STRATEGIES = ("ev_cs", "aecms", "aecms_preview", "dp")
ROUTE_COSTS = ("distance", "time", "co2")
TRAFFIC_FACTOR_FOR_ECO = 0.95  # the typical driver's traffic factor (simcore.velocity)
SIGNAL_STOP_PROBABILITY_FOR_ECO = 0.5

Progress = Callable[[str, float], None]


class PlanOptionError(ValueError):
    """A plan option out of range; the message names the option."""


def _as_pairs(via) -> list[tuple[float, float]]:
    return [tuple(p) for p in via]  # type: ignore[misc]


@dataclass(init=False)
class PlanOptions:
    """Options of a plan (SI inside; see the docs table for defaults and meaning).

    Plan-level fields are attributes; the strategies' options (``kp``, ``horizon_s``,
    ``soc_points`` ..., declared by each strategy's options model in :mod:`simcore.strategies`)
    are given flat as keywords, kept in ``strategy_options`` and passed to each requested
    strategy that takes them (:meth:`strategy_kwargs`). ``seed`` (the velocity model's and
    the preview noise's) and ``control_step_w`` (the trip problem's and the DP's) belong to
    both. SOC bounds default to the vehicle's (checked once, by
    :func:`simcore.problem.soc_window`).
    """

    region: str
    route_cost: str
    via: list[tuple[float, float]]
    strategies: list[str]
    seed: int | None
    control_step_w: float | None
    soc_init: float | None
    soc_min: float | None
    vehicle: str
    grid_co2_g_per_kwh: float | None
    round_trips: int | None
    use_grade: bool
    driver: str
    compare_routes: bool
    full_velocity: bool
    eco_time_slack: float | None  # None: no eco velocity; else plan it within this time slack
    strategy_options: dict[str, Any]

    def __init__(self, *, region: str = "columbus", route_cost: str = "distance",
                 via: list[tuple[float, float]] | None = None, strategies: list[str] | None = None,
                 seed: int | None = None, control_step_w: float | None = None, soc_init: float | None = None,
                 soc_min: float | None = None, vehicle: str = "challenge_x_phev",
                 grid_co2_g_per_kwh: float | None = None, round_trips: int | None = None, use_grade: bool = True,
                 driver: str = "typical", compare_routes: bool = False, full_velocity: bool = False,
                 eco_time_slack: float | None = None, strategy_options: dict[str, Any] | None = None, **flat_strategy_options: Any):
        from simcore.strategies import option_fields

        self.region = region
        self.route_cost = route_cost
        self.via = _as_pairs(via or [])
        self.strategies = list(DEFAULT_STRATEGIES if strategies is None else strategies)
        self.seed = seed
        self.control_step_w = control_step_w
        self.soc_init = soc_init
        self.soc_min = soc_min
        self.vehicle = vehicle
        self.grid_co2_g_per_kwh = grid_co2_g_per_kwh
        self.round_trips = round_trips
        self.use_grade = use_grade
        self.driver = driver
        self.compare_routes = compare_routes
        self.full_velocity = full_velocity
        self.eco_time_slack = eco_time_slack
        given = {**(strategy_options or {}), **flat_strategy_options}
        known = option_fields()
        unknown = sorted(set(given) - set(known))
        if unknown:
            raise PlanOptionError(f"unknown plan option(s) {', '.join(unknown)}; strategy options are: "
                                  f"{', '.join(known)}")
        self.strategy_options = {k: v for k, v in given.items() if v is not None}

    def strategy_kwargs(self, name: str) -> dict[str, Any]:
        """The options strategy ``name`` takes, given ones only (plus seed/control_step_w)."""
        from simcore.strategies import select_options

        flat = dict(self.strategy_options)
        flat.setdefault("seed", self.seed)
        flat.setdefault("control_step_w", self.control_step_w)
        return select_options(name, flat)

    def as_dict(self) -> dict[str, Any]:
        """Flat JSON-ready options: plan fields and the given strategy options side by side."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "strategy_options"}
        out.update(self.strategy_options)
        return out

    def validate(self) -> None:
        from simcore.problem import InvalidOptionError, soc_window
        from simcore.strategies import get_strategy, list_strategies
        from simcore.vehicle import load_vehicle
        from simcore.velocity import DRIVER_PRESETS

        if self.route_cost not in ROUTE_COSTS:
            raise PlanOptionError(f"route_cost must be one of {', '.join(ROUTE_COSTS)}; got {self.route_cost!r}")
        if not self.strategies:
            raise PlanOptionError("strategies: give at least one strategy")
        known = list_strategies()
        for s in self.strategies:
            if s not in known:
                raise PlanOptionError(f"strategies: unknown strategy {s!r}; choose from {', '.join(known)}")
        if self.round_trips is not None and self.round_trips < 1:
            raise PlanOptionError(f"round_trips must be >= 1 (or omitted for a one-way trip); got {self.round_trips}")
        if self.driver not in DRIVER_PRESETS:
            raise PlanOptionError(f"driver must be one of {', '.join(DRIVER_PRESETS)}; got {self.driver!r}")
        if self.eco_time_slack is not None and not 0 <= self.eco_time_slack <= 1:
            raise PlanOptionError(f"eco time_slack must lie in [0, 1] (0: no later than the predicted drive); "
                                  f"got {self.eco_time_slack}")
        try:
            # bounds live in each strategy's options model: every strategy that takes a given
            # option checks it, requested or not (a bad value is an error either way)
            for s in known:
                kwargs = self.strategy_kwargs(s)
                if s in self.strategies or set(kwargs) & set(self.strategy_options):
                    get_strategy(s, **kwargs)
            soc_window(load_vehicle(self.vehicle), soc_init=self.soc_init, soc_min=self.soc_min)
        except InvalidOptionError as exc:
            raise PlanOptionError(str(exc)) from None


def _downsample(n: int, max_points: int) -> np.ndarray:
    if n <= max_points:
        return np.arange(n)
    idx = np.unique(np.linspace(0, n - 1, max_points).round().astype(int))
    return idx


def _f(x: np.ndarray, digits: int = 6) -> list[float]:
    return [round(float(v), digits) for v in np.asarray(x)]


def eco_edge_cost_g(region, vehicle, grid_co2_g_per_kwh: float | None = None) -> np.ndarray:
    """Per directed edge predicted CO2 [g] for ``route_cost="co2"`` (cached per region/vehicle).

    Speed = speed limit x the typical driver's traffic factor; grade = the edge's end-to-end
    DEM grade (0 without a DEM); a stop at the end node with probability 1 at stop signs and
    0.5 at signals. See :mod:`simcore.eco` for the cruise approximation.
    """
    from gis.graph import NODE_SIGNAL, NODE_STOP
    from gis.profile import edge_mean_grade
    from simcore.eco import edge_co2_g

    key = ("eco_cost", vehicle.id, grid_co2_g_per_kwh)
    if key in region._cache:
        return region._cache[key]
    g = region.graph
    flags = g.node_flags[g.edge_v]
    p_stop = np.where(flags & NODE_STOP, 1.0, np.where(flags & NODE_SIGNAL, SIGNAL_STOP_PROBABILITY_FOR_ECO, 0.0))
    cost = edge_co2_g(vehicle, g.edge_length_m, g.edge_speed_limit_mps * TRAFFIC_FACTOR_FOR_ECO,
                      edge_mean_grade(region), p_stop, grid_co2_g_per_kwh)
    region._cache[key] = cost
    return cost


def route_legs(region, points, cost: str, vehicle, grid):
    """Route through consecutive points; returns the list of leg routes."""
    from gis.routing import route

    edge_cost = eco_edge_cost_g(region, vehicle, grid) if cost == "co2" else None
    legs = []
    for a, b in zip(points[:-1], points[1:], strict=True):
        if edge_cost is not None:
            legs.append(route(region, a, b, cost="co2", edge_cost=edge_cost))
        else:
            legs.append(route(region, a, b, cost=cost))
    return legs


def join_profiles(region, legs, use_grade: bool):
    """Road profiles of consecutive legs as one distance-indexed profile (a dict of arrays)."""
    from gis.profile import road_profile

    parts = [road_profile(region, leg, use_grade=use_grade) for leg in legs]
    if len(parts) == 1:
        p = parts[0]
        return {k: getattr(p, k) for k in ("distance_m", "elevation_m", "grade", "speed_limit_mps", "curvature_1_m",
                                           "stop_distance_m", "stop_kind", "turn_angle_deg", "grade_source",
                                           "ascent_m", "descent_m")}
    out: dict[str, Any] = {k: [] for k in ("distance_m", "elevation_m", "grade", "speed_limit_mps", "curvature_1_m")}
    stops_d: list[float] = []
    stops_k: list[str] = []
    stops_a: list[float] = []
    offset = 0.0
    for i, p in enumerate(parts):
        skip = 1 if i else 0
        out["distance_m"].append(p.distance_m[skip:] + offset)
        for k in ("elevation_m", "grade", "speed_limit_mps", "curvature_1_m"):
            out[k].append(getattr(p, k)[skip:])
        stops_d.extend((p.stop_distance_m + offset).tolist())
        stops_k.extend(p.stop_kind)
        stops_a.extend(p.turn_angle_deg.tolist())
        offset += float(p.distance_m[-1])
    res: dict[str, Any] = {k: np.concatenate(v) for k, v in out.items()}
    res.update(stop_distance_m=np.array(stops_d), stop_kind=tuple(stops_k), turn_angle_deg=np.array(stops_a),
               grade_source=parts[0].grade_source, ascent_m=sum(p.ascent_m for p in parts),
               descent_m=sum(p.descent_m for p in parts))
    return res


def _route_json(legs, region) -> dict[str, Any]:
    lon = np.concatenate([leg.lon_deg if i == 0 else leg.lon_deg[1:] for i, leg in enumerate(legs)])
    lat = np.concatenate([leg.lat_deg if i == 0 else leg.lat_deg[1:] for i, leg in enumerate(legs)])
    itinerary: list[dict[str, Any]] = []
    for leg in legs:
        for item in leg.itinerary:
            if itinerary and itinerary[-1].get("name") == item.get("name") and itinerary[-1].get("ref") == item.get("ref"):
                itinerary[-1]["length_m"] += item["length_m"]
            else:
                itinerary.append(dict(item))
    length = float(sum(leg.length_m for leg in legs))
    time_s = float(sum(leg.time_s for leg in legs))
    coords = [[round(float(x), 7), round(float(y), 7)] for x, y in zip(lon, lat, strict=True)]
    feature = {
        "type": "Feature",
        "bbox": [float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max())],
        "geometry": {"type": "LineString", "coordinates": coords},
        "properties": {"region": region.name, "cost": legs[0].cost, "length_m": length, "time_s": time_s,
                       "itinerary": itinerary, "attribution": region.attribution},
    }
    return {"geojson": feature, "length_m": length, "free_flow_time_s": time_s, "itinerary": itinerary,
            "attribution": region.attribution, "cost": legs[0].cost}


def cycle_from_profile(prof: dict[str, Any], opts: PlanOptions, name: str):
    from simcore.velocity import predict_velocity

    cycle = predict_velocity(
        prof["distance_m"], prof["speed_limit_mps"], stop_distance_m=prof["stop_distance_m"],
        stop_kind=prof["stop_kind"], curvature_1_m=prof["curvature_1_m"], grade=prof["grade"],
        turn_angle_deg=prof["turn_angle_deg"], driver=opts.driver, seed=opts.seed, name=name,
    )
    if opts.round_trips:
        cycle = cycle.round_trip().repeat(opts.round_trips)
        cycle = type(cycle)(f"{name} round trip x{opts.round_trips}", cycle.time_s, cycle.speed_mps, cycle.grade)
    return cycle


def plan(
    origin: tuple[float, float],
    destination: tuple[float, float],
    options: PlanOptions | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Compute a trip plan (a JSON-ready dict; see module docstring for the stages).

    Parameters
    ----------
    origin, destination : (lat_deg, lon_deg)
    options : PlanOptions
    progress : callable(stage, fraction), optional
        Called as each stage starts (fraction of the stages done, 0-1).
    """
    from app.services.traces import encode_trace
    from gis.regions import load_region
    from simcore.cycle_stats import cycle_statistics
    from simcore.problem import TripProblem
    from simcore.strategies import get_strategy
    from simcore.units import M_PER_MI
    from simcore.vehicle import load_vehicle

    opts = options or PlanOptions()
    opts.validate()
    report = progress or (lambda stage, frac: None)
    n_stages = 3 + len(opts.strategies) + (opts.eco_time_slack is not None)
    timings: dict[str, float] = {}
    t_all = time.perf_counter()

    report("route", 0.0)
    t = time.perf_counter()
    region = load_region(opts.region)
    vehicle = load_vehicle(opts.vehicle)
    points = [tuple(origin), *[tuple(p) for p in opts.via], tuple(destination)]
    legs = route_legs(region, points, opts.route_cost, vehicle, opts.grid_co2_g_per_kwh)
    route_json = _route_json(legs, region)
    timings["route"] = time.perf_counter() - t

    report("profile", 1 / n_stages)
    t = time.perf_counter()
    prof = join_profiles(region, legs, opts.use_grade)
    timings["profile"] = time.perf_counter() - t

    report("velocity", 2 / n_stages)
    t = time.perf_counter()
    cycle = cycle_from_profile(prof, opts, name=f"{region.name} route")
    stats = cycle_statistics(cycle)
    timings["velocity"] = time.perf_counter() - t

    problem_kw = {}
    if opts.control_step_w is not None:
        problem_kw["control_step_w"] = opts.control_step_w
    problem = TripProblem.create(cycle, vehicle, soc_init=opts.soc_init, soc_min=opts.soc_min,
                                 grid_co2_g_per_kwh=opts.grid_co2_g_per_kwh, **problem_kw)
    dist_mi = problem.trip_distance_m / M_PER_MI
    results: dict[str, Any] = {}
    traces: dict[str, Any] = {}
    for i, name in enumerate(opts.strategies):
        report(f"strategy {name}", (3 + i) / n_stages)
        t = time.perf_counter()
        strat = get_strategy(name, **opts.strategy_kwargs(name))
        res = strat.solve(problem)
        timings[f"strategy:{name}"] = time.perf_counter() - t
        idx = _downsample(res.soc.shape[0], 600)
        entry = res.summary()
        entry["soc_trace"] = {"distance_m": _f(res.distance_m[idx], 1), "soc": _f(res.soc[idx]),
                              "soc_ref": _f(res.soc_ref[idx])}
        results[name] = entry
        traces[name] = encode_trace(res)  # per-step series for trace.csv (not in the plan's JSON)

    eco = None
    if opts.eco_time_slack is not None:
        from app.services.eco import eco_section

        report("eco velocity", (3 + len(opts.strategies)) / n_stages)
        t = time.perf_counter()
        eco = eco_section(
            prof, cycle=cycle, problem=problem, vehicle=vehicle, time_slack=opts.eco_time_slack,
            driver=opts.driver, seed=opts.seed, round_trips=opts.round_trips, strategies=opts.strategies,
            run_strategy=lambda name, pr: get_strategy(name, **opts.strategy_kwargs(name)).solve(pr),
            predicted=results, problem_kw=problem_kw)
        timings["eco"] = time.perf_counter() - t

    comparison = None
    if opts.compare_routes:
        t = time.perf_counter()
        comparison = compare_routes(region, vehicle, points, opts)
        timings["compare_routes"] = time.perf_counter() - t
    report("done", 1.0)
    timings["total"] = time.perf_counter() - t_all

    vidx = np.arange(cycle.time_s.shape[0]) if opts.full_velocity else _downsample(cycle.time_s.shape[0], 1500)
    pidx = _downsample(prof["distance_m"].shape[0], 1500)
    plan_json: dict[str, Any] = {
        "origin": {"lat_deg": origin[0], "lon_deg": origin[1]},
        "destination": {"lat_deg": destination[0], "lon_deg": destination[1]},
        "region": region.name,
        "options": opts.as_dict(),
        "route": route_json,
        "elevation": {
            "grade_source": prof["grade_source"],
            "ascent_m": float(prof["ascent_m"]),
            "descent_m": float(prof["descent_m"]),
            "distance_m": _f(prof["distance_m"][pidx], 1),
            "elevation_m": _f(prof["elevation_m"][pidx], 2),
            "grade": _f(prof["grade"][pidx], 5),
            "speed_limit_mps": _f(prof["speed_limit_mps"][pidx], 2),
        },
        "velocity": {
            "name": cycle.name,
            "duration_s": float(cycle.duration_s),
            "distance_m": float(cycle.total_distance_m),
            "downsampled": bool(vidx.shape[0] < cycle.time_s.shape[0]),
            "time_s": _f(cycle.time_s[vidx], 1),
            "speed_mps": _f(cycle.speed_mps[vidx], 3),
            "statistics": {k: (float(v) if isinstance(v, (int, float, np.floating, np.integer)) else v)
                           for k, v in stats.items()},
        },
        "trip": {"distance_m": problem.trip_distance_m, "distance_mi": dist_mi,
                 "duration_s": float(cycle.duration_s), "round_trips": opts.round_trips},
        "strategies": results,
        "eco": eco,
        "route_comparison": comparison,
        "timings_s": timings,
        "attribution": region.attribution,
    }
    plan_json = _clean(plan_json)
    plan_json["traces"] = traces
    return plan_json


def compare_routes(region, vehicle, points, opts: PlanOptions) -> list[dict[str, Any]]:
    """CO2 of the distance, time and co2 routes side by side (same velocity model, A-ECMS
    if requested, else the first requested strategy)."""
    from simcore.problem import TripProblem
    from simcore.strategies import get_strategy

    name = "aecms" if "aecms" in opts.strategies else opts.strategies[0]
    if name == "dp":
        name = "aecms"
    rows = []
    for cost in ROUTE_COSTS:
        legs = route_legs(region, points, cost, vehicle, opts.grid_co2_g_per_kwh)
        prof = join_profiles(region, legs, opts.use_grade)
        cycle = cycle_from_profile(prof, opts, name=f"{cost} route")
        problem = TripProblem.create(cycle, vehicle, soc_init=opts.soc_init, soc_min=opts.soc_min,
                                     grid_co2_g_per_kwh=opts.grid_co2_g_per_kwh)
        res = get_strategy(name, **opts.strategy_kwargs(name)).solve(problem)
        rows.append({"route_cost": cost, "strategy": name, "length_m": float(sum(leg.length_m for leg in legs)),
                     "duration_s": float(cycle.duration_s), "co2_g": res.co2.co2_g,
                     "co2_g_per_mi": res.co2.co2_g_per_mi, "fuel_g": res.co2.fuel_g,
                     "grid_energy_kwh": res.co2.grid_energy_kwh})
    return rows


def _clean(obj: Any) -> Any:
    """JSON-safe: numpy scalars to Python, NaN/inf to None."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
