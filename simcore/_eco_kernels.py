"""numba kernels of the eco-velocity DP (:mod:`simcore.eco_velocity`).

The stage-cost surface over (speed, wheel power), the per-segment transition costs, the backward
recursion for one time price, and the forward read-out of the policy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from simcore.components import layout as L
from simcore.components.battery import battery_current_a
from simcore.powertrain import (
    CTX_SIZE,
    N_FLOW,
    braking_flows,
    candidate_grid,
    evaluate_candidates,
    step_setup,
)

HULL_MAX = 24  # most power-split options kept per (speed, power) cell


@njit(cache=True)
def candidate_hulls(
    pt: np.ndarray,
    v_axis: np.ndarray,
    p_axis: np.ndarray,
    control_step_w: float,
    max_cand: int,
    voc_v: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the power-split options that can be optimal for some equivalence factor, per cell.

    At speed ``v_axis[iv]`` and wheel power ``p_axis[ip]`` every feasible candidate of
    :func:`simcore.powertrain.build_candidates` (braking: the full regeneration of
    :func:`braking_flows`) is a point (equivalent battery power ``V_oc I`` [W], fuel rate
    [g/s]). ``min_j fuel_j + lam * chem_j`` over ``lam >= 0`` is attained on the lower-left
    convex hull of those points, so only its vertices are kept (``hull_n[iv, ip]`` of them,
    chem ascending); the rate for any factor is then a min over a few numbers
    (:func:`rate_from_hulls`). ``pmax[iv]`` is the powertrain's wheel power limit [W]; cells
    above it copy the last feasible cell (the DP rejects powers above the limit).
    """
    nv = v_axis.shape[0]
    npw = p_axis.shape[0]
    hf = np.zeros((nv, npw, HULL_MAX))
    hc = np.zeros((nv, npw, HULL_MAX))
    hn = np.zeros((nv, npw), dtype=np.int32)
    pmax = np.zeros(nv)
    ctx = np.zeros(CTX_SIZE)
    tmp = np.zeros(N_FLOW)  # N_FLOW = 12 (engine_drag_w): a change here refreshes the numba cache
    fuel = np.zeros(max_cand)
    batt = np.zeros(max_cand)
    rear = np.zeros(max_cand)
    chem = np.zeros(max_cand)
    r_d = pt[L.R_DISCHARGE_OHM]
    r_c = pt[L.R_CHARGE_OHM]
    for iv in range(nv):
        v = v_axis[iv]
        _, _, rear_lo, rear_hi, front_max = step_setup(pt, v, 1e12, ctx)
        pmax[iv] = rear_hi + front_max
        for ip in range(npw):
            p = p_axis[ip]
            if p <= 0.0:
                braking_flows(pt, v, p, 1.0, tmp)
                hf[iv, ip, 0] = 0.0
                hc[iv, ip, 0] = voc_v * battery_current_a(voc_v, r_d, r_c, tmp[1])
                hn[iv, ip] = 1
                continue
            if p > pmax[iv]:
                hf[iv, ip] = hf[iv, ip - 1]
                hc[iv, ip] = hc[iv, ip - 1]
                hn[iv, ip] = hn[iv, ip - 1]
                continue
            first, j_hi, n_grid = candidate_grid(p, rear_lo, rear_hi, front_max, control_step_w)
            c, _, _ = evaluate_candidates(
                pt,
                ctx,
                p,
                j_hi,
                control_step_w,
                first,
                n_grid,
                0,
                fuel,
                batt,
                rear,
                tmp,
                math.inf,
                -math.inf,
            )
            m = 0
            for j in range(c):
                i = battery_current_a(voc_v, r_d, r_c, batt[j])
                if math.isfinite(i):
                    fuel[m] = fuel[j]
                    chem[m] = voc_v * i
                    m += 1
            if m == 0:
                hf[iv, ip] = hf[iv, ip - 1]
                hc[iv, ip] = hc[iv, ip - 1]
                hn[iv, ip] = hn[iv, ip - 1]
                continue
            hn[iv, ip] = _lower_hull(chem, fuel, m, hc[iv, ip], hf[iv, ip])
    return hf, hc, hn, pmax


