"""What the strategies share, in one module they all import (no strategy imports another).

Numba kernels: the SOC window as a battery power range (:func:`power_window_w`), the ECMS
choice of one step (:func:`ecms_pick`), the A-ECMS loop with an optional preview horizon
(:func:`adaptive_ecms`, used by ``aecms`` and ``aecms_preview``), and the DP forward pass
(:func:`apply_policy`, used by ``dp`` and its NumPy yardstick). Python helpers: the
equivalent battery power of the candidates (:func:`chemical_power_w`,
:func:`chemical_power_table_w`), the equivalence factor at CO2 parity and the DP terminal
cost (:func:`terminal_cost_g`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from simcore.components import layout as L
from simcore.components.battery import ocv_v
from simcore.problem import TripProblem, engine_on_after, step_soc

if TYPE_CHECKING:
    from simcore.powertrain import CandidateTable
    from simcore.vehicle import Vehicle

# Numba (cache=True) does not notice a change to a kernel imported from another file: after
# changing step_soc or engine_on_after (simcore/problem.py), change this file too, or clear
# __pycache__/*.nb*.


@njit(cache=True)
def power_window_w(
    pt: np.ndarray, soc: float, dt: float, soc_min: float, soc_max: float
) -> tuple[float, float]:
    r"""Battery terminal power range [W] that keeps the next SOC inside [soc_min, soc_max].

    Notes
    -----
    From the Rint model (eq. 3.5-3.6) the current that lands exactly on a bound is
    :math:`I = (SOC - SOC_b) Q / \Delta t` and its power :math:`P = V_{oc} I - I^2 R`.
    """
    voc = ocv_v(pt, soc)
    i_hi = (soc - soc_min) * pt[L.CAPACITY_C] / dt
    if i_hi > 0.0:
        i_hi = min(i_hi, voc / (2.0 * pt[L.R_DISCHARGE_OHM]))
        p_hi = voc * i_hi - i_hi * i_hi * pt[L.R_DISCHARGE_OHM]
    else:
        p_hi = voc * i_hi - i_hi * i_hi * pt[L.R_CHARGE_OHM]
    i_lo = (soc - soc_max) * pt[L.CAPACITY_C] / dt
    if i_lo < 0.0:
        p_lo = voc * i_lo - i_lo * i_lo * pt[L.R_CHARGE_OHM]
    else:
        p_lo = voc * i_lo - i_lo * i_lo * pt[L.R_DISCHARGE_OHM]
    return p_lo, p_hi


@njit(cache=True)
def _soc_gain(
    pt: np.ndarray, kind: int, p_w: float, soc: float, dt: float, soc_max: float
) -> float:
    """SOC change of one step at terminal power ``p_w`` from ``soc`` (step_soc's update) [-]."""
    return step_soc(pt, kind, p_w, soc, dt, soc_max) - soc


@njit(cache=True)
def feasible_floor_soc(
    pt: np.ndarray,
    batt: np.ndarray,
    count: np.ndarray,
    kind: np.ndarray,
    dt: np.ndarray,
    soc_min: float,
    soc_max: float,
) -> np.ndarray:
    r"""Lowest SOC at each sample from which the rest of the trip can keep ``soc >= soc_min`` [-].

    Notes
    -----
    Backward over the steps with the least-discharging choice of each: the candidate of least
    battery power on a traction step; the one candidate of a braking step (no choice); on a
    standstill the engine idling and the BAS charging at its rating
    (:func:`simcore.powertrain.standstill_charge_flows`, battery power
    :math:`P_{aux} - P_{BAS,max}`). With :math:`\Delta(x)` the SOC change of that choice from
    :math:`x` (:func:`simcore.problem.step_soc`),

    .. math:: r_N = SOC_{min}, \qquad r_k = \max\bigl(SOC_{min},\; r_{k+1} - \Delta(x_k)\bigr)

    with :math:`x_k` solving :math:`x_k + \Delta(x_k) = r_{k+1}` by two fixed-point passes
    (:math:`\Delta` depends on :math:`x` only through :math:`V_{oc}`, a 3 % change over the
    window). A drain is widened by 1e-6 relative + 1e-12 and a gain narrowed by 1e-6 relative,
    so the bound errs on the safe side. A step whose choice stays above :math:`r_{k+1}` keeps
    every later step feasible: the floor holds *exactly* if every choice does (issue #23
    item 4: after a long stop the first launch steps drain the battery, the rear motor
    generating less than the accessories draw at a few m/s, and a braking step at speed can
    drain too).
    """
    n = count.shape[0]
    r = np.empty(n + 1)
    r[n] = soc_min
    for k in range(n - 1, -1, -1):
        p = batt[k, 0]
        for j in range(1, count[k]):
            if batt[k, j] < p:
                p = batt[k, j]
        if kind[k] == 0:
            p = min(p, pt[L.AUX_W] - pt[L.BAS_MAX_POWER_W])
        kk = 2 if kind[k] == 0 else kind[k]  # standstill charging is not cut back (replay)
        target = r[k + 1]
        x = target
        for _ in range(2):
            x = target - _soc_gain(pt, kk, p, x, dt[k], soc_max)
        d = _soc_gain(pt, kk, p, x, dt[k], soc_max)
        if d < 0.0:
            d = d * (1.0 + 1e-6) - 1e-12
        else:
            d = d * (1.0 - 1e-6)
        r[k] = max(soc_min, target - d)
    return r


def feasible_floor(problem: TripProblem, control_step_w: float | None = None) -> np.ndarray:
    """:func:`feasible_floor_soc` of a trip at a control resolution [-], shape (n_steps + 1,)."""
    tab = problem.table(control_step_w)
    return feasible_floor_soc(
        problem.powertrain,
        tab.battery_power_w,
        tab.count,
        tab.kind,
        problem.steps.dt_s,
        problem.soc_min,
        problem.soc_max,
    )


@njit(cache=True)
def standstill_charge_to_w(pt: np.ndarray, soc: float, dt: float, soc_target: float) -> float:
    """BAS charge power [W] of an idling standstill step that lands the SOC on ``soc_target``.

    At least the accessories' power (the battery gives nothing), at most the BAS rating
    (:func:`simcore.powertrain.standstill_charge_flows` caps it there).
    """
    _, p_hi = power_window_w(pt, soc, dt, soc_target, 1.0)
    return pt[L.AUX_W] - min(p_hi, 0.0)


@njit(cache=True)
def ecms_pick(  # noqa: C901 - one numba kernel: the held and the free choice in one pass each
    fuel: np.ndarray,
    chem: np.ndarray,
    batt: np.ndarray,
    count: int,
    lam: float,
    p_lo: float,
    p_hi: float,
    start_rate: float = 0.0,
    hold: bool = False,
) -> int:
    """Index of the candidate minimising ``fuel + lam * chem`` within the power window.

    ``fuel`` [g/s], ``chem`` [W] equivalent battery power, ``lam`` [g/J] = s / Q_lhv.
    ``start_rate`` [g/s] is added to the engine-on candidates (fuel > 0): the start cost over
    this step when the engine was off before it (0 when it was on). ``hold`` (minimum on-time):
    only engine-on candidates, if one keeps the window. If no candidate keeps the SOC in its
    window, the one drawing the least battery power.
    """
    best = -1
    best_cost = math.inf
    if hold:
        for j in range(count):
            p = batt[j]
            if p > p_hi or p < p_lo or fuel[j] <= 0.0:
                continue
            c = fuel[j] + lam * chem[j]
            if c < best_cost:
                best_cost = c
                best = j
        if best >= 0:
            return best
    for j in range(count):
        p = batt[j]
        if p > p_hi or p < p_lo:
            continue
        c = fuel[j] + lam * chem[j]
        if fuel[j] > 0.0:
            c += start_rate
        if c < best_cost:
            best_cost = c
            best = j
    if best < 0:
        best = 0
        for j in range(1, count):
            if batt[j] < batt[best]:
                best = j
    return best


@njit(cache=True)
def engine_state_after(
    fuel_g_s: float, dt: float, was_on: bool, on_since_s: float, kind: int, motored: bool
) -> tuple[bool, float]:
    """Return the engine state after a step: ``(on, time since the last start [s])``.

    On means running or spinning, by the rule of :func:`simcore.problem.engine_on_after`
    (the one :attr:`simcore.problem.StrategyResult.engine_starts` counts with): fuel flows,
    or a braking step motors the fuel-cut engine (``motored``,
    :attr:`simcore.problem.TripProblem.engine_motored`), or a braking step without motoring
    leaves it as it was; off after any other step without fuel. A start is fuel while off.
    The time since the start accumulates across braking steps while the engine turns (the
    minimum on-time counts them); an engine spun up from off by the wheels was not started,
    so it has no minimum on-time to hold (``inf``).
    """
    fuel_on = fuel_g_s > 0.0
    on = engine_on_after(kind, fuel_on, motored, was_on)
    if not on:
        return False, 0.0
    if not was_on:
        return True, dt if fuel_on else math.inf
    return True, on_since_s + dt


@njit(cache=True)
def standstill_pick(
    pt: np.ndarray,
    batt: np.ndarray,
    count: int,
    soc: float,
    dt: float,
    soc_floor: float,
    soc_max: float,
) -> int:
    """Candidate of a standstill step for a causal strategy.

    Engine off (0) unless the accessory drain would take the SOC below ``soc_floor``; then the
    engine idles and the BAS covers the accessories (1), as a charge-sustaining mode holds its
    floor.
    """
    if count > 1 and step_soc(pt, 0, batt[0], soc, dt, soc_max) < soc_floor:
        return 1
    return 0


@njit(cache=True)
def causal_pick(
    pt: np.ndarray,
    k: int,
    fuel: np.ndarray,
    chem: np.ndarray,
    batt: np.ndarray,
    count: np.ndarray,
    kind: np.ndarray,
    dt: np.ndarray,
    soc: float,
    lam: float,
    soc_min: float,
    soc_max: float,
    on: bool,
    on_s: float,
    start_g: float,
    min_on: float,
) -> int:
    """Choose one step of an ECMS-family strategy with the engine state.

    The engine state carries the start cost and the minimum on-time.

    Traction: :func:`ecms_pick` with the start cost ``start_g`` [g] spread over the step
    (``start_g / dt`` [g/s]) on the engine-on candidates when the engine is off, and the
    minimum on-time ``min_on`` [s] held while the engine has run less than that since it
    started. Standstill: :func:`standstill_pick`, and the engine idles while the minimum
    on-time holds. Braking: the one candidate.
    """
    hold = on and on_s < min_on - 1e-9
    if kind[k] == 2:
        p_lo, p_hi = power_window_w(pt, soc, dt[k], soc_min, soc_max)
        rate = 0.0 if on else start_g / dt[k]
        return ecms_pick(fuel[k], chem[k], batt[k], count[k], lam, p_lo, p_hi, rate, hold)
    if kind[k] == 0:
        if hold and count[k] > 1:
            return 1
        return standstill_pick(pt, batt[k], count[k], soc, dt[k], soc_min, soc_max)
    return 0


def chemical_power_w(batt_w: np.ndarray, voc_v: float, r_dis: float, r_chg: float) -> np.ndarray:
    """Equivalent (open-circuit) battery power ``V_oc * I`` [W] of terminal powers at ``voc_v``.

    The ECMS cost weighs what leaves the cells, terminal power plus I^2 R loss (thesis eq. 4.4
    uses the SOC rate, i.e. the current). Evaluated at a fixed OCV (the pack's value at mid
    SOC) so that the table does not depend on the state; LFP's OCV varies by +-2 % over the
    window.
    """
    r = np.where(batt_w > 0, r_dis, r_chg)
    disc = np.maximum(voc_v * voc_v - 4.0 * r * batt_w, 0.0)
    i = (voc_v - np.sqrt(disc)) / (2.0 * r)
    return voc_v * i


def co2_parity_equivalence_factor(problem: TripProblem) -> float:
    r"""Equivalence factor at which a joule from the battery costs as much CO2 as one of fuel.

    :math:`s_{CO2} = \frac{c_{batt}}{c_{fuel}/Q_{lhv}}` with :math:`c_{batt}` [g per J the cells
    spend: the grid intensity on the battery basis, over the charger efficiency on the wall
    basis, :attr:`simcore.problem.TripProblem.battery_co2_g_per_j`], :math:`c_{fuel}` [g CO2 per
    g fuel] and :math:`Q_{lhv}` [J/g]. With the thesis's numbers (0.567 kg/kWh, B20 9.09 kg/gal)
    it is about 2.33 on the battery basis and 2.71 on the wall basis with an 86 % charger.
    """
    veh = problem.vehicle
    grid = problem.battery_co2_g_per_j
    fuel = veh.fuel_co2_g_per_g / veh.fuel_lhv_j_per_g
    return float(grid / fuel)


def idle_fuel_rate_g_s(vehicle: Vehicle) -> float:
    """Return the engine's fuel rate at idle speed and zero torque, from its map [g/s]."""
    from simcore.components.engine import engine_fuel_rate_g_s
    from simcore.powertrain import powertrain_of

    return float(engine_fuel_rate_g_s(powertrain_of(vehicle), vehicle.eng_idle_rad_s, 0.0))


def start_fuel_g(problem: TripProblem, option: float | None) -> float:
    """Return the fuel of one engine start [g].

    The option, or (None) the vehicle's ``engine.start_fuel_idle_s`` seconds of its idle fuel
    (:func:`idle_fuel_rate_g_s`; 10 s, Argonne's restart-vs-idle bound, docs/VEHICLE.md).
    """
    if option is not None:
        return float(option)
    veh = problem.vehicle
    key = ("start_fuel_g",)
    cache = problem.__dict__.setdefault("_derived", {})
    if key not in cache:
        cache[key] = veh.eng_start_idle_s * idle_fuel_rate_g_s(veh)
    return float(cache[key])


def nominal_ocv_v(problem: TripProblem) -> float:
    """Pack OCV at the middle of the SOC window: where the ECMS cost weighs battery power."""
    veh = problem.vehicle
    return float(np.interp(0.5 * (problem.soc_min + problem.soc_max), veh.ocv_soc, veh.ocv_v))


def chemical_power_table_w(problem: TripProblem, tab: CandidateTable) -> np.ndarray:
    """Equivalent battery power of every candidate (cached on the problem per table)."""
    key = ("chem", tab.control_step_w)
    cache = problem.__dict__.setdefault("_derived", {})
    if key not in cache:
        veh = problem.vehicle
        voc = nominal_ocv_v(problem)
        cache[key] = np.ascontiguousarray(
            chemical_power_w(tab.battery_power_w, voc, veh.r_discharge_ohm, veh.r_charge_ohm)
        )
    return cache[key]


@njit(cache=True)
def adaptive_ecms(
    pt: np.ndarray,
    fuel: np.ndarray,
    chem: np.ndarray,
    batt: np.ndarray,
    rear: np.ndarray,
    count: np.ndarray,
    kind: np.ndarray,
    motored: np.ndarray,
    dt: np.ndarray,
    soc0: float,
    soc_min: float,
    soc_max: float,
    s0: float,
    kp: float,
    lhv: float,
    period_s: float,
    s_lo: float,
    s_hi: float,
    ref_end: np.ndarray,
    h_end: np.ndarray,
    pfuel: np.ndarray,
    pchem: np.ndarray,
    pbatt: np.ndarray,
    pcount: np.ndarray,
    pkind: np.ndarray,
    pmotored: np.ndarray,
    pdt: np.ndarray,
    start_g: float = 0.0,
    min_on: float = 0.0,
    proportional: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """A-ECMS loop; with a horizon (``h_end[k] > k``) the finite-horizon variant.

    The factor's update is eq. 4.7, :math:`s_{k+1} = (s_k + s_{k-1})/2 + k_p e_k`, or with
    ``proportional`` :math:`s_{k+1} = s_0 + k_p e_k` (no integration: the P term of the
    SOC-feedback A-ECMS in Onori, Serrao & Rizzoni 2016, ch. 5), :math:`e_k` the (predicted) SOC error to the reference.

    ``ref_end[k]`` is the reference SOC at the end of the horizon that starts at sample k
    (at sample k itself without a horizon); ``h_end[k]`` the exclusive end step of the
    horizon; ``motored`` the braking steps that motor the engine
    (:attr:`simcore.problem.TripProblem.engine_motored`); the ``p*`` arrays are the candidate
    table (and motored steps) of the preview profile; ``start_g``
    [g] the fuel of an engine start and ``min_on`` [s] the minimum on-time
    (:func:`causal_pick`; the prediction carries the engine state too). Returns the chosen
    rear powers [W] and the factor used on each step.
    """
    n = count.shape[0]
    choice = np.empty(n)
    s_used = np.empty(n)
    soc = soc0
    s = s0
    s_prev = s0
    since = period_s  # the first moving sample updates
    on = False
    on_s = 0.0
    for k in range(n):
        if kind[k] != 0 and since >= period_s - 1e-9:
            soc_p = soc
            lam = s / lhv
            on_p = on
            on_ps = on_s
            for m in range(k, h_end[k]):
                jm = causal_pick(
                    pt,
                    m,
                    pfuel,
                    pchem,
                    pbatt,
                    pcount,
                    pkind,
                    pdt,
                    soc_p,
                    lam,
                    soc_min,
                    soc_max,
                    on_p,
                    on_ps,
                    start_g,
                    min_on,
                )
                on_p, on_ps = engine_state_after(
                    pfuel[m, jm], pdt[m], on_p, on_ps, pkind[m], pmotored[m]
                )
                soc_p = step_soc(pt, pkind[m], pbatt[m, jm], soc_p, pdt[m], soc_max)
            if proportional:
                s_new = s0 + kp * (ref_end[k] - soc_p)
            else:
                s_new = 0.5 * (s + s_prev) + kp * (ref_end[k] - soc_p)
            if s_new < s_lo:
                s_new = s_lo
            elif s_new > s_hi:
                s_new = s_hi
            s_prev = s
            s = s_new
            since = 0.0
        since += dt[k]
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
            s / lhv,
            soc_min,
            soc_max,
            on,
            on_s,
            start_g,
            min_on,
        )
        on, on_s = engine_state_after(fuel[k, j], dt[k], on, on_s, kind[k], motored[k])
        choice[k] = rear[k, j]
        s_used[k] = s
        soc = step_soc(pt, kind[k], batt[k, j], soc, dt[k], soc_max)
    return choice, s_used


BIG = np.float32(1e30)  # cost of an infeasible DP state [g]: finite, so interpolation stays finite


def terminal_cost_g(problem: TripProblem, soc: np.ndarray) -> np.ndarray:
    """Return the grid CO2 [g] to recharge from ``soc`` back to ``soc_init``.

    Vectorised :func:`simcore.co2.grid_energy_j` x grid intensity; exact for the
    piecewise-linear OCV.
    """
    veh = problem.vehicle
    bp = np.asarray(veh.ocv_soc, dtype=float)
    vb = np.asarray(veh.ocv_v, dtype=float)
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (vb[1:] + vb[:-1]) * np.diff(bp))))

    def antiderivative(soc_x: ArrayLike) -> np.ndarray:
        x = np.clip(np.asarray(soc_x, dtype=float), bp[0], bp[-1])
        i = np.clip(np.searchsorted(bp, x, side="right") - 1, 0, bp.size - 2)
        vx = np.interp(x, bp, vb)
        return cum[i] + 0.5 * (vb[i] + vx) * (x - bp[i])

    e_j = veh.capacity_c * (antiderivative(problem.soc_init) - antiderivative(soc))
    return e_j * problem.battery_co2_g_per_j


