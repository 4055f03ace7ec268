"""Eco velocity (simcore.eco_velocity) against independent references.

* The steady speed minimising CO2 per metre on flat ground, found by a direct scan over speeds
  and over every rear-axle power of the powertrain model (no cost surface, no DP).
* A brute-force enumeration of every state sequence on a tiny road (its own feasibility rules).
* Limits, stops and the time budget checked on the 1 Hz cycle against the input road.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import simcore.eco_velocity.solve as ES  # the module whose TUBE_MIN_CELLS the solver reads
from simcore import _eco_kernels as K
from simcore import eco_velocity as E
from simcore.powertrain import N_FLOW, _rear_limits_w, braking_flows, powertrain_of, traction_flows
from simcore.vehicle import load_vehicle, road_load_force_n

S_FACTOR = 2.33  # an equivalence factor near CO2 parity on the battery basis


@pytest.fixture(scope="module")
def veh():
    return load_vehicle("challenge_x_phev")


def flat_road(length_m, cap_mps=30.0, stops=(), dwell_s=20.0, step_m=E.DISTANCE_STEP_M):
    fs = np.arange(0.0, length_m + 1e-9, 2.0)
    return E.eco_road_from_constraints(
        fs,
        np.full(fs.size, cap_mps),
        list(stops),
        [dwell_s] * len(stops),
        [0.0, length_m],
        [0.0, 0.0],
        step_m,
    )


def scan_rate_g_s(veh, v, p_wheel, s=S_FACTOR):
    """Equivalent fuel rate of the best split by a direct scan of rear powers (100 W steps)."""
    pt = powertrain_of(veh)
    voc = float(np.interp(0.5 * (veh.soc_min + veh.soc_max), veh.ocv_soc, veh.ocv_v))
    out = np.zeros(N_FLOW)
    if p_wheel <= 0:  # coasting or braking: regeneration and the accessories, no choice
        braking_flows(pt, v, p_wheel, 1.0, out)
        pb = out[1]
        r = veh.r_discharge_ohm if pb > 0 else veh.r_charge_ohm
        return s / veh.fuel_lhv_j_per_g * voc * (voc - math.sqrt(voc * voc - 4 * r * pb)) / (2 * r)
    lo, hi = _rear_limits_w(pt, v)
    best = math.inf
    for pr in [*np.arange(lo, min(hi, p_wheel), 100.0), p_wheel]:
        if traction_flows(pt, v, p_wheel, float(pr), out):
            pb = out[1]
            r = veh.r_discharge_ohm if pb > 0 else veh.r_charge_ohm
            i = (voc - math.sqrt(voc * voc - 4 * r * pb)) / (2 * r)
            best = min(best, out[0] + s / veh.fuel_lhv_j_per_g * voc * i)
    return best


def test_flat_cruise_is_the_steady_optimum_from_an_independent_scan(veh):
    speeds = np.arange(4.0, 25.0, 0.25)
    per_m = []
    for v in speeds:
        p = float(road_load_force_n(veh, np.array([v]), np.array([0.0]), np.array([0.0]))[0]) * v
        per_m.append(scan_rate_g_s(veh, v, p) / v)
    per_m = np.array(per_m)
    res = E.eco_velocity(flat_road(20_000.0), veh, equivalence_factor=S_FACTOR)
    mid = (res.distance_m >= 5_000) & (res.distance_m <= 15_000)
    d, v = res.distance_m[mid], res.speed_mps[mid]
    dt = 2 * np.diff(d) / (v[:-1] + v[1:])
    # The cruise pulses and glides between neighbouring grid states (the engine is more
    # efficient at higher load). Since issue #23 item 6 a glide whose wheel power is slightly
    # negative costs only the accessories (the rear machine stays off instead of paying its
    # no-load loss), so gliding pays and the mean speed is no longer the steady optimum's
    # (measured 9.3 against 10.5 m/s). Checked instead against the same independent scan: the
    # DP's own profile, each segment costed by the scan at its mean speed and acceleration,
    # is no dearer per metre than the steady optimum, and it stays near its mean.
    mass = veh.mass_kg
    v_seg = 0.5 * (v[:-1] + v[1:])
    acc = np.diff(0.5 * v * v) / np.diff(d)
    cost_g = 0.0
    for vs, a_s, dts in zip(v_seg, acc, dt, strict=True):
        f = float(road_load_force_n(veh, np.array([vs]), np.array([0.0]), np.array([0.0]))[0])
        cost_g += scan_rate_g_s(veh, vs, (f + mass * a_s) * vs) * dts
    assert cost_g / np.diff(d).sum() <= per_m.min() * (1.0 + 1e-3)
    v_mean = np.diff(d).sum() / dt.sum()
    assert np.all(np.abs(v - v_mean) <= 1.0)
    # and, evaluated segment by segment with the scan (not the DP's cost surface), it costs no
    # more per metre than the best steady speed (0.5 % for the 1 kW power grid of the surface)
    vm = 0.5 * (v[:-1] + v[1:])
    acc = np.diff(v**2) / (2 * np.diff(d))
    force = road_load_force_n(veh, vm, acc, np.zeros_like(vm))
    g = 0.0
    for k in range(vm.size):
        p = float(force[k] * vm[k])
        g += scan_rate_g_s(veh, float(vm[k]), p) * dt[k]
    assert g / np.diff(d).sum() <= 1.005 * per_m.min()


def test_a_loose_budget_changes_nothing_and_a_tight_one_is_met(veh):
    road = flat_road(5_000.0, stops=[2_500.0])
    free = E.eco_velocity(road, veh, equivalence_factor=S_FACTOR)
    assert free.time_price_g_per_s == 0.0
    loose = E.eco_velocity(
        road, veh, equivalence_factor=S_FACTOR, time_budget_s=free.trip_time_s + 10
    )
    np.testing.assert_array_equal(loose.speed_mps, free.speed_mps)
    # the fastest profile: a budget out of reach, and the fastest returned
    fastest = E.eco_velocity(
        road, veh, equivalence_factor=S_FACTOR, time_budget_s=1.0, if_infeasible="fastest"
    )
    assert not fastest.time_budget_met
    assert fastest.trip_time_s == pytest.approx(fastest.min_time_s)
    whole = E.eco_velocity(road, veh, equivalence_factor=S_FACTOR, tube_j_per_kg=None)
    assert whole.min_time_s <= fastest.trip_time_s <= 1.005 * whole.min_time_s
    budget = 0.5 * (free.trip_time_s + fastest.trip_time_s)
    tight = E.eco_velocity(road, veh, equivalence_factor=S_FACTOR, time_budget_s=budget)
    assert tight.trip_time_s <= budget
    assert tight.time_price_g_per_s > 0
    assert tight.co2_model_g > free.co2_model_g  # time costs CO2
    assert tight.cycle.duration_s <= math.ceil(budget)
    with pytest.raises(E.TimeBudgetError, match="time_slack"):
        E.eco_velocity(
            road, veh, equivalence_factor=S_FACTOR, time_budget_s=0.99 * whole.min_time_s
        )


def test_limits_stops_and_comfort_on_the_1hz_cycle(veh):
    length = 3_000.0
    fs = np.arange(0.0, length + 1e-9, 2.0)
    cap = np.where(fs < 1_200.0, 25.0, 12.0)
    cap[(fs >= 2_000.0) & (fs <= 2_010.0)] = 5.0  # a turn
    stops = [800.0, 2_600.0]
    road = E.eco_road_from_constraints(fs, cap, stops, [20.0, 2.0], [0.0, length], [0.0, 0.0])
    free = E.eco_velocity(road, veh, equivalence_factor=0.5)  # cheap battery: a faster optimum
    res = E.eco_velocity(
        road, veh, equivalence_factor=0.5, time_budget_s=0.5 * (free.trip_time_s + free.min_time_s)
    )
    # at every fine point the motion's v^2 (linear in distance between nodes) is within its cap
    d, v = res.distance_m, res.speed_mps
    free_pts = ~np.isin(fs, stops) & (fs > 0) & (fs < length)
    v2 = np.interp(fs[free_pts], d, v**2)
    assert np.all(v2 <= cap[free_pts] ** 2 + 1e-6)
    assert (
        v2.max() > 0.9 * 25.0**2 or cap[free_pts].min() == 5.0
    )  # the caps are reached, not avoided
    # 1 Hz: speed at each second's exact position within the larger cap of its two fine neighbours
    cyc = res.cycle
    j = np.clip(np.searchsorted(fs, res.sample_distance_m), 1, fs.size - 1)
    bound = np.maximum(cap[j - 1], cap[j])
    assert np.all(cyc.speed_mps <= bound + 1e-6)
    # and at the turn (2000-2010 m) no faster than its 5 m/s
    at_turn = (res.sample_distance_m >= 2_000.0) & (res.sample_distance_m <= 2_010.0)
    assert np.all(cyc.speed_mps[at_turn] <= 5.0 + 1e-6)
    pos = res.sample_distance_m
    # a standstill of the right length at each stop
    for s_stop, dwell in zip(stops, [20.0, 2.0], strict=True):
        at = np.flatnonzero((np.abs(pos - s_stop) < 3.0) & (cyc.speed_mps == 0.0))
        assert at.size >= math.floor(dwell)
    # comfort: acceleration within the typical driver's law, deceleration within 1.5 m/s^2
    a = np.diff(res.speed_mps**2) / (2 * np.diff(res.distance_m))
    a_max = np.maximum(1.4 - 0.040 * res.speed_mps[1:], 0.25)
    assert np.all(a <= a_max + 1e-9)
    assert np.all(a >= -1.5 - 1e-9)
    acc = np.diff(cyc.speed_mps)
    assert acc.max() <= 1.4 + 1e-9 and acc.min() >= -1.5 - 1e-9
    assert res.trip_time_s <= res.time_budget_s


def test_hill_slows_before_the_crest_and_rolls_down_the_other_side(veh):
    length = 6_000.0
    pd = np.array([0.0, 2_000.0, 2_000.1, 3_000.0, 3_000.1, 4_000.0, 4_000.1, length])
    pg = np.array([0.0, 0.0, 0.05, 0.05, -0.05, -0.05, 0.0, 0.0])
    fs = np.arange(0.0, length + 1e-9, 2.0)
    road = E.eco_road_from_constraints(fs, np.full(fs.size, 25.0), [], [], pd, pg)
    flat = E.eco_road_from_constraints(
        fs, np.full(fs.size, 25.0), [], [], [0.0, length], [0.0, 0.0]
    )
    budget = (
        1.1 * E.eco_velocity(flat, veh, equivalence_factor=S_FACTOR, time_budget_s=None).min_time_s
    )
    res = E.eco_velocity(road, veh, equivalence_factor=S_FACTOR, time_budget_s=budget)
    d, v = res.distance_m, res.speed_mps
    approach = v[(d > 1_000) & (d < 1_800)].mean()
    crest = v[np.argmin(np.abs(d - 3_000.0))]
    bottom = v[(d > 3_500) & (d < 4_200)].max()
    assert crest < approach - 1.0  # trades speed for height before the crest
    assert bottom > crest + 2.0  # and takes it back on the descent
    # the speed falls on the way up: kinetic energy spent on the climb
    climb = v[(d >= 2_400) & (d <= 3_000)]
    assert climb[-1] < climb[0]


def _admissible(va, vb, ds, a0=1.4, b=0.040, floor=0.25, decel=1.5):
    acc = (vb * vb - va * va) / (2 * ds)
    return -decel - 1e-12 <= acc <= max(a0 - b * vb, floor) + 1e-12 and va + vb > 0


def test_dp_matches_brute_force_on_a_tiny_road(veh):
    # 6 nodes (stop at both ends), 12 kinetic-energy states: 12^4 interior sequences
    length, step, de = 100.0, 20.0, 5.0
    fs = np.arange(0.0, length + 1e-9, 1.0)
    cap = np.full(fs.size, 11.0)
    pd, pg = np.array([0.0, 50.0, 50.1, length]), np.array([0.02, 0.02, -0.03, -0.03])
    road = E.eco_road_from_constraints(fs, cap, [], [], pd, pg, step)
    assert road.distance_m.size == 6
    for mu in (0.0, 1.5):
        res = (
            E.eco_velocity(
                road, veh, equivalence_factor=S_FACTOR, kinetic_step_j_per_kg=de, time_budget_s=None
            )
            if mu == 0
            else None
        )
        # stage costs as the DP sees them, read back for the enumeration
        tab = E.transition_tables(road, veh, equivalence_factor=S_FACTOR, kinetic_step_j_per_kg=de)
        cost, lo, cnt, ds, v_state, n_max = (
            tab.cost,
            tab.lo,
            tab.cnt,
            tab.ds,
            tab.v_state,
            tab.n_state_max,
        )
        assert n_max[1] == int(0.5 * 11.0**2 / de + 1e-9)

        def stage(i, a, b, cost=cost, lo=lo, cnt=cnt, ds=ds, v_state=v_state, mu=mu):
            if not (lo[i, a] <= b < lo[i, a] + cnt[i, a]):
                return math.inf
            return float(cost[i, a, b - lo[i, a]]) + mu * 2 * ds[i] / (v_state[a] + v_state[b])

        best, best_seq = math.inf, None
        for mid in itertools.product(range(1, n_max[1] + 1), repeat=4):
            seq = (0, *mid, 0)
            if not all(
                _admissible(v_state[a], v_state[b], ds[i])
                for i, (a, b) in enumerate(itertools.pairwise(seq))
            ):
                continue
            total = sum(stage(i, a, b) for i, (a, b) in enumerate(itertools.pairwise(seq)))
            if total < best:
                best, best_seq = total, seq
        assert best_seq is not None and math.isfinite(best)
        amin = tab.n_state_min
        assert not amin.any()  # the whole grid: no band
        j_all, pol = K.backward(cost, lo, cnt, amin, ds, v_state, mu, 0, 0)
        j0 = j_all[0]
        states, _, _ = K.forward(cost, lo, pol, amin, ds, v_state, 0)
        assert j0 == pytest.approx(best, rel=1e-6)
        dp_total = sum(stage(i, a, b) for i, (a, b) in enumerate(itertools.pairwise(states)))
        assert dp_total == pytest.approx(best, rel=1e-6)
        if res is not None:
            np.testing.assert_allclose(res.speed_mps, v_state[np.asarray(best_seq)])


def test_every_admissible_transition_is_offered(veh):
    """The DP's transition set equals the independent rule (accel law, decel, caps)."""
    de = 5.0
    road = flat_road(200.0, cap_mps=20.0)
    tab = E.transition_tables(road, veh, equivalence_factor=S_FACTOR, kinetic_step_j_per_kg=de)
    lo, cnt, ds, v_state, n_max = tab.lo, tab.cnt, tab.ds, tab.v_state, tab.n_state_max
    assert n_max.max() == int(0.5 * 20.0**2 / de + 1e-9)
    for i in range(ds.size):
        for a in range(n_max[i] + 1):
            if road.stop[i] and a > 0:
                continue
            if not road.stop[i] and a == 0:
                continue
            want = [
                b
                for b in range(n_max[i + 1] + 1)
                if (b == 0) == bool(road.stop[i + 1]) and _admissible(v_state[a], v_state[b], ds[i])
            ]
            got = list(range(lo[i, a], lo[i, a] + cnt[i, a]))
            assert got == want, (i, a)