@njit(cache=True, inline="always")
def _lower_hull(chem: np.ndarray, fuel: np.ndarray, m: int, hc: np.ndarray, hf: np.ndarray) -> int:
    """Write the lower-left convex hull of the points ``(chem[:m], fuel[:m])`` to ``hc``, ``hf``.

    Chem ascending (Andrew's monotone chain), stopping once fuel no longer falls (only the
    part where some factor ``lam >= 0`` is optimal); at most :data:`HULL_MAX` vertices.
    Returns the number of vertices.
    """
    order = np.argsort(chem[:m])
    h = 0
    for q in range(m):
        x = chem[order[q]]
        y = fuel[order[q]]
        if h > 0 and y >= hf[h - 1]:
            continue  # more battery for no less fuel: never optimal
        while h >= 2:
            x1 = hc[h - 2]
            y1 = hf[h - 2]
            x2 = hc[h - 1]
            y2 = hf[h - 1]
            if (x2 - x1) * (y - y1) - (y2 - y1) * (x - x1) <= 0.0:
                h -= 1
            else:
                break
        if h < HULL_MAX:
            hc[h] = x
            hf[h] = y
            h += 1
    return h


@njit(cache=True)
def rate_from_hulls(
    hf: np.ndarray, hc: np.ndarray, hn: np.ndarray, lam_g_per_j: float
) -> np.ndarray:
    """Equivalent fuel rate ``min_j fuel_j + lam chem_j`` [g/s] of every cell."""
    nv = hn.shape[0]
    npw = hn.shape[1]
    rate = np.empty((nv, npw))
    for iv in range(nv):
        for ip in range(npw):
            best = math.inf
            for q in range(hn[iv, ip]):
                c = hf[iv, ip, q] + lam_g_per_j * hc[iv, ip, q]
                if c < best:
                    best = c
            rate[iv, ip] = best
    return rate


@njit(cache=True, inline="always")
def _lookup(
    rate: np.ndarray,
    pmax: np.ndarray,
    v0: float,
    inv_dv: float,
    p0: float,
    inv_dp: float,
    v: float,
    p: float,
) -> float:
    """Bilinear ``rate`` at (v, p) and the interpolated power limit; inf above the limit.

    The axes start at ``v0``, ``p0`` with steps ``1 / inv_dv``, ``1 / inv_dp``.
    """
    nv = rate.shape[0]
    npw = rate.shape[1]
    x = (v - v0) * inv_dv
    if x < 0.0:
        x = 0.0
    elif x > nv - 1.000001:
        x = nv - 1.000001
    i = int(x)
    wx = x - i
    pm = (1.0 - wx) * pmax[i] + wx * pmax[i + 1]
    if p > pm:
        return math.inf
    y = (p - p0) * inv_dp
    if y < 0.0:
        y = 0.0
    elif y > npw - 1.000001:
        y = npw - 1.000001
    j = int(y)
    wy = y - j
    return (1.0 - wx) * ((1.0 - wy) * rate[i, j] + wy * rate[i, j + 1]) + wx * (
        (1.0 - wy) * rate[i + 1, j] + wy * rate[i + 1, j + 1]
    )


