"""The numba kernels of the DP (:mod:`simcore.strategies.dp`).

The backward recursion, the forward pass and the SOC bounds of the reachable states.

Split out of :mod:`simcore.strategies.dp` (issue #22 item 5, no file over 800 lines); the
module notes there describe the method (bands, boundary-line interpolation near the floor,
the engine on/off state, the continuation beyond the computed states).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from simcore.components import layout as L
from simcore.components.battery import battery_current_a, charge_power_limit_w, ocv_v
from simcore.powertrain import N_FLOW, standstill_charge_flows
from simcore.problem import engine_on_after, step_soc
from simcore.strategies._kernels import (
    BIG,
    nearest_in_window,
    power_window_w,
    standstill_charge_to_w,
)

# Numba (cache=True) does not notice a change to a kernel imported from another file: after
# changing step_soc or engine_on_after (simcore/problem.py), change this file too, or clear
# the numba cache.

__all__ = ["EXT_SLOPE_CELLS", "EXT_SLOPE_FACTOR", "INFEASIBLE"]
INFEASIBLE = 1e15  # cost-to-go above this: no admissible path
EXT_SLOPE_CELLS = 4  # cells over which the slope of a continuation beyond the states is taken
EXT_SLOPE_FACTOR = np.float32(2.0)  # the continuation rises twice as steeply as the edge


@njit(cache=True)
def _shifts(
    pt: np.ndarray,
    batt: np.ndarray,
    count: np.ndarray,
    kind: np.ndarray,
    dt: np.ndarray,
    k: int,
    soc_min: float,
    h: float,
    band_edges: np.ndarray,
    klo: int,
    khi: int,
    m_out: np.ndarray,
    w_out: np.ndarray,
) -> None:
    """Compute the grid-cell shift of every candidate of step k at each band centre.

    The shift is m + w, 0 <= w < 1, for the bands that meet the step's states ``[klo, khi)``.
    """
    q = pt[L.CAPACITY_C]
    r_d = pt[L.R_DISCHARGE_OHM]
    r_c = pt[L.R_CHARGE_OHM]
    for b in range(band_edges.size - 1):
        if band_edges[b + 1] <= klo or band_edges[b] >= khi:
            continue
        x = soc_min + h * 0.5 * (band_edges[b] + band_edges[b + 1] - 1)
        voc = ocv_v(pt, x)
        for j in range(count[k]):
            p = batt[k, j]
            if kind[k] != 2 and p < 0.0:
                p_i = charge_power_limit_w(pt, x)  # regeneration within the charge limits
                if p < p_i:
                    p = p_i
            cur = battery_current_a(voc, r_d, r_c, p)
            s = cur * dt[k] / q / h
            if not math.isfinite(s) or s > 1e9:
                m_out[b, j] = 1 << 40  # beyond any grid: infeasible
                w_out[b, j] = 0.0
            else:
                m = math.floor(s)
                m_out[b, j] = m
                w_out[b, j] = s - m


@njit(cache=True)
def _extreme_candidates(batt: np.ndarray, count: np.ndarray, k: int) -> tuple[int, int]:
    """Return the candidates of step k with the largest and the smallest battery power."""
    jmax = 0
    jmin = 0
    for j in range(1, count[k]):
        if batt[k, j] > batt[k, jmax]:
            jmax = j
        if batt[k, j] < batt[k, jmin]:
            jmin = j
    return jmax, jmin


@njit(cache=True)
def _soc_bounds(
    pt: np.ndarray,
    batt: np.ndarray,
    count: np.ndarray,
    kind: np.ndarray,
    dt: np.ndarray,
    x_lo0: float,
    x_hi0: float,
    soc_min: float,
    soc_max: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Return the SOC interval reachable at each step k = 0..n from ``[x_lo0, x_hi0]``.

    Module notes, "States": every candidate's SOC update is increasing in SOC, so the
    most- and least-discharging candidates bound the image of an interval.
    """
    n = count.shape[0]
    lo = np.empty(n + 1)
    hi = np.empty(n + 1)
    lo[0] = x_lo0
    hi[0] = x_hi0
    for k in range(n):
        jmax, jmin = _extreme_candidates(batt, count, k)
        a = step_soc(pt, kind[k], batt[k, jmax], lo[k], dt[k], soc_max)
        b = step_soc(pt, kind[k], batt[k, jmin], hi[k], dt[k], soc_max)
        lo[k + 1] = max(min(a, b), soc_min)
        hi[k + 1] = min(max(a, b), soc_max)
    return lo, hi


