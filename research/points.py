"""Run points: one parameter dict in, one flat row of results out, with per-process caches.

A *run point* is a plain dict of parameters (:data:`POINT_DEFAULTS`: cycle, repetitions,
grade on/off, strategy and its options, pack size, SOC window, grid intensity). One point is
one :func:`run_point` call, which returns one flat *row* of numbers (plus, on request, a
down-sampled SOC trace). Executing many points is someone else's job -- serially with
:func:`run_serial`, or in parallel by :mod:`app.services.batch` (Dask) -- so the numbers do not
depend on how they were computed. ``phev-planner sweep`` and the studies of
:mod:`research.studies` both run points.

Cycles are named as in :func:`simcore.cycles.load_cycle` (``"udds"``, ``"trace:<stem>"``).
Names starting with ``"route:"`` are road routes that only the app can build (they need
:mod:`gis`); a ``resolve_cycle(name, use_grade)`` callable supplies them.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from simcore.cycles import DriveCycle, load_cycle
from simcore.problem import InvalidOptionError
from simcore.strategies import option_fields, options_taken, parse_options, strategy_spec
from simcore.units import J_PER_KWH, M_PER_MI

# --------------------------------------------------------------------------------------------
# Run points
# --------------------------------------------------------------------------------------------

#: Every key a run point may carry, with its default (None = the strategy's / vehicle's own).
#: The strategy options are every registered strategy's (:func:`simcore.strategies.option_fields`).
POINT_DEFAULTS: dict[str, Any] = {
    "study": "",  # free label, not used in the computation
    "cycle": "udds",  # bundled cycle, "trace:<stem>" or "route:<name>"
    "repeat": 1,  # times the (round-trip) cycle is driven
    "round_trip": False,  # append the cycle reversed (grade sign flipped)
    "target_distance_mi": None,  # if set, repeat = round(target / one pass), overrides repeat
    "use_grade": True,  # False: grade set to zero
    "strategy": "aecms",
    **{name: None for name in option_fields()},  # each strategy's options (None: its default)
    "vehicle": "challenge_x_phev",
    "pack_kwh": None,  # nominal pack energy (simcore.variants.with_battery_energy); None = as built
    "soc_init": None,
    "soc_min": None,
    "grid_co2_g_per_kwh": None,  # grid intensity the run (and the DP's objective) uses
    "co2_basis": "battery",  # what the grid term prices (simcore.co2): battery energy (thesis) or wall
    "charger_efficiency": None,  # of the wall basis (None: the vehicle's)
}

#: Which strategy takes which point option (others are recorded but not passed): the registry's.
STRATEGY_OPTIONS: dict[str, tuple[str, ...]] = options_taken()

#: Grid intensity at which every row's ``co2_default_grid_g_per_mi`` is reported [g/kWh]
#: (thesis section 3.3, Argonne 2008 US mix).
REPORT_GRID_CO2_G_PER_KWH = 567.0

TRACE_POINTS = 600  # samples kept of each SOC / equivalence-factor trace

ResolveCycle = Callable[[str, bool], DriveCycle]


class PointError(ValueError):
    """A run point with an unknown key or an impossible value."""


def point(**params: Any) -> dict[str, Any]:
    """A complete run point: :data:`POINT_DEFAULTS` updated with ``params`` (keys checked)."""
    unknown = sorted(set(params) - set(POINT_DEFAULTS))
    if unknown:
        raise PointError(
            f"unknown run-point key(s) {', '.join(unknown)}; known: {', '.join(POINT_DEFAULTS)}"
        )
    out = dict(POINT_DEFAULTS)
    out.update(params)
    try:  # the strategy's options model checks names and bounds (one place)
        parse_options(out["strategy"], strategy_spec(out["strategy"]).options, strategy_kwargs(out))
    except (InvalidOptionError, LookupError) as exc:
        raise PointError(str(exc).strip("'\"")) from None
    return out


def strategy_kwargs(params: dict[str, Any]) -> dict[str, Any]:
    """The options of ``params`` that its strategy takes (given ones only)."""
    names = STRATEGY_OPTIONS.get(params["strategy"], ())
    return {k: params[k] for k in names if params.get(k) is not None}


def bundled_cycle(name: str, use_grade: bool = True) -> DriveCycle:
    """The one-pass cycle of a bundled name (no ``route:``), grade removed if asked."""
    if name.startswith("route:"):
        raise PointError(f"cycle {name!r} is a road route: it needs the app's route resolver")
    cyc = load_cycle(name)
    return cyc if use_grade else cyc.without_grade()


def shape_cycle(base: DriveCycle, params: dict[str, Any]) -> DriveCycle:
    """Apply ``round_trip`` and ``repeat`` / ``target_distance_mi`` to a one-pass cycle."""
    cyc = base.round_trip() if params.get("round_trip") else base
    target = params.get("target_distance_mi")
    n = int(params.get("repeat") or 1)
    if target is not None:
        n = max(1, round(float(target) * M_PER_MI / cyc.total_distance_m))
    if n < 1:
        raise PointError(f"repeat must be >= 1, got {n}")
    return cyc.repeat(n) if n > 1 else cyc


class PointRunner:
    """Runs points, caching cycles, vehicles and trip problems (candidate tables) per process.

    Points that share a cycle, vehicle and SOC window share one
    :class:`simcore.problem.TripProblem`, so a batch of strategies on one trip builds its
    candidate table once.
    """

    def __init__(self, resolve_cycle: ResolveCycle | None = None, max_problems: int = 6):
        self.resolve_cycle = resolve_cycle
        self.max_problems = max_problems
        self._cycles: dict[tuple, DriveCycle] = {}
        self._vehicles: dict[tuple, Any] = {}
        self._problems: OrderedDict[tuple, Any] = OrderedDict()

    def cycle(self, params: dict[str, Any]) -> DriveCycle:
        key = (
            params["cycle"],
            bool(params["use_grade"]),
            bool(params["round_trip"]),
            params["repeat"],
            params["target_distance_mi"],
        )
        if key not in self._cycles:
            name, grade = params["cycle"], bool(params["use_grade"])
            if name.startswith("route:"):
                if self.resolve_cycle is None:
                    raise PointError(
                        f"cycle {name!r} is a road route and no route resolver was given"
                    )
                base = self.resolve_cycle(name, grade)
            else:
                base = bundled_cycle(name, grade)
            self._cycles[key] = shape_cycle(base, params)
        return self._cycles[key]

    def vehicle(self, params: dict[str, Any]):
        from simcore.variants import with_battery_energy
        from simcore.vehicle import load_vehicle

        key = (params["vehicle"], params["pack_kwh"])
        if key not in self._vehicles:
            veh = load_vehicle(params["vehicle"])
            if params["pack_kwh"] is not None:
                veh = with_battery_energy(veh, float(params["pack_kwh"]))
            self._vehicles[key] = veh
        return self._vehicles[key]

    def problem(self, params: dict[str, Any]):
        from simcore.problem import TripProblem
        from simcore.simulate import co2_settings

        key = (
            params["cycle"],
            bool(params["use_grade"]),
            bool(params["round_trip"]),
            params["repeat"],
            params["target_distance_mi"],
            params["vehicle"],
            params["pack_kwh"],
            params["soc_init"],
            params["soc_min"],
            params["grid_co2_g_per_kwh"],
            params["co2_basis"],
            params["charger_efficiency"],
        )
        if key in self._problems:
            self._problems.move_to_end(key)
            return self._problems[key]
        prob = TripProblem.create(
            self.cycle(params),
            self.vehicle(params),
            soc_init=params["soc_init"],
            soc_min=params["soc_min"],
            co2=co2_settings(
                params["grid_co2_g_per_kwh"], params["co2_basis"], params["charger_efficiency"]
            ),
        )
        self._problems[key] = prob
        while len(self._problems) > self.max_problems:
            self._problems.popitem(last=False)
        return prob

    def __call__(self, params: dict[str, Any], traces: bool = False) -> dict[str, Any]:
        return run_point(params, traces=traces, runner=self)


def run_point(
    params: dict[str, Any],
    *,
    traces: bool = False,
    runner: PointRunner | None = None,
    resolve_cycle: ResolveCycle | None = None,
) -> dict[str, Any]:
    """Run one point and return its row (parameters + results, scalars only).

    Parameters
    ----------
    params : dict
        A run point (missing keys take :data:`POINT_DEFAULTS`).
    traces : bool
        Also return ``row["trace"]``: down-sampled ``distance_m``, ``soc``, ``soc_ref`` and
        (A-ECMS types) ``equivalence_factor`` arrays.
    runner : PointRunner, optional
        Caches to reuse (default: a fresh one).
    resolve_cycle : callable(name, use_grade) -> DriveCycle, optional
        For ``route:`` cycles when no runner is given.

    Returns
    -------
    dict
        The parameters, then ``distance_mi``, ``duration_s``, ``co2_g``, ``co2_g_per_mi``,
        ``fuel_g``, ``grid_energy_kwh``, ``co2_default_grid_g_per_mi`` (the same run's fuel and
        grid energy priced at :data:`REPORT_GRID_CO2_G_PER_KWH`), ``soc_final``,
        ``soc_ref_mse``, ``shortfall_steps``, ``equivalence_factor_final``, ``pack_kwh_nominal``,
        ``compute_time_s``.
    """
    from simcore.strategies import get_strategy
    from simcore.variants import nominal_pack_energy_j

    p = point(**params)
    run = runner or PointRunner(resolve_cycle)
    t0 = time.perf_counter()
    prob = run.problem(p)
    strat = get_strategy(p["strategy"], **strategy_kwargs(p))
    res = strat.solve(prob)
    co2 = res.co2
    dist_mi = float(res.distance_m[-1]) / M_PER_MI
    fuel_co2 = co2.co2_g - co2.grid_co2_g
    eqf = res.extras.get("equivalence_factor")
    row = dict(p)
    row.update(
        {
            "distance_mi": dist_mi,
            "duration_s": float(res.time_s[-1] - res.time_s[0]),
            "co2_g": float(co2.co2_g),
            "co2_g_per_mi": float(co2.co2_g_per_mi),
            "fuel_g": float(co2.fuel_g),
            "grid_energy_kwh": float(co2.grid_energy_kwh),
            "co2_default_grid_g_per_mi": (
                fuel_co2 + co2.grid_energy_kwh * REPORT_GRID_CO2_G_PER_KWH
            )
            / dist_mi,
            "soc_final": res.soc_final,
            "soc_ref_mse": res.soc_ref_mse,
            "shortfall_steps": int(res.shortfall_steps),
            "engine_starts": int(res.engine_starts),
            "equivalence_factor_final": float(eqf[-1])
            if isinstance(eqf, np.ndarray)
            else (float(eqf) if isinstance(eqf, (int, float)) else None),
            "pack_kwh_nominal": nominal_pack_energy_j(prob.vehicle) / J_PER_KWH,
            "compute_time_s": time.perf_counter() - t0,
        }
    )
    if traces:
        idx = np.unique(np.linspace(0, res.soc.size - 1, TRACE_POINTS).round().astype(int))
        tr = {
            "distance_m": res.distance_m[idx].copy(),
            "soc": res.soc[idx].copy(),
            "soc_ref": res.soc_ref[idx].copy(),
            "time_s": res.time_s[idx].copy(),
        }
        if isinstance(eqf, np.ndarray):
            tr["equivalence_factor"] = eqf[np.minimum(idx, eqf.size - 1)].copy()
        row["trace"] = tr
    return row


def run_serial(
    points: Iterable[dict[str, Any]],
    *,
    traces: bool = False,
    resolve_cycle: ResolveCycle | None = None,
) -> list[dict[str, Any]]:
    """Run points one after the other in this process (the reference for parallel runs)."""
    runner = PointRunner(resolve_cycle)
    return [run_point(p, traces=traces, runner=runner) for p in points]