def test_bad_options_say_what_to_change(veh):
    road = flat_road(1_000.0)
    with pytest.raises(E.EcoVelocityError, match="kinetic_step_j_per_kg"):
        E.eco_velocity(road, veh, equivalence_factor=S_FACTOR, kinetic_step_j_per_kg=200.0)
    with pytest.raises(E.EcoVelocityError, match="equivalence_factor"):
        E.eco_velocity(road, veh, equivalence_factor=-1.0)


def test_standing_costs_the_accessories_from_the_battery(veh):
    """The zero-power point (standing) against the battery's own terminal equation: the
    accessories' power P drawn at the window's mid OCV, I = (V - sqrt(V^2 - 4 R P)) / 2R,
    priced at s V I / Q_lhv; and it is the cheap singular point the surface steps around
    (its traction neighbour at +500 W carries the machines' low-torque losses; its braking
    neighbour at -500 W costs the accessories alone: at that light braking the rear machine
    would draw from the bus, so it stays off, issue #23 item 6, and the front share is below
    the engine's drag, so the BAS does not turn)."""
    s = 2.3
    voc = float(np.interp(0.5 * (veh.soc_min + veh.soc_max), veh.ocv_soc, veh.ocv_v))
    r = veh.r_discharge_ohm
    current = (voc - math.sqrt(voc * voc - 4.0 * r * veh.aux_w)) / (2.0 * r)
    expect = s * voc * current / veh.fuel_lhv_j_per_g
    rate = E._standstill_rate_g_s(veh, s, None, None, 1000.0)
    assert rate == pytest.approx(expect, rel=1e-6)
    v_axis, p_axis, surface, _ = E.cost_surface(veh, s, speed_max_mps=20.0, power_min_w=-50e3)
    assert not np.any(p_axis == 0.0)  # the axis steps around P = 0
    j = int(np.searchsorted(p_axis, 0.0))
    assert np.all(surface[: int(20 / 0.5), j] > 1.4 * rate)
    np.testing.assert_allclose(surface[: int(20 / 0.5), j - 1], rate, rtol=1e-9)


