r"""Eco velocity.

The speed over distance that minimises a PHEV's CO2 on a road, by dynamic programming (the cloud
velocity planner of Wollaeger et al., ACC 2012, for this vehicle).

Same input as :mod:`simcore.velocity` (a road profile: limits, curves, stops, grade), same
output (a 1 Hz :class:`~simcore.cycles.DriveCycle`); the predictor says what a driver will
do, this module what a driver should do. Strategies then run on the eco cycle as on any other.

Problem
-------
Distance grid :math:`s_0 < \dots < s_N` (a uniform step ``distance_step_m`` plus every
mandatory stop), state the specific kinetic energy :math:`e = v^2/2` [J/kg] on a uniform grid
of step ``kinetic_step_j_per_kg``, constant acceleration on each segment
(:math:`a = (e_{i+1} - e_i) / \Delta s_i`, exact for the grid), and

.. math::
    \min \sum_i \Big[c_f\,H\big(\bar v_i, P_i\big) + \mu\Big]\,\Delta t_i,
    \qquad \Delta t_i = \frac{2\,\Delta s_i}{v_i + v_{i+1}},\quad
    \bar v_i = \frac{v_i + v_{i+1}}{2},\quad P_i = F(\bar v_i, a_i, \theta_i)\,\bar v_i

subject to

* :math:`v \le` every limit on the segment: the posted limit, the curve speed
  :math:`\sqrt{a_{lat}/\kappa}`, the turn and yield speeds of :mod:`simcore.velocity` (the
  predictor's caps with traffic factor 1: the eco driver may use the whole limit);
* :math:`v = 0` at the origin, the destination and every stop the predictor makes (stop
  signs always, signals by its deterministic rule), standing there for the same dwell;
* :math:`-d \le a_i \le a_{max}(v_{i+1}) = \max(a_0 - b\,v_{i+1}, a_{floor})`, the
  predictor's comfort limits for the chosen driver (``"typical"``: :math:`a_0` 1.4 m/s²,
  :math:`b` 0.040 1/s, floor 0.25 m/s², :math:`d` 1.5 m/s², sources in
  :class:`simcore.velocity.DriverParams`);
* trip time :math:`\sum \Delta t_i + \sum` dwell :math:`\le T_{budget}`.

:math:`F` is the road load of thesis eq. 3.1-3.4 and :math:`H(v, P)` the equivalent fuel rate
of the best power split at that speed and wheel power,
:math:`\min_u \dot m_f(u) + s\,V_{oc} I(u) / Q_{lhv}` (thesis eq. 4.4), over the same
candidates the strategies choose from (:func:`simcore.powertrain.build_candidates`), on a
(speed, power) grid interpolated bilinearly. So the stage cost is fuel + equivalence factor x
battery energy, and with the factor of the trip's charge-depletion plan velocity and power split
price battery energy alike.

Why a kinetic-energy grid: a uniform speed grid cannot accelerate at highway speed (a step of
0.5 m/s at 25 m/s over 10 m needs 1.25 m/s², far above the 0.25-0.4 m/s² the acceleration law
allows there), while a step in :math:`e` is a fixed acceleration quantum
``kinetic_step_j_per_kg / distance_step_m`` at every speed.

Why a Lagrange weight for the time budget (and not time in the state): the budget couples all
stages. Adding the time price :math:`\mu` [g/s] keeps the state one-dimensional, so one solve
costs :math:`O(N\,M\,T)` (nodes x states x admissible transitions, ~10 per state); the
transition costs without :math:`\mu` are computed once and each bisection step only re-runs the
recursion. Trip time falls monotonically as :math:`\mu` rises, so bisection finds the smallest
price whose profile meets the budget (:math:`\mu = 0` if the unconstrained optimum already
does). A time state would multiply the work by the number of time cells (thousands at 1 s over
a 40-minute trip). The price of this choice is the duality gap: on a discrete grid some budgets
lie between two profiles, and the one returned then arrives a little early (the report gives
both times). The budget is never overrun.

Grid and tube: the default grid (10 m, 1.25 J/kg: the same 0.125 m/s² acceleration quantum as
20 m / 2.5 J/kg, on half the segment length) is within 0.2-0.3 % CO2 of a grid 4x finer in both
steps, where 20 m / 2.5 J/kg was 2.2-2.5 % above it: its segments launch more gently (the
acceleration law holds at each segment's end speed) and its launch speeds round down to a
coarser state, so it loses seconds at every stop that must be made up by driving faster
elsewhere (resolution study in docs/benchmarks.md). The whole grid costs 4x the work of the old
one; instead it is solved in a tube, as in iterative dynamic programming (R. Luus, Iterative
Dynamic Programming, Chapman & Hall/CRC, 2000): first on the road coarsened x2 in both steps
(:meth:`EcoRoad.coarsened`, itself solved the same way while its grid is large), then on the
fine grid restricted to ``tube_j_per_kg`` of the coarse profile's :math:`v^2/2` at every node
(the price search starting from the coarse price). A profile that touches the tube's edge
where the grid goes on doubles the tube (up to :data:`TUBE_WIDENINGS` times) and the solve
says so (``options["tube_binding"]``); a budget the tube cannot meet re-centres it on the
coarse grid's fastest profile. On 315 North (43.6 mi) the tube finds the whole grid's profile
(CO2 +0.000 %) with a tenth of its transition cells, 3.5x faster. ``min_time_s`` is the fastest
profile the solve considered (in the tube: an upper bound of the grid's).

Left out: other traffic (car following, queues), signal timing (a signal the predictor stops at
is a stop here too, with its mean wait), jerk, and the SOC window (the equivalence factor prices
battery energy; the strategies enforce the window on the 1 Hz cycle).

References
----------
.. [1] M. Wollaeger, S. A. Kumar, S. Onori, D. Filev, U. Ozguner, G. Rizzoni, S. Di Cairano,
   "Cloud-computing based velocity profile generation for minimum fuel consumption: a dynamic
   programming based solution," American Control Conference, 2012 (listed in the thesis's
   front matter).
.. [2] Thesis eq. 3.1-3.4 (road load), eq. 4.4 (equivalent fuel rate), section 4.2 (DP).
.. [3] R. Bellman, Dynamic Programming, 1957.
"""