@njit(cache=True)
def _extend_one(v: np.ndarray, lo: int, hi: int, npts: int, ext: int, fa: Any, fb: Any) -> None:
    """Continue one cost-to-go array beyond ``[lo, hi)`` (:func:`_extend`)."""
    g = min(EXT_SLOPE_CELLS, hi - lo - 1)
    a = v[lo + 1]
    b = v[hi]
    sa = np.float32(0.0)
    sb = np.float32(0.0)
    if g > 0:
        if a < INFEASIBLE and v[lo + 1 + g] < INFEASIBLE:
            da = (a - v[lo + 1 + g]) / np.float32(g)
            sa = fa * abs(da) if fa > 1.0 else da
        if b < INFEASIBLE and v[hi - g] < INFEASIBLE:
            db = (b - v[hi - g]) / np.float32(g)
            sb = fb * abs(db) if fb > 1.0 else db
    for e in range(1, ext + 1):
        i = lo - e
        if i < 0:
            break
        v[i + 1] = a + sa * np.float32(e) if a < INFEASIBLE else BIG
    for e in range(ext):
        i = hi + e
        if i >= npts:
            break
        v[i + 1] = b + sb * np.float32(e + 1) if b < INFEASIBLE else BIG


@njit(cache=True)
def _extend(
    v1: np.ndarray,
    v0: np.ndarray,
    lo: Any,
    hi: Any,
    npts: int,
    ext: int,
    tube_lo: Any,
    tube_hi: Any,
) -> None:
    """Continue the cost-to-go of the computed states ``[lo, hi)`` beyond each edge.

    For ``ext`` cells (padded arrays), linearly with the slope over the last
    :data:`EXT_SLOPE_CELLS` cells: a finite continuation, not BIG, so that the interpolation
    next to an edge does not eat one computed cell per step. Beyond the reachable set (the
    cells a successor reaches only through the band approximation) it is the plain linear
    continuation; beyond a tube edge (``tube_lo``, ``tube_hi``) it rises away from the edge
    twice as steeply, so that the edge repels the plan rather than attracting it (a plan that
    still rides the edge widens the tube; module notes).
    """
    fa = EXT_SLOPE_FACTOR if tube_lo else np.float32(1.0)
    fb = EXT_SLOPE_FACTOR if tube_hi else np.float32(1.0)
    _extend_one(v1, lo, hi, npts, ext, fa, fb)
    if v0 is not v1:
        _extend_one(v0, lo, hi, npts, ext, fa, fb)


@njit(cache=True)
def _value_at(p: np.ndarray, xs: float, f_x: float, f_c: int, v_f: float, npts: int) -> float:
    """Return the cost-to-go of step k+1 at the real cell position ``xs``.

    With the feasibility frontier ``f_x`` (its value ``v_f``; ``f_c`` the first grid cell at
    or above it): infeasible below the frontier, linear between the frontier and cell
    ``f_c``, the grid above (boundary-line interpolation, module notes).
    """
    if xs < f_x - 1e-7:
        return np.float64(BIG)
    if xs < f_c and f_c - f_x > 1e-9:
        return v_f + (p[f_c + 1] - v_f) * (xs - f_x) / (f_c - f_x)
    t = int(math.floor(xs))
    if t >= npts - 1:
        return np.float64(p[npts])
    w = xs - t
    return (1.0 - w) * p[t + 1] + w * p[t + 2]


@njit(cache=True)
def _band_of(band_edges: np.ndarray, i: int) -> int:
    """Return the band that holds grid cell ``i``."""
    for b in range(band_edges.size - 1):
        if i < band_edges[b + 1]:
            return b
    return band_edges.size - 2


@njit(cache=True)
def _fix_bracket(
    p: np.ndarray,
    o_v: np.ndarray,
    o_j: np.ndarray,
    i0: int,
    i1: int,
    s: float,
    c: float,
    j: int,
    f_x: float,
    f_c: int,
    v_f: float,
    npts: int,
) -> None:
    """Recompute the cells whose successor falls between the frontier and the grid above it.

    The cells of ``[i0, i1)`` whose successor (shift ``s`` cells) lies between the frontier
    and the first grid cell above it, where the grid formula mixes in BIG: recompute them with
    :func:`_value_at` and keep the better.
    """
    ia = max(i0, int(math.ceil(f_x + s - 1e-7)))
    ib = min(i1, int(math.ceil(f_c + s)))
    for i in range(ia, ib):
        xs = i - s
        if xs < f_x - 1e-7 or xs >= f_c:
            continue
        val = c + _value_at(p, xs, f_x, f_c, v_f, npts)
        if val < o_v[i]:
            o_v[i] = val
            o_j[i] = j


