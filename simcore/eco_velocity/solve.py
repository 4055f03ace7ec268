"""The eco DP over distance and its tube (:mod:`simcore.eco_velocity`, module Notes)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from simcore import _eco_kernels as K
from simcore.components import layout as L
from simcore.cycles import DriveCycle
from simcore.powertrain import max_candidates
from simcore.units import GRAVITY_MPS2
from simcore.vehicle import Vehicle

if TYPE_CHECKING:
    pass

from simcore.eco_velocity.road import (
    COARSE_COST_TOLERANCE,
    COARSE_PRICE_TOLERANCE,
    COARSE_TIME_TOLERANCE_S,
    KINETIC_STEP_J_PER_KG,
    MIN_TIME_PRICE_G_PER_S,
    SHORT_ROAD_CELLS,
    SHORT_ROAD_MAX_REFINE,
    SURFACE_POWER_STEP_W,
    SURFACE_SPEED_STEP_MPS,
    TIME_TOLERANCE_FRACTION,
    TUBE_J_PER_KG,
    TUBE_MIN_CELLS,
    TUBE_WIDENINGS,
    EcoRoad,
    EcoVelocity,
    EcoVelocityError,
    TimeBudgetError,
    _full_limit_driver,
)
from simcore.eco_velocity.surface import (
    cost_surface,
)


# ---- the DP ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TransitionTables:
    """Everything one eco DP solve needs, for any time price (see :func:`transition_tables`)."""

    cost: np.ndarray  # (N-1, W, T) float32 stage CO2 [g], inf where inadmissible
    lo: np.ndarray  # (N-1, W) first target state of each (segment, state - n_state_min)
    cnt: np.ndarray  # (N-1, W) number of target states
    ds: np.ndarray  # (N-1,) segment lengths [m]
    v_state: np.ndarray  # (M,) speed of each state [m/s]
    n_state_min: np.ndarray  # (N,) lowest state of each node's band (0: the whole grid)
    n_state_max: np.ndarray  # (N,) highest admissible state at each node (in its band)
    de: float  # state step [J/kg]
    rate: np.ndarray  # the cost surface [g/s] and its power axis [W]
    p_axis: np.ndarray
    grid_state_max: np.ndarray  # (N,) highest admissible state at each node on the whole grid


def transition_tables(
    road: EcoRoad,
    vehicle: Vehicle,
    *,
    equivalence_factor: float,
    driver: Any = "typical",
    kinetic_step_j_per_kg: float = KINETIC_STEP_J_PER_KG,
    control_step_w: float = 1000.0,
    soc_min: float | None = None,
    soc_max: float | None = None,
    state_band: tuple[np.ndarray, np.ndarray] | None = None,
) -> TransitionTables:
    """Tabulate the admissible transitions of every segment and their CO2.

    This is the part of a solve that does not depend on the time price. ``state_band``
    ``(lowest, highest)`` [state indices, (N,) each] limits each node to a band of states (a
    tube); stops keep state 0 and the band is clipped to the node's limits.
    """
    p = _full_limit_driver(driver)
    de = float(kinetic_step_j_per_kg)
    if not (de > 0 and math.isfinite(de)):
        raise EcoVelocityError(f"kinetic_step_j_per_kg must be > 0, got {kinetic_step_j_per_kg}")
    ds = np.diff(road.distance_m)
    min_ds = float(ds.min())
    a_launch = max(p.accel_max_mps2 - p.accel_speed_slope_1_s * math.sqrt(2 * de), p.accel_min_mps2)
    if de > min(a_launch, p.decel_mps2) * min_ds:
        raise EcoVelocityError(
            f"kinetic_step_j_per_kg {de:g} is too coarse for the shortest segment ({min_ds:.1f} m): "
            f"a launch or a stop needs at most {min(a_launch, p.decel_mps2) * min_ds:.2f} J/kg"
        )
    node_cap_e = 0.5 * np.minimum(road.node_cap_mps, 100.0) ** 2
    n_state_max = np.floor(node_cap_e / de + 1e-9).astype(np.int64)
    n_state_max[road.stop] = 0
    if np.any(n_state_max[~road.stop] < 1):
        k = int(np.flatnonzero((n_state_max < 1) & ~road.stop)[0])
        raise EcoVelocityError(
            f"the speed cap at {road.distance_m[k]:.0f} m is below the first speed "
            f"state ({math.sqrt(2 * de):.2f} m/s); use a finer kinetic_step_j_per_kg"
        )
    grid_state_max = n_state_max.copy()
    n_state_min = np.zeros_like(n_state_max)
    if state_band is not None:
        band_lo = np.asarray(state_band[0], dtype=np.int64)
        band_hi = np.asarray(state_band[1], dtype=np.int64)
        if band_lo.shape != n_state_max.shape or band_hi.shape != n_state_max.shape:
            raise EcoVelocityError("state_band needs one (lowest, highest) pair per node")
        n_state_max = np.where(road.stop, 0, np.clip(band_hi, 1, n_state_max))
        n_state_min = np.where(road.stop, 0, np.clip(band_lo, 1, n_state_max))
    v_state = np.sqrt(2.0 * de * np.arange(int(n_state_max.max()) + 1))
    t_max = int(math.ceil((p.accel_max_mps2 + p.decel_mps2) * float(ds.max()) / de)) + 2
    g = GRAVITY_MPS2
    power_min = (
        -vehicle.mass_kg
        * (p.decel_mps2 + g * max(0.0, -float(road.grade.min())))
        * float(v_state[-1])
    )
    v_axis, p_axis, rate, pmax = cost_surface(
        vehicle,
        equivalence_factor,
        speed_max_mps=float(v_state[-1]),
        power_min_w=power_min,
        control_step_w=control_step_w,
        soc_min=soc_min,
        soc_max=soc_max,
    )
    k_aero = 0.5 * vehicle.air_density_kg_m3 * vehicle.frontal_area_m2 * vehicle.drag_coefficient
    inner_ptr = np.searchsorted(road.inner_segment, np.arange(ds.size + 1)).astype(np.int64)
    cost, lo, cnt = K.transition_costs(
        ds,
        road.grade,
        n_state_min,
        n_state_max,
        road.stop,
        inner_ptr,
        road.inner_fraction,
        0.5 * road.inner_cap_mps**2,
        de,
        t_max,
        p.accel_max_mps2,
        p.accel_speed_slope_1_s,
        p.accel_min_mps2,
        p.decel_mps2,
        vehicle.mass_kg,
        g,
        vehicle.cr0,
        vehicle.crv_s_m,
        k_aero,
        rate,
        pmax,
        float(v_axis[0]),
        SURFACE_SPEED_STEP_MPS,
        float(p_axis[0]),
        SURFACE_POWER_STEP_W,
        vehicle.fuel_co2_g_per_g,
    )
    return TransitionTables(
        cost=cost,
        lo=lo,
        cnt=cnt,
        ds=ds,
        v_state=v_state,
        n_state_min=n_state_min,
        n_state_max=n_state_max,
        de=de,
        rate=rate,
        p_axis=p_axis,
        grid_state_max=grid_state_max,
    )


_Solution = tuple[np.ndarray, float, float]  # node states, trip time [s], CO2 [g]


def eco_velocity(
    road: EcoRoad,
    vehicle: Vehicle,
    *,
    equivalence_factor: float,
    time_budget_s: float | None = None,
    driver: Any = "typical",
    kinetic_step_j_per_kg: float = KINETIC_STEP_J_PER_KG,
    control_step_w: float = 1000.0,
    soc_min: float | None = None,
    soc_max: float | None = None,
    if_infeasible: str = "raise",
    start_speed_mps: float = 0.0,
    end_speed_mps: float | None = None,
    price_tolerance: float = 1e-4,
    price_guess: float | None = None,
    time_tolerance_s: float | None = None,
    cost_tolerance: float = 5e-4,
    tube_j_per_kg: float | None = TUBE_J_PER_KG,
    tube_centre: tuple[Any, Any] | None = None,
    name: str = "eco",
) -> EcoVelocity:
    """Return the CO2-optimal velocity on ``road`` within ``time_budget_s`` (see module docstring).

    Parameters
    ----------
    road : EcoRoad
        From :func:`eco_road` (a road profile) or :func:`eco_road_from_constraints`.
    vehicle : Vehicle
    equivalence_factor : float [-]
        :math:`s` weighing battery energy against fuel (e.g. from the charge-depletion plan,
        :func:`simcore.replan.charge_depletion_factor`).
    time_budget_s : float [s], optional
        Latest arrival, dwells included (e.g. the predicted drive's time x (1 + slack)).
        ``None``: no limit (the unconstrained optimum).
    driver : str or DriverParams
        Whose comfort limits (acceleration law and deceleration) to keep.
    kinetic_step_j_per_kg : float [J/kg]
        Step of the state grid in v^2/2.
    control_step_w : float [W]
        Resolution of the power-split candidates in the cost surface.
    soc_min, soc_max : float [-], optional
        SOC window whose middle sets the OCV weighing battery power (default the vehicle's).
    start_speed_mps, end_speed_mps : float [m/s]
        Speed at the first and the last node when the road does not start or end with a stop
        (a re-plan from a moving vehicle, a horizon joined to a plan); the nearest state is used,
        and a start speed from which the road cannot be driven (too fast to stop in time) moves
        to the nearest one that can (``speed_mps[0]`` says which).
    price_tolerance : float [-]
        Relative width at which the bisection on the time price stops (the profile returned
        always meets the budget; a wider bracket may leave a little more time unused).
    price_guess : float [g/s], optional
        A time price near the answer (e.g. the plan's, when re-planning a stretch of it): the
        search brackets around it first.
    time_tolerance_s : float [s], optional
        The search also stops once a profile within the budget leaves at most this much of it
        unused (a closer price would change the profile by less than that). Default: 0.5 s,
        or :data:`TIME_TOLERANCE_FRACTION` of the budget if that is less (a short road).
    cost_tolerance : float [-]
        ... or once the too-slow and the feasible end of the price bracket differ in CO2 by at
        most this fraction (what is left to gain).
    if_infeasible : {"raise", "fastest"}
        When even the fastest profile on the grid arrives after ``time_budget_s``: raise
        :class:`TimeBudgetError` (default), or return the fastest profile with
        ``time_budget_met`` False (a plan then says so).
    tube_j_per_kg : float [J/kg] or None
        Half-width of the tube around the twice-coarser grid's profile in which the grid is
        solved (module Notes, "Grid and tube"); None solves the whole grid. Grids under
        :data:`TUBE_MIN_CELLS` transition cells are solved whole anyway.
    tube_centre : (distance_m, speed_mps), optional
        A profile near the answer (a re-plan: the plan's own eco velocity) to centre the tube
        on instead of a coarse solve; a profile on the tube's edge re-centres it once, then
        the coarse solve takes over.

    Raises
    ------
    TimeBudgetError
        If even the fastest profile on the grid arrives after ``time_budget_s`` (and
        ``if_infeasible="raise"``).
    EcoVelocityError
        For a grid too coarse to launch from or stop at a node, or bad options.
    """
    from simcore.velocity import DriverParams  # noqa: F401  (import cost only when used)

    t0 = time.perf_counter()
    if not (equivalence_factor >= 0 and math.isfinite(equivalence_factor)):
        raise EcoVelocityError(f"equivalence_factor must be >= 0, got {equivalence_factor}")
    if if_infeasible not in ("raise", "fastest"):
        raise EcoVelocityError(f"if_infeasible must be 'raise' or 'fastest', got {if_infeasible!r}")
    if tube_j_per_kg is not None and not (tube_j_per_kg > 0 and math.isfinite(tube_j_per_kg)):
        raise EcoVelocityError(f"tube_j_per_kg must be > 0 or None, got {tube_j_per_kg}")
    grid = {
        "equivalence_factor": equivalence_factor,
        "driver": driver,
        "kinetic_step_j_per_kg": kinetic_step_j_per_kg,
        "control_step_w": control_step_w,
        "soc_min": soc_min,
        "soc_max": soc_max,
    }
    tables = partial(transition_tables, road, vehicle, **grid)
    if time_tolerance_s is None:
        time_tolerance_s = 0.5
        if time_budget_s is not None and math.isfinite(time_budget_s):
            time_tolerance_s = min(0.5, TIME_TOLERANCE_FRACTION * max(float(time_budget_s), 0.0))
    search = partial(
        _solve_grid,
        road=road,
        time_budget_s=time_budget_s,
        if_infeasible=if_infeasible,
        start_speed_mps=start_speed_mps,
        end_speed_mps=end_speed_mps,
        price_tolerance=price_tolerance,
        time_tolerance_s=time_tolerance_s,
        cost_tolerance=cost_tolerance,
    )
    tube: dict[str, Any]
    if tube_j_per_kg is None or _grid_cells(road, driver, kinetic_step_j_per_kg) <= TUBE_MIN_CELLS:
        tab, tube = tables(), {}
        sol = search(tab, price_guess=price_guess)
    else:
        coarse = partial(
            _coarse_solution,
            road,
            vehicle,
            tube_j_per_kg=tube_j_per_kg,
            start_speed_mps=start_speed_mps,
            end_speed_mps=end_speed_mps,
            **grid,
        )
        tab, sol, tube = _solve_in_tube(
            road,
            tables,
            search,
            coarse,
            half_width_j_per_kg=float(tube_j_per_kg),
            de=kinetic_step_j_per_kg,
            time_budget_s=time_budget_s,
            start_speed_mps=start_speed_mps,
            price_guess=price_guess,
            tube_centre=tube_centre,
        )
        if not sol.met and if_infeasible == "raise" and time_budget_s is not None:
            raise TimeBudgetError(_budget_message(float(time_budget_s), sol.min_time_s))
    v_nodes = tab.v_state[sol.states]
    dwell = road.dwell_total_s
    aux_rate = (
        _standstill_rate_g_s(vehicle, equivalence_factor, soc_min, soc_max, control_step_w)
        if dwell > 0
        else 0.0
    )
    co2_model = float(sol.co2_g) + aux_rate * dwell * vehicle.fuel_co2_g_per_g
    cycle, s_k = _cycle_from_nodes(road, v_nodes, name)
    return EcoVelocity(
        cycle=cycle,
        sample_distance_m=s_k,
        distance_m=road.distance_m.copy(),
        speed_mps=v_nodes,
        trip_time_s=float(sol.trip_time_s),
        time_budget_s=None if time_budget_s is None else float(time_budget_s),
        min_time_s=float(sol.min_time_s),
        time_budget_met=sol.met,
        time_price_g_per_s=float(sol.price_g_per_s),
        equivalence_factor=float(equivalence_factor),
        co2_model_g=co2_model,
        solves=sol.solves + int(tube.get("coarse_solves", 0)),
        compute_time_s=time.perf_counter() - t0,
        options={
            "distance_step_m": float(np.median(tab.ds)),
            "kinetic_step_j_per_kg": tab.de,
            "control_step_w": float(control_step_w),
            "nodes": int(road.distance_m.size),
            "states": int(tab.grid_state_max.max()) + 1,
            "cells": int(tab.cost.size),
            **tube,
        },
    )


@dataclass(frozen=True)
class _GridSolution:
    states: np.ndarray  # state index at every node
    trip_time_s: float  # moving + dwell [s]
    co2_g: float  # stage CO2 along the profile [g] (DP model)
    price_g_per_s: float  # the time price mu
    met: bool  # the budget is met (or there is none)
    min_time_s: float  # the fastest profile on these tables [s]
    solves: int


def _budget_message(budget_s: float, min_time_s: float) -> str:
    return (
        f"time budget {budget_s:.0f} s is shorter than the fastest profile within the limits "
        f"({min_time_s:.0f} s); allow more time (a larger time_slack)"
    )


def _solve_grid(
    tab: TransitionTables,
    *,
    road: EcoRoad,
    time_budget_s: float | None,
    if_infeasible: str,
    start_speed_mps: float,
    end_speed_mps: float | None,
    price_tolerance: float,
    price_guess: float | None,
    time_tolerance_s: float,
    cost_tolerance: float,
) -> _GridSolution:
    """Solve the DP on one set of tables: the fastest profile, the free one, the price search."""
    cost, lo, cnt, ds, v_state, amin = (
        tab.cost,
        tab.lo,
        tab.cnt,
        tab.ds,
        tab.v_state,
        tab.n_state_min,
    )
    dwell = road.dwell_total_s
    solves = 0
    a0 = 0 if road.stop[0] else _state_of(start_speed_mps, tab, 0)
    b_end = 0 if road.stop[-1] else _state_of(end_speed_mps, tab, -1)

    def solve(mu: float) -> _Solution:
        nonlocal solves
        solves += 1
        _, pol = K.backward(cost, lo, cnt, amin, ds, v_state, mu, b_end, a0)
        states, moving_s, co2 = K.forward(cost, lo, pol, amin, ds, v_state, a0)
        return states, moving_s + dwell, co2

    solves += 1
    j_fast, pol_fast = K.backward(
        cost, lo, cnt, amin, ds, v_state, MIN_TIME_PRICE_G_PER_S, b_end, a0
    )
    if not np.isfinite(j_fast[a0]):
        ok = np.flatnonzero(np.isfinite(j_fast))
        if road.stop[0] or ok.size == 0:
            raise EcoVelocityError(
                "no admissible profile on this road (a segment the vehicle cannot drive "
                "within the limits and its power)"
            )
        a0 = int(ok[np.argmin(np.abs(ok - a0))])  # a start speed from which the rest can be driven
    # the policy is one for every start state: the fastest profile is read from it directly
    f_states, f_moving, f_co2 = K.forward(cost, lo, pol_fast, amin, ds, v_state, a0)
    fast = (f_states, f_moving + dwell, f_co2)
    min_time = fast[1]
    best = solve(0.0)
    mu = 0.0
    met = True
    if time_budget_s is not None and best[1] > time_budget_s:
        if min_time > time_budget_s + 1e-9:
            if if_infeasible == "raise":
                raise TimeBudgetError(_budget_message(float(time_budget_s), min_time))
            best, mu, met = fast, MIN_TIME_PRICE_G_PER_S, False
        else:
            mu, best = _price_search(
                solve,
                float(time_budget_s),
                best,
                fast,
                price_tolerance=price_tolerance,
                price_guess=price_guess,
                time_tolerance_s=time_tolerance_s,
                cost_tolerance=cost_tolerance,
            )
    states, trip_time, co2 = best
    return _GridSolution(
        states, float(trip_time), float(co2), float(mu), met, float(min_time), solves
    )


def _grid_cells(road: EcoRoad, driver: Any, de: float) -> float:
    """Estimate of the whole grid's transition-table cells (nodes x states x transitions)."""
    p = _full_limit_driver(driver)
    ds = np.diff(road.distance_m)
    states = (
        0.5 * float(np.minimum(road.node_cap_mps[~road.stop], 100.0).max(initial=1.0)) ** 2 / de
    )
    t_max = (p.accel_max_mps2 + p.decel_mps2) * float(ds.max()) / de + 2
    return float(ds.size) * (states + 1) * t_max


def short_road_refinement(road: EcoRoad, driver: Any = "typical") -> int:
    """Return how many times finer (both steps) than the default grid to solve a road.

    The largest ``k <= SHORT_ROAD_MAX_REFINE`` whose grid has at most :data:`SHORT_ROAD_CELLS`
    transition cells (``k^2`` x the default's), 1 for long roads.

    On short roads the default grid's quantisation (launches at each segment's end speed,
    launch speeds rounded down a state) and the price search's duality gap are a large share
    of the trip: on 1.5-2 km roads with a stop or a +-6 % hill the default grid was 1.1-1.8 %
    above the grid 4x finer (docs/ECO.md, "Resolution on short roads"); solved k times finer,
    within 0.5 %, for a few million cells (the whole grid, no tube).
    """
    cells = _grid_cells(road, driver, KINETIC_STEP_J_PER_KG)
    k = int(math.floor(math.sqrt(SHORT_ROAD_CELLS / max(cells, 1.0))))
    return int(min(max(k, 1), SHORT_ROAD_MAX_REFINE))


def _coarse_solution(
    road: EcoRoad, vehicle: Vehicle, *, kinetic_step_j_per_kg: float, **kw: Any
) -> EcoVelocity | None:
    """Solve the road coarsened x2 in both steps: the first solve of the tube search.

    None if the road has too few nodes to coarsen or the coarse grid is too coarse for its
    shortest segments.
    """
    coarse_road = road.coarsened()
    if road.distance_m.size < 8 or coarse_road.distance_m.size > 0.75 * road.distance_m.size:
        return None  # too few nodes (or stops) to coarsen: the whole grid is solved
    try:
        return eco_velocity(
            coarse_road,
            vehicle,
            kinetic_step_j_per_kg=2.0 * kinetic_step_j_per_kg,
            if_infeasible="fastest",
            price_tolerance=COARSE_PRICE_TOLERANCE,
            time_tolerance_s=COARSE_TIME_TOLERANCE_S,
            cost_tolerance=COARSE_COST_TOLERANCE,
            **kw,
        )
    except EcoVelocityError:
        return None


def _solve_in_tube(
    road: EcoRoad,
    tables: Callable[..., TransitionTables],
    search: Callable[..., _GridSolution],
    coarse: Callable[..., EcoVelocity | None],
    *,
    half_width_j_per_kg: float,
    de: float,
    time_budget_s: float | None,
    start_speed_mps: float,
    price_guess: float | None,
    tube_centre: tuple[Any, Any] | None,
) -> tuple[TransitionTables, _GridSolution, dict[str, Any]]:
    """Solve the DP in a tube (module Notes).

    Around ``tube_centre`` if given and close enough, else around the coarse solution, or
    around the coarse grid's fastest profile when the budget is out of the tube's reach. Falls
    back to the whole grid if the road cannot be coarsened.
    """
    tube = partial(
        _tube_solve,
        tables=tables,
        search=search,
        road=road,
        de=de,
        start_speed_mps=start_speed_mps,
    )
    # a budget below the time at every segment's speed cap (dwells included) is out of reach:
    # the answer is the fastest profile, around which the tube is then centred at once
    fastest_first = time_budget_s is not None and time_budget_s < (
        float(np.sum(np.diff(road.distance_m) / road.speed_cap_mps)) + road.dwell_total_s
    )
    if tube_centre is not None and not fastest_first:
        centre = (np.asarray(tube_centre[0], dtype=float), np.asarray(tube_centre[1], dtype=float))
        # twice as wide (a re-plan's start speed and schedule move it), never widened; an
        # answer on its edge re-centres it there once (as iterative DP does), then the coarse
        # solve centres it (on its fastest profile if the budget was missed: the answer is
        # near it). An answer inside the tube is the grid's; a budget missed inside the tube
        # is missed on the grid too: the fastest profile (the highest speed the limits allow
        # at every node) is then inside the tube.
        for attempt in range(2):
            try:
                tab, sol, info = tube(
                    centre,
                    half_width_j_per_kg=2.0 * half_width_j_per_kg,
                    price_guess=price_guess,
                    widenings=0,
                )
            except EcoVelocityError:  # no admissible profile near the given one
                break
            if not info["tube_binding"]:
                return tab, sol, {**info, "tube_recentred": attempt}
            fastest_first = not sol.met
            if fastest_first:
                break
            centre = (road.distance_m, tab.v_state[sol.states])
            price_guess = sol.price_g_per_s or price_guess
    first = coarse(time_budget_s=1.0 if fastest_first else time_budget_s, price_guess=price_guess)
    if first is None:  # too few nodes to coarsen: the whole grid
        tab = tables()
        return tab, search(tab, price_guess=price_guess), {}
    # the fine grid's fastest launches faster than the coarse one's: a wider tube at once
    tab, sol, info = tube(
        first,
        half_width_j_per_kg=half_width_j_per_kg * (2.0 if fastest_first else 1.0),
        price_guess=price_guess,
    )
    if sol.met or fastest_first or not info["tube_binding"] or time_budget_s is None:
        return tab, sol, info
    # the budget is out of the tube's reach: centre it on the coarse grid's fastest
    fastest = coarse(time_budget_s=1.0, price_guess=None)
    if fastest is None:
        return tab, sol, info
    tab_f, sol_f, info_f = tube(
        fastest, half_width_j_per_kg=2.0 * half_width_j_per_kg, price_guess=None
    )
    info_f["coarse_solves"] += info["coarse_solves"]
    if sol_f.met or sol_f.trip_time_s < sol.trip_time_s:
        return tab_f, sol_f, {**info_f, "tube_centre": "fastest"}
    return tab, replace(sol, min_time_s=min(sol.min_time_s, sol_f.min_time_s)), info


def _tube_solve(
    coarse: EcoVelocity | tuple[np.ndarray, np.ndarray],
    *,
    tables: Callable[..., TransitionTables],
    search: Callable[..., _GridSolution],
    road: EcoRoad,
    de: float,
    half_width_j_per_kg: float,
    start_speed_mps: float,
    price_guess: float | None,
    widenings: int = TUBE_WIDENINGS,
) -> tuple[TransitionTables, _GridSolution, dict[str, Any]]:
    """Solve in the tube around ``coarse``, doubling it while the profile touches its edge.

    ``coarse`` is a coarse solution or a given ``(distance_m, speed_mps)`` profile; the tube
    doubles at most ``widenings`` times.
    """
    if isinstance(coarse, EcoVelocity):
        centre = (coarse.distance_m, coarse.speed_mps)
        mu_c = coarse.time_price_g_per_s
        guess = mu_c if 0 < mu_c < MIN_TIME_PRICE_G_PER_S else price_guess
        info: dict[str, Any] = {
            "coarse_solves": coarse.solves,
            "coarse_co2_model_g": coarse.co2_model_g,
        }
    else:
        centre, guess, info = coarse, price_guess, {"coarse_solves": 0, "tube_centre": "given"}
    half_width = half_width_j_per_kg
    for widened in range(widenings + 1):
        band = _tube_band(road, centre, de, half_width, start_speed_mps)
        tab = tables(state_band=band)
        # a budget the tube misses is judged by the caller (the grid may still meet it)
        sol = search(tab, price_guess=guess, if_infeasible="fastest")
        binding = _tube_binding(tab, sol.states)
        if not binding or widened == widenings:
            break
        half_width *= 2.0
    return (
        tab,
        sol,
        {
            "tube_j_per_kg": half_width,
            "tube_widened": widened,
            "tube_binding": bool(binding),
            **info,
        },
    )


def _tube_band(
    road: EcoRoad,
    centre: tuple[np.ndarray, np.ndarray],
    de: float,
    half_width_j_per_kg: float,
    start_speed_mps: float,
) -> tuple[np.ndarray, np.ndarray]:
    """States within ``half_width_j_per_kg`` of the centre profile's v^2/2 at every node.

    ``centre`` is ``(distance_m, speed_mps)`` of a profile (the coarse solution's nodes).

    Between the coarse nodes v^2/2 is linear in distance (constant acceleration), so the
    coarse profile at a fine node is the linear interpolation; the band's ends round outward.
    The first node's band also covers the start speed (a re-plan's), the last node takes its
    whole range (it is no source of a transition, so it costs no table space).
    """
    e = np.interp(road.distance_m, centre[0], 0.5 * np.asarray(centre[1], dtype=float) ** 2)
    e_lo, e_hi = e.copy(), e.copy()
    e_start = 0.5 * float(start_speed_mps) ** 2
    e_lo[0], e_hi[0] = min(e[0], e_start), max(e[0], e_start)
    lo = np.floor((e_lo - half_width_j_per_kg) / de).astype(np.int64)
    hi = np.ceil((e_hi + half_width_j_per_kg) / de).astype(np.int64)
    lo[-1], hi[-1] = 1, np.iinfo(np.int32).max
    return np.maximum(lo, 1), hi


def _tube_binding(tab: TransitionTables, states: np.ndarray) -> bool:
    """Whether the profile touches the tube's edge where the grid goes on beyond it."""
    at_lo = (states == tab.n_state_min) & (tab.n_state_min > 1)
    at_hi = (states == tab.n_state_max) & (tab.n_state_max < tab.grid_state_max)
    return bool(np.any(at_lo | at_hi))


def _price_search(
    solve: Callable[[float], _Solution],
    budget_s: float,
    free: _Solution,
    fast: _Solution,
    *,
    price_tolerance: float,
    price_guess: float | None,
    time_tolerance_s: float,
    cost_tolerance: float,
) -> tuple[float, _Solution]:
    """Find the smallest time price whose profile meets ``budget_s`` (module Notes).

    By a bracketed false position on the logarithm of the price (Illinois rule), which the trip
    time follows closely; it falls back to bisection whenever an interpolated step would not shrink the
    bracket by a tenth. It stops when the price bracket is ``price_tolerance`` narrow, when the
    feasible end leaves at most ``time_tolerance_s`` of the budget unused, or when the CO2 of
    the bracket's two profiles differs by at most ``cost_tolerance`` (relative): the best
    profile within the budget costs no less than the too-slow one's, so at most that is left
    to gain. ``free`` is the profile at price 0 (too slow), ``fast`` the fastest.
    Returns ``(price, (states, trip_time_s, co2_g))``.
    """
    lo_mu, t_lo, c_lo = 0.0, free[1], free[2]
    hi_mu, hi_sol = 0.5, None
    if price_guess is not None and price_guess > 0:  # bracket around a known price first
        hi_mu = 0.5 * price_guess
    while hi_mu < MIN_TIME_PRICE_G_PER_S:
        cand = solve(hi_mu)
        if cand[1] <= budget_s:
            hi_sol = cand
            break
        lo_mu, t_lo, c_lo = hi_mu, cand[1], cand[2]
        hi_mu *= 4.0
    if hi_sol is None:
        hi_mu, hi_sol = MIN_TIME_PRICE_G_PER_S, fast
    t_hi = hi_sol[1]
    side = 0  # Illinois: which end was kept last (halve its weight when kept twice)
    w_lo = w_hi = 1.0
    for _ in range(60):
        if (
            hi_mu - lo_mu <= price_tolerance * hi_mu
            or budget_s - t_hi <= time_tolerance_s
            or hi_sol[2] - c_lo <= cost_tolerance * hi_sol[2]
        ):
            break
        if lo_mu > 0:
            x_lo, x_hi = math.log(lo_mu), math.log(hi_mu)
        else:
            x_lo, x_hi = 0.0, hi_mu
        f_lo, f_hi = (t_lo - budget_s) * w_lo, (t_hi - budget_s) * w_hi  # f_lo > 0 >= f_hi
        x = x_hi - f_hi * (x_hi - x_lo) / (f_hi - f_lo) if f_lo != f_hi else 0.5 * (x_lo + x_hi)
        frac = (x - x_lo) / (x_hi - x_lo)
        if not (0.1 <= frac <= 0.9):
            x = 0.5 * (x_lo + x_hi)
        mid = math.exp(x) if lo_mu > 0 else x
        cand = solve(mid)
        if cand[1] <= budget_s:
            hi_mu, hi_sol, t_hi = mid, cand, cand[1]
            w_hi = 1.0
            w_lo = 0.5 * w_lo if side == 1 else 1.0
            side = 1
        else:
            lo_mu, t_lo, c_lo = mid, cand[1], cand[2]
            w_lo = 1.0
            w_hi = 0.5 * w_hi if side == -1 else 1.0
            side = -1
    return hi_mu, hi_sol


def _state_of(speed_mps: float | None, tab: TransitionTables, node: int) -> int:
    """Return the state nearest a speed at a node (at least 1: the node is not a stop)."""
    if speed_mps is None or not math.isfinite(speed_mps) or speed_mps < 0:
        raise EcoVelocityError(
            "a road that does not start (end) with a stop needs start_speed_mps "
            "(end_speed_mps) >= 0"
        )
    k = int(round(0.5 * speed_mps**2 / tab.de))
    return int(min(max(k, 1, tab.n_state_min[node]), tab.n_state_max[node]))


def _standstill_rate_g_s(
    vehicle: Vehicle, s: float, soc_min: float | None, soc_max: float | None, control_step_w: float
) -> float:
    r"""Return the equivalent fuel rate [g/s] while standing.

    The accessories from the battery, :math:`s\,V_{oc} I_{acc} / Q_{lhv}`. This is the powertrain's zero-power point, evaluated exactly (one cell at P = 0). The
    cost surface keeps its power axis half a step off 0 because that point is singular: at
    P = 0 the machines carry no torque and only the accessories draw (0.0385 g/s equivalent at
    s = 2.3 for the Challenge X), while at P = +-1 W their low-torque losses already count
    (0.085-0.13 g/s from 5 to 25 m/s). Moving steps are never exactly at P = 0 in the 1 Hz
    replay, so the DP prices them at the neighbours' cost; standing still is exactly there.
    """
    pt = L.pack(vehicle)
    smin = vehicle.soc_min if soc_min is None else soc_min
    smax = vehicle.soc_max if soc_max is None else soc_max
    voc = float(np.interp(0.5 * (smin + smax), vehicle.ocv_soc, vehicle.ocv_v))
    hf, hc, hn, _ = K.candidate_hulls(
        pt,
        np.array([SURFACE_SPEED_STEP_MPS]),
        np.array([0.0]),
        float(control_step_w),
        max_candidates(vehicle, control_step_w),
        voc,
    )
    rate = K.rate_from_hulls(hf, hc, hn, float(s) / vehicle.fuel_lhv_j_per_g)
    return float(rate[0, 0])


def _cycle_from_nodes(road: EcoRoad, v: np.ndarray, name: str) -> tuple[DriveCycle, np.ndarray]:
    """Turn node speeds and dwells into a 1 Hz cycle and the exact position of each sample.

    The speed changes with constant acceleration between nodes.
    """
    from simcore.velocity import samples_from_nodes

    t_k, v_k, s_k, g_k = samples_from_nodes(
        road.distance_m, v, road.dwell_s, road.profile_distance_m, road.profile_grade
    )
    return DriveCycle(name, t_k, v_k, g_k), s_k