def test_coarsened_road_keeps_every_limit_stop_and_the_mean_grade(veh):
    """The coarse road of the tube search against the fine one it comes from."""
    fs = np.arange(0.0, 1_000.0 + 1e-9, 2.0)
    cap = np.where((fs > 300) & (fs < 340), 8.0, 20.0)
    pd = np.array([0.0, 500.0, 1_000.0])
    pg = np.array([0.03, -0.02, 0.01])
    road = E.eco_road_from_constraints(fs, cap, [600.0], [15.0], pd, pg, 10.0)
    c = road.coarsened()
    assert set(c.distance_m) <= set(road.distance_m)
    np.testing.assert_array_equal(c.distance_m[c.stop], road.distance_m[road.stop])
    assert c.dwell_s.sum() == road.dwell_s.sum()
    assert np.all(np.diff(c.distance_m) >= np.diff(road.distance_m).min())
    assert c.distance_m.size < 0.6 * road.distance_m.size
    # grade: the same integral over the road
    assert np.sum(c.grade * np.diff(c.distance_m)) == pytest.approx(
        np.sum(road.grade * np.diff(road.distance_m)), rel=1e-12
    )

    # every limit of the fine road, at its position: node caps and inner caps
    def limits(r):
        d = r.distance_m
        pos = d[r.inner_segment] + r.inner_fraction * np.diff(d)[r.inner_segment]
        keep = np.isfinite(r.node_cap_mps)
        out = dict(zip(np.round(d[keep], 6), r.node_cap_mps[keep], strict=True))
        out.update(zip(np.round(pos, 6), r.inner_cap_mps, strict=True))
        return out

    assert limits(c) == limits(road)
    assert np.all(np.diff(c.inner_segment) >= 0)