@njit(cache=True)
def nearest_in_window(
    batt: np.ndarray, k: int, count_k: int, pj: float, p_lo: float, p_hi: float
) -> int:
    """Return the step's candidate nearest ``pj`` [W] in battery power inside the window.

    The window is ``[p_lo, p_hi]`` [W]; with no candidate inside, the one of least battery
    power. The repair of a policy's choice that the real SOC update pushed out of the window, shared
    by the forward passes of the DP and of the reference DP.
    """
    best = -1
    best_d = math.inf
    for jj in range(count_k):
        q = batt[k, jj]
        if p_lo <= q <= p_hi and abs(q - pj) < best_d:
            best_d = abs(q - pj)
            best = jj
    if best < 0:  # nothing keeps the window: the least battery power
        best = 0
        for jj in range(1, count_k):
            if batt[k, jj] < batt[k, best]:
                best = jj
    return best


@njit(cache=True)
def apply_policy(
    pt: np.ndarray,
    pol: np.ndarray,
    batt: np.ndarray,
    rear: np.ndarray,
    count: np.ndarray,
    kind: np.ndarray,
    dt: np.ndarray,
    soc0: float,
    soc_min: float,
    soc_max: float,
    h: float,
) -> tuple[np.ndarray, int]:
    """Apply the policy from ``soc0`` through the real SOC update; the chosen rear powers."""
    n = count.shape[0]
    npts = pol.shape[1]
    choice = np.empty(n)
    soc = soc0
    moved = 0
    for k in range(n):
        i = int(math.floor((soc - soc_min) / h + 0.5))
        if i < 0:
            i = 0
        elif i > npts - 1:
            i = npts - 1
        j = int(pol[k, i])
        if kind[k] != 1:  # traction and standstill steps have a choice
            p_lo, p_hi = power_window_w(pt, soc, dt[k], soc_min, soc_max)
            pj = batt[k, j]
            if pj > p_hi or pj < p_lo:
                j = nearest_in_window(batt, k, count[k], pj, p_lo, p_hi)
                moved += 1
        else:
            j = 0
        choice[k] = rear[k, j]
        soc = step_soc(pt, kind[k], batt[k, j], soc, dt[k], soc_max)
    return choice, moved
