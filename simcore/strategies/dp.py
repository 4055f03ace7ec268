r"""Dynamic programming: the global CO2 optimum of a trip, the benchmark (thesis 4.2).

Problem
-------
State :math:`x_k` = SOC on a uniform grid of ``soc_points`` points over
[``soc_min``, ``soc_max``]; control = the candidate index of step :math:`k` (rear-axle power
on the ``control_step_w`` grid, :class:`simcore.powertrain.CandidateTable`, infeasible
controls already excluded by the table); dynamics of the Rint battery (eq. 3.5-3.6):

.. math:: x_{k+1} = x_k - \frac{I(V_{oc}(x_k), P_{k,j})\,\Delta t_k}{Q}

(on braking/standstill steps regeneration is cut back at ``soc_max`` and at the charge
current and power limits, exactly as :func:`simcore.problem.step_soc`). Cost: total CO2,

.. math:: J = \sum_k c_{fuel}\,\dot m_f(k, j_k)\,\Delta t_k
          + c_{grid}\,E_{grid}(x_N), \qquad x_N \ge SOC_{min},

with :math:`E_{grid}` the wall energy to recharge from :math:`x_N` to ``soc_init``
(:func:`simcore.co2.grid_energy_j`), so the DP weighs fuel against grid electricity exactly
as the reported CO2 does. Backward recursion with the cost-to-go linearly interpolated
between grid points (a successor outside the window costs a large finite value, 1e30 g, so
that interpolating next to an infeasible point stays finite and dominated):

.. math:: V_k(x_i) = \min_j \; c_{k,j} + V_{k+1}(x_i - \Delta x_{k,j}(x_i))

then a forward pass applies the stored policy (the nearest grid point's control, moved to the
nearest candidate that keeps the real SOC in its window if needed) and
:func:`simcore.simulate.replay` runs it through the real model.

Terminal SOC and objective
--------------------------
``terminal``: ``"floor"`` (default: the charge-depletion plan of the thesis, end at
``soc_min``), ``"free"`` (the end priced by the grid term only) or a target SOC. The end
constraint is a terminal penalty :math:`M\,\max(0, |x_N - x_{target}| - h)` added to the
terminal cost, with :math:`M` ten times the CO2 of making the window's energy from fuel at
20 % efficiency (:func:`end_penalty_g_per_soc`): no fuel saving pays for ending further away,
so the DP ends on the target when it can and as close as it can otherwise (a trip within the
all-electric range, or one whose last braking regenerates after the floor was reached).
On a trip within the all-electric range (:attr:`TripProblem.within_all_electric_range`) the
floor is out of reach: a penalty towards it paid the DP to waste battery energy (skip
regeneration, start the engine to motor it) for a lower end (one UDDS: 11.2 g of fuel, +2.5 %
CO2 against all-electric driving). There ``"floor"`` asks for no higher an end than the
all-electric drive's (:attr:`TripProblem.soc_ref_end`), one-sided, at a tenth of the weight:
the CO2 of making the battery energy from fuel at 20 % efficiency, more than the grid term
saves (1230 against 567 g/kWh for the Challenge X), so ending higher never pays, while the
full weight bends the interpolated cost-to-go near the end. ``terminal_reached`` says whether
the floor itself was reached.
``objective``: ``"co2"`` (fuel CO2 plus the grid term) or ``"fuel"`` (fuel only). The result
says whether the target was reached (``terminal_reached``, ``terminal_gap``) and gives the
co-state at the start as an ECMS equivalence factor (``equivalence_factor``,
:func:`costate_equivalence_factor`).

Near ``soc_min`` plain interpolation would make the DP conservative: a successor between an
infeasible point and a feasible one mixes in the huge cost, and steps without a choice that
drain the battery (a braking step at low speed whose motor losses exceed the regeneration)
carry that mixture up the grid (measured before the fix, UDDS x 6 at 1401 points: at step
8196, the start of the last 16 braking steps, the cost-to-go of cells 0-5 was 1.4e29 ...
1.7e18 g, and the plan kept 2.6 cells, 0.0013 SOC, above the floor). So the backward pass
carries the feasibility frontier as a real number with its own cost (the boundary-line
method of Sundstrom, Ambuhl and Guzzella 2010): the lowest SOC one candidate keeps feasible
(:func:`_value_at`, :func:`_fix_bracket`); a successor between the frontier and the first
grid cell above it is interpolated between the two, and the cells below the frontier are
infeasible outright. The floor plan then comes within one grid step of ``soc_min``
(UDDS x 6, 1401 points: 0.004 cells).

Engine starts
-------------
With a start cost :math:`S` (``engine_start_fuel_g`` x the fuel's CO2, default the vehicle's
10 s of idle fuel) the state is (SOC, engine on before the step), on meaning running or
spinning by the start rule of :func:`simcore.problem.engine_on_after` (the one
:attr:`simcore.problem.StrategyResult.engine_starts` counts with). On a traction or
standstill step a candidate leaves the engine on when fuel flows and off otherwise; with
:math:`A(x)` the best engine-off candidate (read from the engine-off layer) and :math:`B(x)`
the best engine-on one (read from the engine-on layer),

.. math:: V_k(x, \mathrm{on}) = \min(A, B), \qquad V_k(x, \mathrm{off}) = \min(A, B + S)

A braking step has one candidate and no fuel: where the wheels motor the engine
(:attr:`simcore.problem.TripProblem.engine_motored`) it is spinning after the step whatever
it was before, :math:`V_k(x, \cdot) = c + V_{k+1}(x', \mathrm{on})`; elsewhere its state
carries through, :math:`V_k(x, s) = c + V_{k+1}(x', s)`. So the on/off state costs no extra
candidate evaluations, only a second cost-to-go array and a second policy (both over the
computed states). The engine is off before the trip. With :math:`S = 0` the two layers are
one and the DP is the one before the start cost. (An equivalent without the state -- a start
cost spread over the step -- would charge a one-step pulse and a long run alike; the state
charges each start once.)

States
------
Only the SOC interval reachable at each step from the initial SOC is computed
(:func:`_soc_bounds`: the most- and least-discharging candidates bound the image of an
interval, each candidate's SOC update being increasing in SOC), plus
:data:`STATE_MARGIN_CELLS`; beyond it the cost-to-go is continued, rising (:func:`_extend`),
so the interpolation next to the edge neither eats a cell per step (as BIG would) nor lures
the plan out. On UDDS x 6 that is 76 % of the grid. Policies are stored for the computed
states only (a ragged array).

Tube
----
On grids finer than :data:`TUBE_AUTO_ABOVE_POINTS` (``soc_tube`` auto) the DP first solves the
default grid (1401 points, >= 1000 W), then only the states within ``soc_tube`` (0.02) of
that plan's SOC, widening the tube x2 (and re-solving) while the fine plan comes within
:data:`TUBE_CLEARANCE_CELLS` of a tube edge that is not the reachable set's. Measured on the
9,720-step trip at thesis resolution (docs/benchmarks.md): the same CO2 as the whole
reachable set, 10x faster. The kernel runs on one core (2 shared cores made numba's threads
slower, not faster).

Refinement (the default converges)
----------------------------------
The cost-to-go is interpolated between grid points, so a coarse grid is a little
conservative, and the CO2 falls as the grid refines, slowly and not monotonically (a finer
grid can flip a start or a stretch of engine use; measured on ``plan --thesis-315``, 4 round
trips: 1401 points 177.984 g/mi, 2801 177.829, 5601 177.714, 11201 177.497, 22401 177.425,
30001 177.434, 40001 177.188, 60001 177.145, at 1000 W; 500 W gives 177.386 at 40001). So no
stopping rule on the change between two coarse grids can promise the fine optimum. With
``refine`` (auto: on unless ``soc_points`` is given) the DP solves ``soc_points`` (1401), then
``refine_min_points`` (40,001, the thesis resolution) in the tube of that plan, then twice the
points in a :data:`REFINE_TUBE` tube of the finer plan, until the last refinement changes the
replayed CO2 by at most ``refine_tolerance`` (0.1 %) or ``refine_max_points`` (80,001) is
reached; the finest plan is the result. ``extras["grid"]`` carries ``refinements`` (points and
CO2 of each), ``convergence_change``, ``convergence_tolerance`` and ``converged``;
:func:`resolution_sentence` says it in words for a plan. Measured (issue #23): 315 North
177.984 -> 177.124 g/mi (1401 -> 40,001 -> 80,001, last change -0.036 %; below preview
A-ECMS's 177.968, which the 1401-point DP lost to), UDDS x 6 203.831 -> 203.664
(1401 -> 40,001, -0.082 %), in 2.3 -> 3.4 s on a loaded 2-core machine.

Approximation (SOC bands)
-------------------------
:math:`\Delta x_{k,j}` depends on the state only through :math:`V_{oc}(x)` (the resistance is
flat in SOC; the table's powers do not depend on SOC). The grid is cut into ``soc_bands``
contiguous bands and :math:`\Delta x` is evaluated at each band's centre, so within a band a
candidate shifts the whole grid by one constant (fractional) number of cells and the inner
loop is a contiguous min over shifted, interpolated copies of :math:`V_{k+1}` (vectorised). The relative error of :math:`\Delta x` is the relative change of
:math:`V_{oc}` across half a band (LFP: about 3 % over the whole 0.25-0.95 window, so
~0.05 % with 32 bands); the real SOC comes from the replay, so the result is always
physical and the approximation only costs optimality. Cost-to-go in float32 (CO2 in g;
relative precision 6e-8 of a few kg), policy in uint8 (uint16 above 255 candidates) over
the computed states: at thesis resolution on 9,720 steps 371 MB for every state, 41 MB for
the tube (two layers).

References
----------
Thesis section 4.2 (500 W, ~40,000 SOC states), fig. 4.2; R. Bellman, Dynamic Programming,
1957; O. Sundstrom, L. Guzzella, "A generic dynamic programming Matlab function", IEEE CCA
2009 (interpolated cost-to-go, infeasible states).
"""