def test_tube_finds_the_whole_grids_profile(veh):
    """The tube around the twice-coarser profile against the whole grid, same road and budget.

    A road with stops, a slow stretch and a hill, long enough to need the tube; the tube's
    answer may differ from the whole grid's only where the whole grid's profile leaves the
    tube, which the solve would then report (and widen)."""
    fs = np.arange(0.0, 6_000.0 + 1e-9, 2.0)
    cap = np.where((fs > 2_000) & (fs < 2_400), 11.0, 25.0)
    pd = np.array([0.0, 1_000.0, 1_500.0, 4_000.0, 4_600.0, 6_000.0])
    pg = np.array([0.0, 0.04, -0.04, 0.0, 0.02, 0.0])
    road = E.eco_road_from_constraints(fs, cap, [1_200.0, 3_500.0], [10.0, 30.0], pd, pg, 10.0)
    # searches run to convergence, so that two searches reach the same price (at the default
    # tolerances each stops within 0.05 % CO2 of its own bracket)
    kw = {
        "equivalence_factor": S_FACTOR,
        "kinetic_step_j_per_kg": 1.25,
        "price_tolerance": 1e-7,
        "time_tolerance_s": 1e-4,
        "cost_tolerance": 1e-7,
    }
    fast = E.eco_velocity(road, veh, tube_j_per_kg=None, **kw).min_time_s
    for budget in (None, 1.1 * fast):
        whole = E.eco_velocity(road, veh, tube_j_per_kg=None, time_budget_s=budget, **kw)
        E_tube_min = ES.TUBE_MIN_CELLS
        try:
            ES.TUBE_MIN_CELLS = 0  # this road is small enough for the whole grid by default
            tube = E.eco_velocity(road, veh, time_budget_s=budget, **kw)
            # centred on a given profile (a re-plan's: the plan's own) there is no coarse solve
            given = E.eco_velocity(
                road,
                veh,
                time_budget_s=budget,
                tube_centre=(whole.distance_m, whole.speed_mps),
                price_guess=whole.time_price_g_per_s or None,
                **kw,
            )
            # ... unless the profile is far from it: then the coarse solve centres the tube
            far = E.eco_velocity(
                road,
                veh,
                time_budget_s=budget,
                tube_centre=(whole.distance_m, np.full(whole.speed_mps.size, 25.0)),
                **kw,
            )
        finally:
            ES.TUBE_MIN_CELLS = E_tube_min
        assert given.options["tube_centre"] == "given" and given.options["coarse_solves"] == 0
        assert given.co2_model_g == pytest.approx(whole.co2_model_g, rel=1e-4)
        assert far.options.get("tube_centre") != "given" and far.options["coarse_solves"] > 0
        assert far.co2_model_g == pytest.approx(whole.co2_model_g, rel=1e-4)
        assert "tube_j_per_kg" in tube.options and "tube_j_per_kg" not in whole.options
        assert tube.options["cells"] < 0.5 * whole.options["cells"]
        assert not tube.options["tube_binding"]
        assert tube.co2_model_g == pytest.approx(whole.co2_model_g, rel=1e-4)
        if budget is not None:
            assert tube.trip_time_s <= budget and whole.trip_time_s <= budget
        assert np.max(np.abs(tube.speed_mps - whole.speed_mps)) < 1.0


def test_a_tube_too_narrow_widens(veh):
    road = flat_road(4_000.0, cap_mps=25.0, stops=(2_000.0,), step_m=10.0)
    saved = ES.TUBE_MIN_CELLS
    try:
        ES.TUBE_MIN_CELLS = 0
        res = E.eco_velocity(
            road, veh, equivalence_factor=S_FACTOR, kinetic_step_j_per_kg=1.25, tube_j_per_kg=0.5
        )
    finally:
        ES.TUBE_MIN_CELLS = saved
    whole = E.eco_velocity(
        road, veh, equivalence_factor=S_FACTOR, kinetic_step_j_per_kg=1.25, tube_j_per_kg=None
    )
    assert res.options["tube_widened"] >= 1 and res.options["tube_j_per_kg"] > 0.5
    assert res.co2_model_g >= whole.co2_model_g * (1 - 1e-9)
