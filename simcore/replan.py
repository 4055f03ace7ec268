r"""Re-planning on the way.

The equivalence factor of the charge-depletion plan for the rest of the trip and that plan's
SOC path (the reference handed to the vehicle), and the SOC reference of thesis eq. 4.6 from
where the vehicle is.

Notes
-----
**SOC reference.** Eq. 4.6 makes the reference linear in distance from the initial SOC to the
floor at the destination. Re-anchored at the vehicle's distance :math:`d_0` and SOC
:math:`SOC_0`, the reference for the rest of a trip of length :math:`D` is

.. math:: SOC_{ref}(d) = SOC_0 - \frac{d - d_0}{D - d_0}\,(SOC_0 - SOC_{min}),
          \qquad d_0 \le d \le D

so a vehicle that used more energy than planned gets a shallower reference (it spends less per
metre from now on), one that used less a steeper one.

**Reachable reference.** Eq. 4.6 can ask for more than the vehicle can give: where the end of
the trip needs more energy per metre than its average (315 North, 24.9 mi as bundled: the line
from the SOC at 95 % of the trip to the floor needs 0.0349 SOC, driving all-electric there
spends at most 0.0332), a vehicle that tracks the line arrives above the floor however it sets
its factor. :func:`floor_reach_soc` is the
highest SOC at each point from which the floor can still be reached (all-electric from there
on: the backward recursion :math:`U_N = SOC_{end}`, :math:`U_k = \\max(x, SOC_{end})` with
:math:`\\mathrm{step}_k(x) = U_{k+1}`, the same battery model as the replay).
:func:`reachable_soc_reference` is :math:`\\min(SOC_{ref}^{4.6}(d), U(d))`: eq. 4.6 wherever
it can be followed, the all-electric bound where it cannot (on 315 North from 90.3 % of the
trip on).

**Equivalence factor.** By Pontryagin's minimum principle the co-state of the SOC is nearly
constant when the OCV and resistance vary little with SOC (LFP: about 3 % over the window),
so the charge-depletion optimum is an ECMS with one constant factor :math:`s^*`, the one whose
run ends at the floor (Serrao, Onori, Rizzoni 2011). :func:`charge_depletion_factor` finds it by
bisection on the constant-factor ECMS (no penalty weight) over the rest of the trip, the one
the vehicle runs (:class:`simcore.strategies.ecms.Ecms`, the same kernels): at each traction
step the candidate :math:`u` minimising

.. math:: \dot m_f(u) + s\,\frac{P_{chem}(u)}{Q_{lhv}}
          + [\dot m_f(u) > 0]\,[\text{engine off}]\,\frac{m_{start}}{\Delta t}

(thesis eq. 4.4 plus the start fuel :math:`m_{start}` [g], ``engine.start_fuel_idle_s`` s of
idle fuel, 2.27 g for the Challenge X, spread over the step), the engine state carried by the
start rule of :func:`simcore.problem.engine_on_after` (off at the start of the rest). The
final SOC falls as :math:`s` falls (cheaper battery energy, more of it used; checked by a
brute-force scan of :math:`s` with full strategy runs in
``tests/simcore/test_charge_depletion_factor.py``). If even :math:`s = 0` (battery energy
free) cannot reach the floor, the rest lies within the all-electric range: the plan then
depletes as far as it can, and the factor is the largest whose run still ends within 0.005 of
that lowest reachable SOC (the price at which the engine is not yet worth starting), flagged
``within_all_electric_range``. The start cost matters: the ECMS that pays starts, run at the
factor found with free starts, also ends at the floor but starts the engine far more often
(UDDS x 4, 29.8 mi, floor 0.25: at 2.71, 109 starts, 1062 g of fuel, 6703 g CO2; at the
factor found with the start cost, 3.21: 36 starts, 878 g, 6171 g; 315 North: at 2.45, 42
starts and 4859 g; at 2.62, 4 starts and 4458 g; 315 North x 7, 43.6 mi: 2.61 against 3.10).

**The plan's SOC path as the reference.** The run at :math:`s^*` has a SOC path
(``ChargeDepletionFactor.soc_path``); :func:`plan_soc_reference` hands it out as the re-plan's
reference. The vehicle's A-ECMS (eq. 4.7, :math:`k_p` = 2 per 1 s update) integrates its SOC
error against the reference, so given eq. 4.6's line, which the constant-factor optimum does
not follow, its factor winds up on the difference: on 315 North with the start cost, 0.002 to
0.005 below the line for 290 s took :math:`s` from 2.62 to 3.78, and the engine, once started,
charged the battery at 25-40 kW (232 g of fuel charging in the first four of 10 legs; with free
starts the engine comes on at moderate loads and the SOC stays on the line). Given the plan's
own path, the SOC error stays 0 while the vehicle drives as predicted and the factor stays
:math:`s^*`; a vehicle that drives otherwise reports, and the next re-plan starts a new path.
Measured with the vehicle's start cost (``scripts/replan_legs.py``, 315 North): re-planned in
10 legs, the drive lands at 0.2590 with 4459 g CO2 and 4 starts, within 0.02 % of the
constant-factor plan made at the start (0.2580, 4458 g, 4 starts) and 0.54 % of DP (0.2518,
4435 g, 2 starts; its co-state factor 2.50, :math:`s^*` = 2.62); one A-ECMS run over the whole
trip from :math:`s^*` on eq. 4.6 ends at 0.2537 with 4660 g (12 starts), on the capped line at
0.2536 with 4621 g.

References
----------
.. [1] Thesis eq. 4.6 (SOC reference), eq. 4.7 (A-ECMS) and section 4.3.
.. [2] L. Serrao, S. Onori, G. Rizzoni, "A comparative analysis of energy management strategies
   for hybrid electric vehicles," Journal of Dynamic Systems, Measurement, and Control 133(3),
   031012, 2011 (ECMS as the PMP solution with constant co-state).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numba import njit

from simcore.problem import TripProblem, step_soc
from simcore.strategies._kernels import causal_pick, engine_state_after

__all__ = [
    "ChargeDepletionFactor",
    "ReferencedProblem",
    "charge_depletion_factor",
    "floor_reach_soc",
    "plan_soc_reference",
    "reachable_soc_reference",
    "soc_reference",
    "with_soc_reference",
]

#: The bisection ends when the factor's bracket is this narrow [-].
FACTOR_TOLERANCE = 1e-3
#: A final SOC this close above the floor counts as reaching it (the strategies keep a 0.002
#: reserve, and the last standstill drains a little more) [-].
FLOOR_MARGIN = 0.01
#: Out of reach of the floor, the target is the lowest final SOC (free battery energy) plus this [-].
REACHABLE_MARGIN = 0.005


def soc_reference(
    distance_m: Any,
    *,
    distance_now_m: float,
    soc_now: float,
    trip_distance_m: float,
    soc_final: float,
) -> np.ndarray:
    """SOC reference from the vehicle's position to the destination (module Notes) [-].

    Parameters
    ----------
    distance_m : array_like [m]
        Distances along the trip at which to evaluate the reference.
    distance_now_m : float [m]
        Where the vehicle is.
    soc_now : float [-]
        Its SOC there.
    trip_distance_m : float [m]
        Length of the whole trip.
    soc_final : float [-]
        The SOC to reach at the destination (the floor).

    Returns
    -------
    numpy.ndarray
        The reference; ``soc_now`` before ``distance_now_m``, ``soc_final`` at and after the end.
    """
    d = np.asarray(distance_m, dtype=float)
    rest = float(trip_distance_m) - float(distance_now_m)
    if rest <= 0:
        return np.full_like(d, float(soc_final))
    frac = np.clip((d - distance_now_m) / rest, 0.0, 1.0)
    return soc_now - frac * (soc_now - soc_final)


@njit(cache=True)
def _floor_reach(
    pt: np.ndarray,
    batt: np.ndarray,
    kind: np.ndarray,
    dt: np.ndarray,
    soc_end: float,
    soc_max: float,
) -> np.ndarray:
    """Return the all-electric reach bound (:func:`floor_reach_soc`), the numba loop."""
    n = kind.shape[0]
    u = np.empty(n + 1)
    u[n] = soc_end
    for k in range(n - 1, -1, -1):
        x = u[k + 1]
        for _ in range(4):  # fixed point of x = U_{k+1} + (x - step(x)); the map is near identity
            x = x + (u[k + 1] - step_soc(pt, kind[k], batt[k, 0], x, dt[k], soc_max))
        # never below the end: the SOC may not pass under the floor and climb back by
        # regeneration, so from the floor itself the end is reached (a trip that ends braking
        # then ends a little above it, as every strategy does)
        u[k] = x if x > soc_end else soc_end
    return u


def floor_reach_soc(problem: TripProblem, soc_end: float | None = None) -> np.ndarray:
    """Return the highest SOC at each sample from which ``soc_end`` can still be reached [-].

    ``soc_end`` defaults to the floor; the bound is reached by the end of the trip (module
    Notes); shape ``(n_samples,)``. Each step is driven as electrically as the powertrain allows (the candidate table's first
    candidate: all-electric when the motor meets the demand, else the motor at its limit);
    braking and standstill steps regenerate or drain as they must, so the bound is the
    all-electric drive run backwards. Above ``soc_max`` the value is not capped (the bound
    then does not bind). Cached per problem and end SOC.
    """
    end = problem.soc_min if soc_end is None else float(soc_end)
    cache = problem.__dict__.setdefault("_derived", {})
    key = ("floor_reach", round(end, 9))
    if key not in cache:
        tab = problem.table()
        cache[key] = _floor_reach(
            problem.powertrain,
            tab.battery_power_w,
            tab.kind,
            problem.steps.dt_s,
            end,
            problem.soc_max,
        )
    return cache[key]


def reachable_soc_reference(
    problem: TripProblem,
    distance_m: Any,
    *,
    from_step: int,
    soc_now: float,
    distance_now_m: float | None = None,
) -> np.ndarray:
    """Return the re-plan's SOC reference at trip distances ``distance_m`` [-] (module Notes).

    Eq. 4.6 from ``soc_now`` at ``distance_now_m`` (default: the start of step ``from_step``,
    the first step of the rest) to the end SOC the rest allows
    (:meth:`TripProblem.soc_ref_end_from`: the floor, or the all-electric end when the floor
    is out of reach), capped by :func:`floor_reach_soc` for that end.
    """
    d = np.asarray(distance_m, dtype=float)
    k = int(np.clip(from_step, 0, problem.steps.dt_s.size))
    dist = problem.cycle.distance_m
    d_now = float(dist[k]) if distance_now_m is None else float(distance_now_m)
    end = problem.soc_ref_end_from(k, soc_now)
    lin = soc_reference(
        d,
        distance_now_m=d_now,
        soc_now=soc_now,
        trip_distance_m=problem.trip_distance_m,
        soc_final=end,
    )
    if end > problem.soc_min + 1e-12:  # out of reach: the bound from the rest's own end
        u = np.full(dist.size, np.inf)
        u[k:] = _floor_reach(
            problem.powertrain,
            problem.table().battery_power_w[k:],
            problem.table().kind[k:],
            problem.steps.dt_s[k:],
            end,
            problem.soc_max,
        )
    else:
        u = floor_reach_soc(problem, end)
    # the reference starts where the vehicle is (at the bound itself the floor is just in reach)
    # (and not below its end: regeneration late in the rest can take the bound under it)
    capped = np.maximum(np.minimum(lin, np.interp(d, dist, u)), end)
    return np.where(d <= d_now, lin, capped)


@dataclass
class ReferencedProblem(TripProblem):
    """A :class:`TripProblem` whose SOC reference is a given curve instead of eq. 4.6.

    The curve is a re-plan's, handed to the vehicle: ``reference_distance_m`` [m] along this
    problem's cycle and ``reference_soc`` [-], linear between the points (constant beyond the
    ends).
    """

    reference_distance_m: np.ndarray | None = None
    reference_soc: np.ndarray | None = None

    def soc_ref(self, distance_m: np.ndarray) -> np.ndarray:
        """Return the given reference at ``distance_m`` [-] (eq. 4.6 when none is given)."""
        if self.reference_distance_m is None or self.reference_soc is None:
            return super().soc_ref(distance_m)
        return np.interp(
            np.asarray(distance_m, dtype=float), self.reference_distance_m, self.reference_soc
        )


def with_soc_reference(problem: TripProblem, distance_m: Any, soc: Any) -> ReferencedProblem:
    """Return ``problem`` with the SOC reference ``soc`` at ``distance_m`` along its cycle.

    The candidate tables are shared, not rebuilt.
    """
    d = np.asarray(distance_m, dtype=float)
    r = np.asarray(soc, dtype=float)
    if d.ndim != 1 or d.shape != r.shape or d.size < 2 or np.any(np.diff(d) < 0):
        raise ValueError("a reference needs matching 1-D distance and SOC arrays, distance rising")
    base = {f.name: getattr(problem, f.name) for f in fields(TripProblem)}
    return ReferencedProblem(**base, reference_distance_m=d, reference_soc=r)


@dataclass(frozen=True)
class ChargeDepletionFactor:
    """The constant equivalence factor of a charge-depletion plan.

    ``equivalence_factor`` [-]; ``soc_final`` the constant-factor ECMS's final SOC with it;
    ``within_all_electric_range`` True when even free battery energy cannot reach the floor
    (then the factor aims at the lowest reachable SOC); ``runs`` the ECMS runs it took;
    ``soc_path`` [-] that run's SOC at every sample from the search's first step to the end
    (the plan's SOC trajectory; ``soc_path[0]`` is the SOC it started from).
    """

    equivalence_factor: float
    soc_final: float
    within_all_electric_range: bool
    runs: int
    soc_path: np.ndarray = field(repr=False, compare=False)

    def summary(self) -> dict[str, Any]:
        """Return the factor, the end SOC, the all-electric flag and the run count as plain data."""
        return {
            "equivalence_factor": self.equivalence_factor,
            "soc_final": self.soc_final,
            "within_all_electric_range": self.within_all_electric_range,
            "runs": self.runs,
        }


# Numba (cache=True) does not notice a change to a kernel imported from another file: after
# changing step_soc or engine_on_after (simcore/problem.py) or causal_pick /
# engine_state_after (simcore/strategies/_kernels.py), change this file too, or clear
# __pycache__/*.nb*.
@njit(cache=True)
def _ecms_soc_path(
    pt: np.ndarray,
    fuel: np.ndarray,
    chem: np.ndarray,
    batt: np.ndarray,
    count: np.ndarray,
    kind: np.ndarray,
    motored: np.ndarray,
    dt: np.ndarray,
    k0: int,
    soc0: float,
    soc_min: float,
    soc_max: float,
    lam: float,
    start_g: float,
    min_on: float,
) -> np.ndarray:
    """Return the SOC path of constant-factor ECMS (no penalty) from step ``k0`` at ``soc0``.

    The SOC at samples ``k0`` to the end (``soc0`` first).

    The choice of :class:`simcore.strategies.ecms.Ecms` step by step (its kernels
    :func:`~simcore.strategies._kernels.causal_pick` and
    :func:`~simcore.strategies._kernels.engine_state_after`: the start cost ``start_g`` [g]
    and the minimum on-time ``min_on`` [s] on the engine state, the engine off at ``k0``),
    without the replay.
    """
    n = count.shape[0]
    path = np.empty(n + 1 - k0)
    path[0] = soc0
    soc = soc0
    on = False
    on_s = 0.0
    for k in range(k0, n):
        j = causal_pick(
            pt,
            k,
            fuel,
            chem,
            batt,
            count,
            kind,
            dt,
            soc,
            lam,
            soc_min,
            soc_max,
            on,
            on_s,
            start_g,
            min_on,
        )
        on, on_s = engine_state_after(fuel[k, j], dt[k], on, on_s, kind[k], motored[k])
        soc = step_soc(pt, kind[k], batt[k, j], soc, dt[k], soc_max)
        path[k + 1 - k0] = soc
    return path


def _guess_bracket(
    run: Callable[[float], np.ndarray],
    guess: float | None,
    target: float,
    s_max: float,
    width: float = 0.25,
) -> tuple[float, float, np.ndarray | None, np.ndarray | None]:
    """Return ``(lo, hi, path_lo, path_hi)`` after the runs at ``guess -+ width``.

    A run ending at or below ``target`` moves ``lo`` up to its factor, one ending above moves
    ``hi`` down (and the second run is skipped); the paths are None where no run was made.
    A first bracket narrower than 0.25 that misses widens x4 on the side of the answer while
    it is still narrower than 0.25 (a re-plan's guess is close; when it is not, two more runs
    instead of a search from 0 or ``s_max``).
    """
    lo, hi = 0.0, s_max
    path_lo: np.ndarray | None = None
    path_hi: np.ndarray | None = None
    if guess is None or not width < guess < s_max - width:
        return lo, hi, path_lo, path_hi
    w = width
    while True:  # below the guess
        path = run(guess - w)
        if path[-1] <= target:
            lo, path_lo = guess - w, path
            break
        hi, path_hi = guess - w, path
        w *= 4.0
        if w > 0.25 + 1e-12 or guess - w <= 0.0:
            return lo, hi, path_lo, path_hi
    if path_hi is not None:  # bracketed below the guess
        return lo, hi, path_lo, path_hi
    w = width
    while True:  # above the guess
        path = run(guess + w)
        if path[-1] > target:
            return lo, guess + w, path_lo, path
        lo, path_lo = guess + w, path
        w *= 4.0
        if w > 0.25 + 1e-12 or guess + w >= s_max:
            return lo, hi, path_lo, path_hi


def charge_depletion_factor(
    problem: TripProblem,
    *,
    from_step: int = 0,
    soc_now: float | None = None,
    s_max: float = 20.0,
    tolerance: float = FACTOR_TOLERANCE,
    soc_margin: float = 0.002,
    guess: float | None = None,
    engine_start_fuel_g: float | None = None,
    min_engine_on_s: float = 0.0,
    guess_width: float = 0.25,
) -> ChargeDepletionFactor:
    """Return the constant factor whose ECMS run ends at the floor (module Notes).

    Parameters
    ----------
    problem : simcore.problem.TripProblem
        The trip: its cycle, candidate table and ``soc_min`` (the floor).
    from_step : int
        First step of the rest of the trip (re-planning on the way; 0: the whole trip).
    soc_now : float [-], optional
        SOC at ``from_step`` (default the problem's ``soc_init``).
    s_max : float [-]
        Upper end of the search; a trip that cannot be driven down to the floor even at this
        factor gets ``s_max``.
    tolerance : float [-]
        Width of the final bracket.
    soc_margin : float [-]
        Reserve above the floor the ECMS keeps (as the strategies' ``soc_margin``).
    guess : float [-], optional
        A factor near the answer (the last one, when re-planning): the search brackets
        ``guess +- guess_width`` first and widens only if the answer lies outside.
    engine_start_fuel_g : float [g], optional
        Fuel of one engine start, weighed by the ECMS runs as the strategies'
        ``engine_start_fuel_g`` (default the vehicle's,
        :func:`simcore.strategies._kernels.start_fuel_g`; 0: free starts).
    min_engine_on_s : float [s]
        Minimum engine on-time after a start (the strategies' ``min_engine_on_s``).
    guess_width : float [-]
        Half-width of the first bracket around ``guess`` (0.25; a re-plan a report after the
        last one, whose factor barely moved, uses less: fewer runs, the same tolerance).

    Notes
    -----
    The runs choose from the problem's candidate table exactly as
    :class:`simcore.strategies.ecms.Ecms` with ``penalty=False`` and the same start fuel and
    minimum on-time does (the same kernels: the equivalent fuel rate of eq. 4.4 plus the start
    fuel spread over the step on the engine-on candidates while the engine is off, the start
    rule of :func:`simcore.problem.engine_on_after`; the engine is off at ``from_step``),
    without replaying the power flows, so a whole bisection costs a few milliseconds once the
    table exists.
    """
    from simcore.strategies._kernels import (
        chemical_power_table_w,
        co2_parity_equivalence_factor,
        start_fuel_g,
    )

    tab = problem.table()
    veh = problem.vehicle
    chem = chemical_power_table_w(problem, tab)
    start_g = start_fuel_g(problem, engine_start_fuel_g)
    soc0 = problem.soc_init if soc_now is None else float(soc_now)
    k0 = int(from_step)
    target = problem.soc_min + FLOOR_MARGIN
    done: dict[float, np.ndarray] = {}  # the runs made, by factor (a bracket may be re-used)

    def run(s: float) -> np.ndarray:
        if s not in done:
            done[s] = _ecms_soc_path(
                problem.powertrain,
                tab.fuel_rate_g_s,
                chem,
                tab.battery_power_w,
                tab.count,
                tab.kind,
                problem.engine_motored,
                problem.steps.dt_s,
                k0,
                soc0,
                problem.soc_min + soc_margin,
                problem.soc_max,
                s / veh.fuel_lhv_j_per_g,
                start_g,
                float(min_engine_on_s),
            )
        return done[s]

    def result(s: float, path: np.ndarray, within: bool) -> ChargeDepletionFactor:
        return ChargeDepletionFactor(float(s), float(path[-1]), within, len(done), path)

    if soc0 <= target:  # at the floor already: charge sustaining from here
        s = co2_parity_equivalence_factor(problem)
        return result(s, run(s), False)
    # the bracket: soc_final(lo) <= target < soc_final(hi); a guess brackets +- 0.25 first
    lo, hi, path_lo, path_hi = _guess_bracket(run, guess, target, float(s_max), guess_width)
    within_aer = False
    if path_lo is None:  # nothing reached the floor yet: does free battery energy reach it?
        path_lo = run(0.0)
        lo = 0.0
        within_aer = bool(path_lo[-1] > target)
        if within_aer:  # out of reach: deplete as far as free battery energy would
            target = float(path_lo[-1]) + REACHABLE_MARGIN
            lo, hi, path_g, path_hi = _guess_bracket(run, guess, target, float(s_max), guess_width)
            path_lo = path_lo if path_g is None else path_g
    if path_hi is None:
        path_hi = run(s_max)
        if path_hi[-1] <= target:
            return result(s_max, path_hi, within_aer)
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        path_mid = run(mid)
        if path_mid[-1] <= target:
            lo, path_lo = mid, path_mid
        else:
            hi = mid
    return result(lo, path_lo, within_aer)


def plan_soc_reference(
    problem: TripProblem,
    distance_m: Any,
    plan: ChargeDepletionFactor,
    *,
    from_step: int = 0,
    distance_now_m: float | None = None,
) -> np.ndarray:
    """Return the charge-depletion plan's SOC at trip distances ``distance_m`` [-].

    ``plan`` is :func:`charge_depletion_factor`'s answer from ``from_step``; its ``soc_path``
    (the constant-factor ECMS run at the factor) is interpolated linearly in distance along
    the problem's cycle. The path starts where the vehicle is: its first point is placed at
    ``distance_now_m`` (default the sample ``from_step``), and every distance before that gets
    the SOC the plan started from.

    Notes
    -----
    This is the reference to hand an A-ECMS (thesis eq. 4.7) that starts from the plan's
    factor: while the vehicle drives as predicted its SOC error stays 0, so the factor stays
    the plan's; eq. 4.6's line is not the path the constant-factor optimum follows, and the
    integrating feedback of eq. 4.7 winds up on the difference (module Notes).
    """
    d = np.asarray(distance_m, dtype=float)
    path = np.asarray(plan.soc_path, dtype=float)
    k = int(np.clip(from_step, 0, problem.cycle.distance_m.size - 1))
    xp = np.array(problem.cycle.distance_m[k : k + path.size], dtype=float)
    if distance_now_m is not None and xp.size > 1:
        xp[0] = min(max(xp[0], float(distance_now_m)), xp[1])
    elif distance_now_m is not None:
        xp[0] = float(distance_now_m)
    return np.interp(d, xp, path)