from __future__ import annotations

from simcore.eco_velocity.road import COARSE_COST_TOLERANCE as COARSE_COST_TOLERANCE
from simcore.eco_velocity.road import COARSE_PRICE_TOLERANCE as COARSE_PRICE_TOLERANCE
from simcore.eco_velocity.road import COARSE_TIME_TOLERANCE_S as COARSE_TIME_TOLERANCE_S
from simcore.eco_velocity.road import DISTANCE_STEP_M as DISTANCE_STEP_M
from simcore.eco_velocity.road import KINETIC_STEP_J_PER_KG as KINETIC_STEP_J_PER_KG
from simcore.eco_velocity.road import MIN_TIME_PRICE_G_PER_S as MIN_TIME_PRICE_G_PER_S
from simcore.eco_velocity.road import SHORT_ROAD_CELLS as SHORT_ROAD_CELLS
from simcore.eco_velocity.road import SHORT_ROAD_MAX_REFINE as SHORT_ROAD_MAX_REFINE
from simcore.eco_velocity.road import SURFACE_POWER_STEP_W as SURFACE_POWER_STEP_W
from simcore.eco_velocity.road import SURFACE_SPEED_STEP_MPS as SURFACE_SPEED_STEP_MPS
from simcore.eco_velocity.road import TIME_TOLERANCE_FRACTION as TIME_TOLERANCE_FRACTION
from simcore.eco_velocity.road import TUBE_J_PER_KG as TUBE_J_PER_KG
from simcore.eco_velocity.road import TUBE_MIN_CELLS as TUBE_MIN_CELLS
from simcore.eco_velocity.road import TUBE_WIDENINGS as TUBE_WIDENINGS
from simcore.eco_velocity.road import EcoRoad as EcoRoad
from simcore.eco_velocity.road import EcoVelocity as EcoVelocity
from simcore.eco_velocity.road import EcoVelocityError as EcoVelocityError
from simcore.eco_velocity.road import TimeBudgetError as TimeBudgetError
from simcore.eco_velocity.road import _full_limit_driver as _full_limit_driver
from simcore.eco_velocity.road import _range_min as _range_min
from simcore.eco_velocity.road import _segment_mean as _segment_mean
from simcore.eco_velocity.road import eco_road as eco_road
from simcore.eco_velocity.road import eco_road_from_constraints as eco_road_from_constraints
from simcore.eco_velocity.solve import TransitionTables as TransitionTables
from simcore.eco_velocity.solve import _budget_message as _budget_message
from simcore.eco_velocity.solve import _coarse_solution as _coarse_solution
from simcore.eco_velocity.solve import _cycle_from_nodes as _cycle_from_nodes
from simcore.eco_velocity.solve import _grid_cells as _grid_cells
from simcore.eco_velocity.solve import _GridSolution as _GridSolution
from simcore.eco_velocity.solve import _price_search as _price_search
from simcore.eco_velocity.solve import _Solution as _Solution
from simcore.eco_velocity.solve import _solve_grid as _solve_grid
from simcore.eco_velocity.solve import _solve_in_tube as _solve_in_tube
from simcore.eco_velocity.solve import _standstill_rate_g_s as _standstill_rate_g_s
from simcore.eco_velocity.solve import _state_of as _state_of
from simcore.eco_velocity.solve import _tube_band as _tube_band
from simcore.eco_velocity.solve import _tube_binding as _tube_binding
from simcore.eco_velocity.solve import _tube_solve as _tube_solve
from simcore.eco_velocity.solve import eco_velocity as eco_velocity
from simcore.eco_velocity.solve import short_road_refinement as short_road_refinement
from simcore.eco_velocity.solve import transition_tables as transition_tables
from simcore.eco_velocity.surface import _HULL_CACHE_SIZE as _HULL_CACHE_SIZE
from simcore.eco_velocity.surface import _HULLS as _HULLS
from simcore.eco_velocity.surface import cost_surface as cost_surface

__all__ = [
    "EcoRoad",
    "EcoVelocity",
    "EcoVelocityError",
    "TimeBudgetError",
    "eco_road",
    "eco_road_from_constraints",
    "eco_velocity",
    "short_road_refinement",
]