@njit(cache=True, fastmath=True)
def _relax(
    vp: np.ndarray,
    o_v: np.ndarray,
    o_j: np.ndarray,
    lo_i: int,
    hi_i: int,
    m: int,
    c: Any,
    a: Any,
    w: Any,
    jj: Any,
) -> None:
    """Relax one candidate over ``[lo_i, hi_i)``: ``o = min(o, c + a V[i - m] + w V[i - m - 1])``.

    ``vp`` is padded (``V[i]`` at ``i + 1``); candidate ``jj`` is recorded where it is better.
    """
    x1 = vp[lo_i - m + 1 : hi_i - m + 1]
    x0 = vp[lo_i - m : hi_i - m]
    o = o_v[lo_i:hi_i]
    q = o_j[lo_i:hi_i]
    for t in range(hi_i - lo_i):
        val = c + a * x1[t] + w * x0[t]
        better = val < o[t]
        o[t] = min(val, o[t])
        q[t] = jj if better else q[t]


@njit(cache=True, fastmath=True)
def _backward(  # noqa: C901 - one numba kernel: the step loop with its band and candidate loops
    pt: np.ndarray,
    cost: np.ndarray,
    batt: np.ndarray,
    on: np.ndarray,
    count: np.ndarray,
    kind: np.ndarray,
    motored: np.ndarray,
    dt: np.ndarray,
    soc_min: float,
    h: float,
    band_edges: np.ndarray,
    terminal: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    offs: np.ndarray,
    start_cost: float,
    ext: int,
    tube_lo: np.ndarray,
    tube_hi: np.ndarray,
    pol1: np.ndarray,
    pol0: np.ndarray,
) -> np.ndarray:
    """Run the backward recursion (module notes).

    ``pol1`` / ``pol0`` receive the chosen candidate of each computed state with the engine
    on (running or spinning) / off before the step (``pol0`` only when ``start_cost`` > 0;
    with no start cost the two layers are one). A braking step (one candidate, no fuel)
    leaves the engine on where ``motored`` (the wheels turn it) and its state unchanged
    elsewhere (:func:`simcore.problem.engine_on_after`).

    Returns the cost-to-go at step 0 on the grid [g] (engine off before the trip). The padded
    arrays hold ``V[i]`` at index ``i + 1`` and BIG (infeasible) at 0, so a successor below
    the grid is infeasible without a branch in the inner loop; beyond the step's computed
    states ``[lo[k], hi[k])`` the edge values are held for ``ext`` cells (:func:`_extend`).
    """
    n = count.shape[0]
    npts = terminal.size
    nb = band_edges.size - 1
    width = cost.shape[1]
    two = start_cost > 0.0
    s_cost = np.float32(start_cost)
    # current (k+1) and next (k) cost-to-go, engine on (1) and off (0), double-buffered
    p1 = np.full(npts + 1, BIG, dtype=np.float32)
    q1 = np.full(npts + 1, BIG, dtype=np.float32)
    p0 = np.full(npts + 1, BIG, dtype=np.float32) if two else p1
    q0 = np.full(npts + 1, BIG, dtype=np.float32) if two else q1
    for i in range(lo[n], hi[n]):
        p1[i + 1] = terminal[i]
        p0[i + 1] = terminal[i]
    _extend(p1, p0, lo[n], hi[n], npts, ext, tube_lo[n], tube_hi[n])
    a_v = np.empty(npts, dtype=np.float32)
    a_j = np.zeros(npts, dtype=np.int32)
    b_v = np.empty(npts, dtype=np.float32)
    b_j = np.zeros(npts, dtype=np.int32)
    m_arr = np.zeros((nb, width), dtype=np.int64)
    w_arr = np.zeros((nb, width), dtype=np.float64)
    # feasibility frontier of step k+1 near the floor [cells]: f_x, the first grid cell at or
    # above it f_c, and the cost-to-go there (v_f1, v_f0); no bracket while f_x == f_c
    f_x = 0.0
    f_c = 0
    v_f1 = 0.0
    v_f0 = 0.0
    for k in range(n - 1, -1, -1):
        klo = lo[k]
        khi = hi[k]
        _shifts(pt, batt, count, kind, dt, k, soc_min, h, band_edges, klo, khi, m_arr, w_arr)
        cnt = count[k]
        braking = kind[k] == 1  # one candidate, regeneration cut at soc_max
        base = offs[k] - klo
        # the frontier of step k: the lowest state one candidate keeps feasible
        n_x = 0.0
        n_c = 0
        n_v1 = 0.0
        n_v0 = 0.0
        track = klo == 0
        if track:
            bf = _band_of(band_edges, int(f_x))
            n_x = 1e18
            for j in range(cnt):
                n_x = min(n_x, f_x + m_arr[bf, j] + w_arr[bf, j])
            n_x = max(n_x, 0.0)
            n_c = int(math.ceil(n_x - 1e-9))
            if n_c - n_x < 1e-9:
                n_x = float(n_c)
            bn = _band_of(band_edges, int(n_x))
            va = 1e30
            vb = 1e30
            if braking:  # state after: on if motored, else unchanged
                xs = n_x - (m_arr[bn, 0] + w_arr[bn, 0])
                n_v1 = cost[k, 0] + _value_at(p1, xs, f_x, f_c, v_f1, npts)
                n_v0 = n_v1
                if two and not motored[k]:
                    n_v0 = cost[k, 0] + _value_at(p0, xs, f_x, f_c, v_f0, npts)
            else:
                for j in range(cnt):
                    xs = n_x - (m_arr[bn, j] + w_arr[bn, j])
                    if on[k, j]:
                        vb = min(vb, cost[k, j] + _value_at(p1, xs, f_x, f_c, v_f1, npts))
                    else:
                        va = min(va, cost[k, j] + _value_at(p0, xs, f_x, f_c, v_f0, npts))
                n_v1 = min(va, vb)
                n_v0 = min(va, vb + start_cost) if two else n_v1
        bracket = f_c > f_x + 1e-9
        for b in range(nb):
            i0 = max(band_edges[b], klo)
            i1 = min(band_edges[b + 1], khi)
            if i0 >= i1:
                continue
            for i in range(i0, i1):
                a_v[i] = BIG
                a_j[i] = 0
                b_v[i] = BIG
                b_j[i] = 0
            if braking:  # no fuel: a_v after an off engine (p0), b_v after an on one (p1)
                m = m_arr[b, 0]
                w = np.float32(w_arr[b, 0])
                c = cost[k, 0]
                for i in range(i0, i1):
                    t = i - m  # successor at cell t - w: between t-1 and t (weights w, 1-w)
                    if t >= npts:  # regeneration cut back at soc_max
                        a_v[i] = c + p0[npts]
                        if two:
                            b_v[i] = c + p1[npts]
                    elif t >= 0:
                        a_v[i] = c + (np.float32(1.0) - w) * p0[t + 1] + w * p0[t]
                        if two:
                            b_v[i] = c + (np.float32(1.0) - w) * p1[t + 1] + w * p1[t]
                if bracket:
                    s_b = m + w_arr[b, 0]
                    _fix_bracket(p0, a_v, a_j, i0, i1, s_b, c, 0, f_x, f_c, v_f0, npts)
                    if two:
                        _fix_bracket(p1, b_v, b_j, i0, i1, s_b, c, 0, f_x, f_c, v_f1, npts)
            else:
                for j in range(cnt):
                    m = m_arr[b, j]
                    w = np.float32(w_arr[b, j])
                    a = np.float32(1.0) - w
                    c = cost[k, j]
                    lo_i = max(i0, m)
                    hi_i = min(i1, npts + m)
                    if lo_i >= hi_i:
                        continue
                    if on[k, j]:
                        _relax(p1, b_v, b_j, lo_i, hi_i, m, c, a, w, np.int32(j))
                    else:
                        _relax(p0, a_v, a_j, lo_i, hi_i, m, c, a, w, np.int32(j))
                    if bracket:
                        s_b = m + w_arr[b, j]
                        if on[k, j]:
                            _fix_bracket(p1, b_v, b_j, i0, i1, s_b, c, j, f_x, f_c, v_f1, npts)
                        else:
                            _fix_bracket(p0, a_v, a_j, i0, i1, s_b, c, j, f_x, f_c, v_f0, npts)
            if braking:  # the state after: on if the wheels motor the engine, else unchanged
                mot = motored[k]
                for i in range(i0, i1):
                    pol1[base + i] = 0
                    if two:
                        q1[i + 1] = b_v[i]
                        q0[i + 1] = b_v[i] if mot else a_v[i]
                        pol0[base + i] = 0
                    else:
                        q1[i + 1] = a_v[i]
                continue
            for i in range(i0, i1):
                va = a_v[i]
                vb = b_v[i]
                if va <= vb:
                    q1[i + 1] = va
                    pol1[base + i] = a_j[i]
                else:
                    q1[i + 1] = vb
                    pol1[base + i] = b_j[i]
                if two:
                    vs = vb + s_cost
                    if va <= vs:
                        q0[i + 1] = va
                        pol0[base + i] = a_j[i]
                    else:
                        q0[i + 1] = vs
                        pol0[base + i] = b_j[i]
        if track:  # below the frontier nothing is feasible: no mixture of BIG lingers there
            for i in range(klo, min(khi, n_c)):
                q1[i + 1] = BIG
                q0[i + 1] = BIG
        f_x, f_c, v_f1, v_f0 = n_x, n_c, n_v1, n_v0
        _extend(q1, q0, klo, khi, npts, ext, tube_lo[k], tube_hi[k])
        p1, q1 = q1, p1
        p0, q0 = q0, p0
    out = np.empty(npts, dtype=np.float32)
    for i in range(npts):
        out[i] = p0[i + 1]
    return out