from __future__ import annotations

import math
import re
import time
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator

from simcore.powertrain import CandidateTable
from simcore.problem import InvalidOptionError, StrategyResult, TripProblem, replay
from simcore.strategies._dp_kernels import INFEASIBLE, _backward, _forward, _soc_bounds
from simcore.strategies._kernels import BIG, feasible_floor, start_fuel_g, terminal_cost_g
from simcore.strategies._options import control_step_field, start_fuel_field
from simcore.strategies.base import OptionsHolder, StrategyOptions, register

#: ``terminal``'s values, stated in the schema: floor, free, or an SOC in [0, 1] as a decimal
TERMINAL_PATTERN = r"^(floor|free|0(\.[0-9]+)?|1(\.0+)?|0?\.[0-9]+)$"

# The numba kernels are in simcore/strategies/_dp_kernels.py (split for #22 item 5); the names
# are re-exported here so that imports of simcore.strategies.dp keep working.

__all__ = [
    "BIG",
    "INFEASIBLE",
    "Dp",
    "DpOptions",
    "band_edges_of",
    "solve_dp",
    "terminal_cost_g",
]


def band_edges_of(soc_points: int, soc_bands: int) -> np.ndarray:
    """Return the SOC grid indices that split ``soc_points`` into at most ``soc_bands`` bands."""
    nb = max(1, min(int(soc_bands), int(soc_points)))
    return np.linspace(0, soc_points, nb + 1).round().astype(np.int64)