@njit(cache=True)
def transition_costs(
    ds: np.ndarray,
    grade: np.ndarray,
    n_state_min: np.ndarray,
    n_state_max: np.ndarray,
    zero: np.ndarray,
    inner_ptr: np.ndarray,
    inner_frac: np.ndarray,
    inner_cap_e: np.ndarray,
    de: float,
    t_max: int,
    a0: float,
    slope: float,
    a_floor: float,
    decel: float,
    mass: float,
    g: float,
    cr0: float,
    crv: float,
    k_aero: float,
    rate: np.ndarray,
    pmax: np.ndarray,
    v0: float,
    dv: float,
    p0: float,
    dp: float,
    co2_per_g: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CO2 [g] of every admissible transition of every segment, and its first target state.

    Segment ``i`` (node ``i`` to ``i+1``, length ``ds[i]``, mean grade ``grade[i]``) from
    state ``a`` (specific kinetic energy ``a * de``) to state ``b = lo[i, a - a_min_i] + t``,
    ``t < cnt[i, a - a_min_i]`` (``a_min_i = n_state_min[i]``: the tables hold only each node's
    band of states ``n_state_min..n_state_max``, the whole grid when the minimum is 0):
    constant acceleration ``(e_b - e_a) / ds`` within ``[-decel, a_max(v_b)]``, ``b`` within
    node ``i + 1``'s band, ``b = 0`` exactly at zero nodes and ``b >= 1`` elsewhere, and every
    limit inside the segment, ``(1 - f) e_a + f e_b <= e_cap`` for the fractions
    ``inner_frac[inner_ptr[i]:inner_ptr[i+1]]`` (``e = v^2/2`` is linear in distance at constant
    acceleration). ``cost[i, a - a_min_i, t]`` is the stage CO2 at the segment's time-mean speed
    and wheel power (inf where the powertrain cannot give it).
    """
    n_seg = ds.shape[0]
    m = n_state_max.max() + 1
    width = (n_state_max[:n_seg] - n_state_min[:n_seg]).max() + 1  # the sources' bands
    v_of = np.sqrt(2.0 * de * np.arange(m))  # speed of each state (no sqrt in the inner loop)
    inv_dv = 1.0 / dv
    inv_dp = 1.0 / dp
    # only cost[i, a, :cnt[i, a]] is ever read: no fill
    cost = np.empty((n_seg, width, t_max), dtype=np.float32)
    lo = np.zeros((n_seg, width), dtype=np.int32)
    cnt = np.zeros((n_seg, width), dtype=np.int32)
    for i in range(n_seg):
        d = ds[i]
        th = math.atan(grade[i])
        f_grade = mass * g * math.sin(th)
        n_cos = mass * g * math.cos(th)
        f_const = cr0 * n_cos + f_grade  # force = f_const + (crv n_cos + k v) v + m a
        m_acc = mass * de / d  # the inertial force per state of speed-up over the segment
        a_min = n_state_min[i]
        for a in range(a_min, n_state_max[i] + 1):
            if a == 0 and not zero[i]:
                continue
            if a > 0 and zero[i]:
                break
            ia = a - a_min
            e_a = a * de
            va = math.sqrt(2.0 * e_a)
            b_lo, b_hi = _target_range(
                e_a,
                va,
                d,
                de,
                a0,
                slope,
                a_floor,
                decel,
                bool(zero[i + 1]),
                int(n_state_min[i + 1]),
                int(n_state_max[i + 1]),
                inner_frac,
                inner_cap_e,
                inner_ptr[i],
                inner_ptr[i + 1],
            )
            if b_hi < b_lo:
                continue
            if b_hi - b_lo + 1 > t_max:
                b_hi = b_lo + t_max - 1
            lo[i, ia] = b_lo
            cnt[i, ia] = b_hi - b_lo + 1
            c_d = co2_per_g * d  # the stage time is d / vm
            for b in range(b_lo, b_hi + 1):
                vm = 0.5 * (va + v_of[b])
                force = f_const + (crv * n_cos + k_aero * vm) * vm + m_acc * (b - a)
                r = _lookup(rate, pmax, v0, inv_dv, p0, inv_dp, vm, force * vm)
                cost[i, ia, b - b_lo] = r * c_d / vm
    return cost, lo, cnt


@njit(cache=True)
def _target_range(
    e_a: float,
    va: float,
    d: float,
    de: float,
    a0: float,
    slope: float,
    a_floor: float,
    decel: float,
    zero_next: bool,
    n_min_next: int,
    n_max_next: int,
    inner_frac: np.ndarray,
    inner_cap_e: np.ndarray,
    q0: int,
    q1: int,
) -> tuple[int, int]:
    r"""Return the states ``b_lo..b_hi`` reachable over a segment from energy ``e_a`` [J/kg].

    Empty (``b_hi < b_lo``) if none. The end energy is bounded above by the acceleration law
    at the segment's end speed (as :func:`simcore.velocity.passes.forward_pass`:
    :math:`v^2 = v_a^2 + 2 (a_0 - b v) d`, not below the ``a_floor`` line), below by the
    deceleration limit :math:`e_b \ge e_a - a_{dec} d`, to 0 at a stop node (else at least
    state 1 and the next node's band ``n_min_next..n_max_next``), and by the speed caps inside
    the segment (``q0:q1``): a cap at fraction ``f`` of its length holds
    :math:`(1 - f) e_a + f e_b \le e_{cap}`.
    """
    # the acceleration law at the segment's end speed (as simcore.velocity's forward pass)
    v_lin = -slope * d + math.sqrt(slope * slope * d * d + va * va + 2.0 * a0 * d)
    v_fl = math.sqrt(va * va + 2.0 * a_floor * d)
    v_hi = v_lin if v_lin > v_fl else v_fl
    b_hi = int(math.floor(0.5 * v_hi * v_hi / de + 1e-9))
    b_lo = int(math.ceil((e_a - decel * d) / de - 1e-9))
    if b_lo < 0:
        b_lo = 0
    if zero_next:
        if b_lo > 0:
            return 1, 0
        b_hi = 0
    else:
        if b_lo < n_min_next:
            b_lo = n_min_next
        if b_lo < 1:
            b_lo = 1
        if b_hi > n_max_next:
            b_hi = n_max_next
    for q in range(q0, q1):
        f = inner_frac[q]
        room = inner_cap_e[q] - (1.0 - f) * e_a
        if room < -1e-9:
            return 1, 0
        if f > 1e-12:
            b_in = int(math.floor(room / f / de + 1e-9))
            if b_in < b_hi:
                b_hi = b_in
    return b_lo, b_hi


@njit(cache=True)
def backward(
    cost: np.ndarray,
    lo: np.ndarray,
    cnt: np.ndarray,
    n_state_min: np.ndarray,
    ds: np.ndarray,
    v_state: np.ndarray,
    mu: float,
    end_state: int,
    start_state: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Run the backward recursion for one time price ``mu`` [g/s].

    Returns the cost-to-go of every state at node 0 to ``end_state`` at the last node
    (0: standstill) and the policy (``start_state`` is kept for the call's symmetry).

    ``pol[i, a - n_state_min[i]]`` is the transition index ``t`` chosen from state ``a`` at
    node ``i`` (-1: no admissible continuation); the cost-to-go is inf outside each node's band.
    """
    n_seg = cost.shape[0]
    width = cost.shape[1]
    m = v_state.shape[0]
    j_next = np.full(m, np.inf)
    j_next[end_state] = 0.0
    j_cur = np.full(m, np.inf)
    pol = np.full((n_seg, width), -1, dtype=np.int16)
    # 1 / (v_a + v_b) once per state pair (the stage time is 2 d / (v_a + v_b)): no division in
    # the inner loop
    inv_sum = np.empty((m, m))
    for a in range(m):
        for b in range(m):
            s = v_state[a] + v_state[b]
            inv_sum[a, b] = 1.0 / s if s > 0.0 else np.inf
    for i in range(n_seg - 1, -1, -1):
        mu2d = mu * 2.0 * ds[i]
        a_min = n_state_min[i]
        if i + 2 == n_seg:  # j_cur still holds the last node's values: clear them
            j_cur[:] = np.inf
        elif i + 2 < n_seg:  # ... or node i + 2's band
            for a in range(n_state_min[i + 2], min(n_state_min[i + 2] + width, m)):
                j_cur[a] = np.inf
        for ia in range(min(width, m - a_min)):
            a = a_min + ia
            best = np.inf
            bt = -1
            b0 = lo[i, ia]
            for t in range(cnt[i, ia]):
                b = b0 + t
                jn = j_next[b]
                if jn == np.inf:
                    continue
                c = cost[i, ia, t] + mu2d * inv_sum[a, b] + jn
                if c < best:
                    best = c
                    bt = t
            j_cur[a] = best
            pol[i, ia] = bt
        j_next, j_cur = j_cur, j_next
    return j_next, pol


@njit(cache=True)
def forward(
    cost: np.ndarray,
    lo: np.ndarray,
    pol: np.ndarray,
    n_state_min: np.ndarray,
    ds: np.ndarray,
    v_state: np.ndarray,
    start_state: int,
) -> tuple[np.ndarray, float, float]:
    """Read the policy out forward from ``start_state``.

    Returns the state index at every node, the moving time [s] and the stage CO2 [g] along the
    policy (-1 states if the policy breaks).
    """
    n_seg = pol.shape[0]
    states = np.zeros(n_seg + 1, dtype=np.int64)
    a = start_state
    states[0] = a
    time_s = 0.0
    co2 = 0.0
    width = pol.shape[1]
    for i in range(n_seg):
        ia = a - n_state_min[i]
        if ia < 0 or ia >= width:
            states[i + 1 :] = -1
            return states, math.inf, math.inf
        t = pol[i, ia]
        if t < 0:
            states[i + 1 :] = -1
            return states, math.inf, math.inf
        b = lo[i, ia] + t
        time_s += 2.0 * ds[i] / (v_state[a] + v_state[b])
        co2 += cost[i, ia, t]
        states[i + 1] = b
        a = b
    return states, time_s, co2