@njit(cache=True)
def _forward(
    pt: np.ndarray,
    pol1: np.ndarray,
    pol0: np.ndarray,
    two: bool,
    offs: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    batt: np.ndarray,
    rear: np.ndarray,
    fuel: np.ndarray,
    count: np.ndarray,
    kind: np.ndarray,
    motored: np.ndarray,
    dt: np.ndarray,
    soc0: float,
    soc_min: float,
    soc_max: float,
    h: float,
    floor_next: np.ndarray,
) -> tuple[np.ndarray, int, np.ndarray]:
    """Apply the policy from ``soc0`` (engine off) through the real SOC update.

    The nearest computed state's control for the engine's state, moved to the nearest
    candidate that keeps the real SOC in its window if needed. The window's floor at step k
    is ``floor_next[k + 1]`` (:func:`simcore.strategies._kernels.feasible_floor_soc`: the
    lowest SOC from which the steps ahead keep ``soc_min``), not ``soc_min`` itself: the
    nearest grid point's control can be up to half a cell too deep for the real SOC, and a
    braking step or a launch after a stop that drains the battery whatever is chosen would
    then cross the floor. A standstill with no candidate above that floor idles the engine
    and charges through the BAS up to it. Returns the chosen rear powers, the count of such
    moves and the SOC at every sample.
    """
    n = count.shape[0]
    choice = np.empty(n)
    path = np.empty(n + 1)
    tmp = np.zeros(N_FLOW)
    soc = soc0
    path[0] = soc
    on = False
    moved = 0
    for k in range(n):
        i = int(math.floor((soc - soc_min) / h + 0.5))
        if i < lo[k]:
            i = lo[k]
        elif i > hi[k] - 1:
            i = hi[k] - 1
        if two and not on:
            j = int(pol0[offs[k] + i - lo[k]])
        else:
            j = int(pol1[offs[k] + i - lo[k]])
        if kind[k] != 1:  # traction and standstill steps have a choice
            p_lo, p_hi = power_window_w(pt, soc, dt[k], floor_next[k + 1], soc_max)
            pj = batt[k, j]
            if pj > p_hi or pj < p_lo:
                j = nearest_in_window(batt, k, count[k], pj, p_lo, p_hi)
                moved += 1
                if kind[k] == 0 and batt[k, j] > p_hi:
                    # nothing holds the floor ahead: idle and charge up to it
                    charge = standstill_charge_to_w(pt, soc, dt[k], floor_next[k + 1])
                    standstill_charge_flows(pt, charge, tmp)
                    on = True
                    choice[k] = charge
                    soc = step_soc(pt, 2, tmp[1], soc, dt[k], soc_max)
                    path[k + 1] = soc
                    continue
        else:
            j = 0
        on = engine_on_after(kind[k], fuel[k, j] > 0.0, motored[k], on)
        choice[k] = rear[k, j]
        soc = step_soc(pt, kind[k], batt[k, j], soc, dt[k], soc_max)
        path[k + 1] = soc
    return choice, moved, path