def end_penalty_g_per_soc(problem: TripProblem) -> float:
    """Weight of the terminal constraint [g per unit SOC off the target] (module notes).

    Ten times the CO2 of making the whole window's battery energy from fuel at 20 % engine
    efficiency: no saving of fuel can pay for ending one grid step further from the target,
    so the DP reaches it whenever it can and gets as close as it can otherwise.
    """
    veh = problem.vehicle
    from simcore.co2 import battery_energy_between_j

    e_window = battery_energy_between_j(veh, problem.soc_min, problem.soc_max)
    return float(
        10.0
        * veh.fuel_co2_g_per_g
        * e_window
        / (0.2 * veh.fuel_lhv_j_per_g)
        / (problem.soc_max - problem.soc_min)
    )


def terminal_target(problem: TripProblem, terminal: str) -> float | None:
    """Return the end SOC a terminal option asks for (None: free end)."""
    if terminal == "free":
        return None
    if terminal == "floor":
        return problem.soc_min
    x = float(terminal)
    if not problem.soc_min <= x <= problem.soc_max:
        raise InvalidOptionError(
            f"dp terminal SOC {x} is outside the window [{problem.soc_min}, {problem.soc_max}]"
        )
    return x


def dp_terminal_cost_g(
    problem: TripProblem,
    grid: np.ndarray,
    terminal: str,
    objective: str,
    h: float | None = None,
) -> np.ndarray:
    """Terminal cost on the SOC grid [g] (module notes).

    The grid CO2 of the SOC swing (CO2 objective) or nothing (fuel objective), plus the end
    constraint's penalty. Elementwise in ``grid``, so it may be a slice of the grid; ``h`` is
    the grid step (default ``grid[1] - grid[0]``).
    """
    base = terminal_cost_g(problem, grid) if objective == "co2" else np.zeros_like(grid)
    target = terminal_target(problem, terminal)
    if target is None:
        return base
    if h is None:
        h = grid[1] - grid[0]
    if terminal == "floor" and problem.within_all_electric_range:
        # the floor is out of reach (module notes): no higher than the all-electric end, at a
        # tenth of the weight (the CO2 of making the energy from fuel at 20 % efficiency, still
        # more than the grid term saves); the full weight bends the interpolated cost-to-go
        # over ~30 cells (one UDDS at 1401 points: 1.0 g of fuel, +0.25 % CO2)
        off = np.maximum(grid - problem.soc_ref_end - h * (1.0 + 1e-9), 0.0)
        return base + 0.1 * end_penalty_g_per_soc(problem) * off
    off = np.maximum(np.abs(grid - target) - h * (1.0 + 1e-9), 0.0)
    return base + end_penalty_g_per_soc(problem) * off


#: Grid cells added on each side of the computed SOC interval of every step (module notes)
STATE_MARGIN_CELLS = 4
#: Grid cells below the initial SOC kept at step 0, so the co-state can be read there
COSTATE_CELLS = 10
#: Grid of the first pass that centres the tube (the default grid and control step)
TUBE_COARSE_POINTS = 1401
TUBE_COARSE_CONTROL_STEP_W = 1000.0
#: Grid cells the plan must keep from a tube edge, else the tube is widened (x2) and re-solved
TUBE_CLEARANCE_CELLS = 3


#: Tube half-width used when ``soc_tube`` is auto and the grid is finer than
#: :data:`TUBE_AUTO_ABOVE_POINTS` [-]
TUBE_AUTO = 0.02
#: Half-width of the tube of a refinement beyond the first, around the previous (fine) plan [-]
REFINE_TUBE = 0.005
TUBE_AUTO_ABOVE_POINTS = 4001


def tube_of(option: float | None, soc_points: int) -> float:
    """Return the tube half-width an option asks for (None: :data:`TUBE_AUTO` on fine grids)."""
    if option is not None:
        return float(option)
    return TUBE_AUTO if soc_points > TUBE_AUTO_ABOVE_POINTS else 0.0


def reachable_soc(
    problem: TripProblem, tab: CandidateTable, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """Return the SOC interval reachable at each step k = 0..n [-] (module notes, "States").

    From the initial SOC and the :data:`COSTATE_CELLS` grid cells below it.
    """
    x0 = problem.soc_init
    return _soc_bounds(
        problem.powertrain,
        tab.battery_power_w,
        tab.count,
        tab.kind,
        problem.steps.dt_s,
        max(problem.soc_min, x0 - (COSTATE_CELLS + 1) * h),
        x0,
        problem.soc_min,
        problem.soc_max,
    )


def grid_ranges(
    problem: TripProblem, lo_x: np.ndarray, hi_x: np.ndarray, h: float, soc_points: int
) -> tuple[np.ndarray, np.ndarray]:
    """Turn SOC intervals into grid index ranges ``[lo_k, hi_k)`` (+ :data:`STATE_MARGIN_CELLS`)."""
    lo = np.floor((lo_x - problem.soc_min) / h).astype(np.int64) - STATE_MARGIN_CELLS
    hi = np.ceil((hi_x - problem.soc_min) / h).astype(np.int64) + 1 + STATE_MARGIN_CELLS
    lo = np.clip(lo, 0, soc_points - 1)
    return lo, np.clip(hi, lo + 1, soc_points)


def extension_cells(problem: TripProblem, tab: CandidateTable, h: float) -> int:
    """Return the cells beyond the computed states a successor can land in.

    The largest one-step SOC change of any candidate (its current at half the lowest OCV, a
    safe bound) in grid cells, + 3.
    """
    veh = problem.vehicle
    i_max = float(np.max(np.abs(tab.battery_power_w))) / (0.5 * float(np.min(veh.ocv_v)))
    i_max = max(i_max, veh.batt_max_charge_a)
    d = i_max * float(np.max(problem.steps.dt_s)) / veh.capacity_c
    return int(math.ceil(d / h)) + 3


def solve_dp(
    problem: TripProblem,
    soc_points: int,
    control_step_w: float | None,
    soc_bands: int,
    terminal: str = "free",
    objective: str = "co2",
    start_fuel_g: float = 0.0,
    soc_tube: float | None = 0.0,
    states: str = "reachable",
    centre: np.ndarray | None = None,
) -> tuple[np.ndarray, CandidateTable, dict[str, Any]]:
    """Backward recursion and forward pass; returns (rear powers, table, info dict).

    ``states``: ``"reachable"`` (the reachable SOC interval of each step, exact) or ``"all"``
    (every grid point at every step, for comparison). ``soc_tube`` > 0: only the states
    within that SOC distance of the plan of a 1401-point DP (module notes, "Tube"), or of
    ``centre`` (an SOC path per sample) when given.
    """
    tab = problem.table(control_step_w)
    steps = problem.steps
    h = (problem.soc_max - problem.soc_min) / (soc_points - 1)
    grid = problem.soc_min + h * np.arange(soc_points)
    cost = (tab.fuel_rate_g_s * steps.dt_s[:, None] * problem.fuel_co2_g_per_g).astype(np.float32)
    on = tab.fuel_rate_g_s > 0.0
    edges = band_edges_of(soc_points, soc_bands)
    start_cost = float(start_fuel_g) * problem.fuel_co2_g_per_g
    n = tab.count.shape[0]
    if states == "all":
        lo_x = np.full(n + 1, problem.soc_min)
        hi_x = np.full(n + 1, problem.soc_max)
    else:
        lo_x, hi_x = reachable_soc(problem, tab, h)
    ext = extension_cells(problem, tab, h)
    lo_r, hi_r = grid_ranges(problem, lo_x, hi_x, h, soc_points)
    # the backward pass reads the terminal cost only on the last step's states, which lie in
    # its reachable range whatever the tube: computed there only (BIG elsewhere, never read)
    end_cost = np.full(soc_points, BIG, dtype=np.float32)
    e_lo, e_hi = int(lo_r[-1]), int(hi_r[-1])
    end_cost[e_lo:e_hi] = dp_terminal_cost_g(
        problem, grid[e_lo:e_hi], terminal, objective, float(grid[1] - grid[0])
    ).astype(np.float32)
    tube = float(soc_tube or 0.0)
    coarse = None
    widened = 0
    if tube > 0.0 and centre is not None:
        coarse = np.asarray(centre, dtype=float)
    elif tube > 0.0 and soc_points > TUBE_COARSE_POINTS:
        _, _, coarse_info = solve_dp(
            problem,
            TUBE_COARSE_POINTS,
            max(TUBE_COARSE_CONTROL_STEP_W, tab.control_step_w),
            soc_bands,
            terminal,
            objective,
            start_fuel_g,
            0.0,
            states,
        )
        coarse = coarse_info["soc_path"]
    while True:
        if coarse is not None:
            t_lo = np.maximum(lo_x, coarse - tube)
            t_hi = np.minimum(hi_x, coarse + tube)
            lo, hi = grid_ranges(problem, t_lo, t_hi, h, soc_points)
        else:
            lo, hi = lo_r, hi_r
        assert e_lo <= lo[-1] and hi[-1] <= e_hi  # the terminal cost covers the last states
        out = _solve_ranges(
            problem,
            tab,
            h,
            edges,
            end_cost,
            cost,
            on,
            lo,
            hi,
            start_cost,
            ext,
            lo > lo_r,
            hi < hi_r,
        )
        if coarse is None:
            break
        # the tube holds if the plan keeps TUBE_CLEARANCE_CELLS from every edge that is the
        # tube's own (not the reachable set's or the window's)
        path_i = (out["soc_path"] - problem.soc_min) / h
        own_lo = lo > lo_r
        own_hi = hi < hi_r
        near = (own_lo & (path_i < lo + TUBE_CLEARANCE_CELLS)) | (
            own_hi & (path_i > hi - 1 - TUBE_CLEARANCE_CELLS)
        )
        if not near.any():
            break
        widened += 1
        tube *= 2.0
        if tube >= problem.soc_max - problem.soc_min:
            coarse = None
    v0f = out["v0"].astype(float)
    v_init = float(np.interp(problem.soc_init, grid, v0f))
    sizes = hi[:-1] - lo[:-1]
    info = {
        "soc_points": int(soc_points),
        "soc_step": float(h),
        "soc_bands": int(edges.size - 1),
        "control_step_w": float(tab.control_step_w),
        "candidates_max": int(tab.width),
        "policy_bytes": int(out["policy_bytes"]),
        "states_computed_fraction": float(sizes.sum() / (sizes.size * soc_points)),
        "soc_tube": float(tube) if coarse is not None else 0.0,
        "soc_tube_widened": int(widened),
        "engine_state": start_cost > 0.0,
        "predicted_co2_g": v_init if v_init < INFEASIBLE else float("inf"),
        "policy_corrections": int(out["moved"]),
        "equivalence_factor": costate_equivalence_factor(problem, grid, v0f),
        "soc_path": out["soc_path"],
    }
    return out["rear"], tab, info


def _solve_ranges(
    problem: TripProblem,
    tab: CandidateTable,
    h: float,
    edges: np.ndarray,
    end_cost: np.ndarray,
    cost: np.ndarray,
    on: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    start_cost: float,
    ext: int,
    tube_lo: np.ndarray,
    tube_hi: np.ndarray,
) -> dict[str, Any]:
    """Run one backward recursion over the states ``[lo_k, hi_k)`` and the forward pass."""
    steps = problem.steps
    sizes = hi[:-1] - lo[:-1]
    offs = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
    total = int(sizes.sum())
    pol_dtype = np.uint8 if tab.width <= 256 else np.uint16
    two = start_cost > 0.0
    pol1 = np.empty(total, dtype=pol_dtype)
    pol0 = np.empty(total if two else 1, dtype=pol_dtype)
    pt = problem.powertrain
    v0 = _backward(
        pt,
        cost,
        tab.battery_power_w,
        on,
        tab.count,
        tab.kind,
        problem.engine_motored,
        steps.dt_s,
        problem.soc_min,
        h,
        edges,
        end_cost,
        lo,
        hi,
        offs,
        start_cost,
        ext,
        tube_lo,
        tube_hi,
        pol1,
        pol0,
    )
    rear, moved, soc_path = _forward(
        pt,
        pol1,
        pol0,
        two,
        offs,
        lo,
        hi,
        tab.battery_power_w,
        tab.rear_power_w,
        tab.fuel_rate_g_s,
        tab.count,
        tab.kind,
        problem.engine_motored,
        steps.dt_s,
        problem.soc_init,
        problem.soc_min,
        problem.soc_max,
        h,
        feasible_floor(problem, tab.control_step_w),
    )
    return {
        "v0": v0,
        "rear": rear,
        "moved": moved,
        "soc_path": soc_path,
        "policy_bytes": pol1.nbytes + (pol0.nbytes if two else 0),
    }


def costate_equivalence_factor(
    problem: TripProblem, grid: np.ndarray, v0: np.ndarray
) -> float | None:
    r"""Return the equivalence factor the DP's cost-to-go implies at the start [-].

    Notes
    -----
    The co-state is the slope of the optimal cost-to-go at the initial SOC,
    :math:`\lambda = -\partial V_0/\partial x` [g CO2 per unit SOC]; per joule leaving the cells it is
    :math:`\lambda / (Q\,V_{oc}(x_0))`, and in ECMS form (eq. 4.4, fuel grams per joule of
    fuel energy)

    .. math:: s = \frac{\lambda}{Q\,V_{oc}(x_0)} \cdot \frac{Q_{lhv}}{c_{fuel}}

    -- the constant factor an ECMS would use to follow this plan while no SOC bound is active
    (Pontryagin's minimum principle; Sciarretta and Guzzella 2004). Estimated by a one-sided
    difference over the ten grid points below the start (the start is usually the top of the
    window); None if they are infeasible.
    """
    i0 = int(np.clip(np.searchsorted(grid, problem.soc_init), 1, grid.size - 1))
    lo = max(0, i0 - 10)
    if not (v0[lo] < INFEASIBLE and v0[i0] < INFEASIBLE) or i0 == lo:
        return None
    lam = -(v0[i0] - v0[lo]) / (grid[i0] - grid[lo])
    veh = problem.vehicle
    voc = float(np.interp(problem.soc_init, veh.ocv_soc, veh.ocv_v))
    return float(lam / (veh.capacity_c * voc) * veh.fuel_lhv_j_per_g / veh.fuel_co2_g_per_g)


class DpOptions(StrategyOptions):
    """Options of :class:`Dp`."""

    soc_points: int = Field(
        1401,
        ge=3,
        le=100_001,
        description="SOC grid points over [soc_min, soc_max] (thesis resolution 40,001)",
    )
    control_step_w: float | None = control_step_field(1000.0)
    soc_bands: int = Field(
        32, ge=1, le=4096, description="bands over which a control's SOC change is held constant"
    )
    terminal: str = Field(
        "floor",
        max_length=16,
        pattern=TERMINAL_PATTERN,
        description="end of the trip: floor (end at soc_min within one grid step, the "
        "charge-depletion plan), free (priced by the grid term), or a target SOC in [0, 1] "
        "written as a decimal (0.3, .3, 1)",
    )
    objective: Literal["co2", "fuel"] = Field(
        "co2", description="what the DP minimises: total CO2 or fuel"
    )
    engine_start_fuel_g: float | None = start_fuel_field()
    refine: bool | None = Field(
        None,
        description="refine the SOC grid until the CO2 converges (auto: yes unless soc_points "
        "is given): after soc_points, solve at "
        "refine_min_points (the thesis resolution) in the tube of that plan, then at twice the "
        "points (in a tube of the finer plan) until the last refinement changes the CO2 by at "
        "most refine_tolerance or refine_max_points is reached",
    )
    refine_min_points: int = Field(
        40_001, ge=3, le=100_001, description="first refinement's SOC grid points [-]"
    )
    refine_max_points: int = Field(
        80_001, ge=3, le=100_001, description="finest SOC grid a refinement may reach [-]"
    )
    refine_tolerance: float = Field(
        0.001,
        ge=0.0,
        le=0.1,
        description="relative CO2 change of the last refinement at which the DP has converged [-]",
    )
    soc_tube: float | None = Field(
        None,
        ge=0.0,
        le=1.0,
        description="half-width [-] of the SOC tube around a 1401-point DP's plan that a finer "
        "grid searches (widened x2 while the plan comes within 3 cells of its edge; 0: the "
        "whole reachable set; auto: 0.02 above 4001 points, else 0)",
    )

    @field_validator("terminal", mode="before")
    @classmethod
    def _terminal(cls, v: object) -> object:
        # the schema's pattern, checked here too so the message says what to write
        if isinstance(v, str) and v not in ("floor", "free"):
            if not re.fullmatch(TERMINAL_PATTERN, v):
                raise ValueError(
                    f"terminal must be floor, free or a SOC in [0, 1] as a decimal "
                    f"(e.g. 0.3); got {v!r}"
                )
            return str(float(v))
        return v


@register
class Dp(OptionsHolder):
    """Dynamic programming: the global CO2 optimum of the trip, the benchmark (thesis 4.2).

    Options (:class:`DpOptions`): ``soc_points`` SOC grid points over [soc_min, soc_max]
    (default 1401: a 0.05 % SOC step; the thesis resolution is >= 40,000),
    ``control_step_w`` control resolution [W] (default 1000; thesis 500), ``soc_bands``
    bands over which the SOC change of a control is held constant (module notes).
    """

    name = "dp"
    Options = DpOptions
    opts: DpOptions

    def solve(self, problem: TripProblem, *, started: float | None = None) -> StrategyResult:
        """Run the DP on ``problem`` (:meth:`simcore.strategies.base.Strategy.solve`)."""
        t0 = time.perf_counter() if started is None else started
        o = self.opts
        start_g = start_fuel_g(problem, o.engine_start_fuel_g)
        opts = self.options()
        opts["engine_start_fuel_g"] = start_g

        def run(points: int, tube: float, centre: np.ndarray | None) -> tuple[Any, Any]:
            rear, tab, info = solve_dp(
                problem,
                points,
                o.control_step_w,
                o.soc_bands,
                o.terminal,
                o.objective,
                start_g,
                tube,
                centre=centre,
            )
            path = info.pop("soc_path")
            opts["control_step_w"] = info["control_step_w"]
            res = replay(
                problem,
                rear,
                strategy=self.name,
                table=tab,
                started=t0,
                options=dict(opts),
                start_fuel_g=start_g,
                extras={"grid": info, "equivalence_factor": info["equivalence_factor"]},
            )
            return res, path

        res, path = run(o.soc_points, tube_of(o.soc_tube, o.soc_points), None)
        steps = [{"soc_points": o.soc_points, "co2_g": res.co2.co2_g}]
        change = None
        refine = ("soc_points" not in o.model_fields_set) if o.refine is None else o.refine
        if refine:
            points = max(o.refine_min_points, o.soc_points)
            tube = TUBE_AUTO
            while points > steps[-1]["soc_points"]:
                finer, fpath = run(points, tube, path)
                change = (finer.co2.co2_g - res.co2.co2_g) / res.co2.co2_g
                steps.append({"soc_points": points, "co2_g": finer.co2.co2_g})
                res, path = finer, fpath
                if abs(change) <= o.refine_tolerance or points >= o.refine_max_points:
                    break
                points = min(2 * points - 1, o.refine_max_points)
                tube = REFINE_TUBE
        res.extras["grid"]["refinements"] = steps
        res.extras["grid"]["convergence_change"] = change
        res.extras["grid"]["convergence_tolerance"] = o.refine_tolerance if refine else None
        res.extras["grid"]["converged"] = (
            None if change is None else abs(change) <= o.refine_tolerance
        )
        target = terminal_target(problem, o.terminal)
        if target is not None:
            # floor: the battery was used down to it (a trip that ends braking regenerates
            # after the floor, so the end can sit a little above); a target SOC: the end is on it
            h = res.extras["grid"]["soc_step"] + 1e-6
            if o.terminal == "floor":
                gap = float(np.min(res.soc)) - target
                reached = gap <= h
            else:
                gap = res.soc_final - target
                reached = abs(gap) <= h
            res.extras["terminal_reached"] = bool(reached)
            res.extras["terminal_gap"] = gap
        return res


def resolution_sentence(res: StrategyResult) -> str:
    """Return what a DP result's optimum rests on: its grid and the last refinement's change.

    For a plan's text ("the DP optimum ..."): the SOC points and control step of the plan, and
    whether the refinement converged (``extras["grid"]``, :meth:`Dp.solve`).
    """
    g = res.extras.get("grid", {})
    steps = g.get("refinements") or []
    head = f"DP at {g.get('soc_points', 0):,} SOC points x {g.get('control_step_w', 0):.0f} W"
    change = g.get("convergence_change")
    if change is None or len(steps) < 2:
        return head + " (no grid refinement)"
    verdict = "converged" if g.get("converged") else "not converged"
    return (
        f"{head}, {verdict}: the last refinement ({steps[-2]['soc_points']:,} -> "
        f"{steps[-1]['soc_points']:,} points) changed its CO2 by {100 * change:+.3f} % "
        f"(tolerance {100 * g['convergence_tolerance']:.2f} %)"
    )
