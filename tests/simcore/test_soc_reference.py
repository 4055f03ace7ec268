"""SOC references of the A-ECMS family (issue #23 item 3)."""

from __future__ import annotations

import numpy as np
import pytest

from simcore.cycles import DriveCycle, load_cycle
from simcore.problem import TripProblem
from simcore.replan import with_soc_reference
from simcore.strategies import get_strategy
from simcore.strategies._reference import soc_reference_by_sample


def test_energy_reference_is_eq_4_6_on_a_flat_steady_drive():
    """Same power every step and no stop: energy is proportional to distance, so the energy
    reference is eq. 4.6's line."""
    t = np.arange(3001, dtype=float)
    p = TripProblem.create(DriveCycle("steady", t, np.full(t.size, 25.0)))
    got = soc_reference_by_sample(p, "energy", 0.0)
    want = p.soc_ref(np.asarray(p.cycle.distance_m))
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_energy_reference_drops_on_the_climb_and_rises_on_the_descent():
    t = np.arange(2001, dtype=float)
    grade = np.where(t < 1000, 0.04, -0.04)
    p = TripProblem.create(DriveCycle("hill", t, np.full(t.size, 20.0), grade).repeat(8))
    ref = soc_reference_by_sample(p, "energy", 0.0)
    d = np.diff(ref)
    n = 2000
    climb = d[:1000]
    descent = d[1000:n]
    # 4 % down at 20 m/s: gravity gives 16.4 kW against 8.5 kW of road load, so the machines
    # recover and the reference rises
    assert np.all(climb < 0) and np.all(descent > 0)
    assert ref[0] == pytest.approx(p.soc_init) and ref[-1] == pytest.approx(p.soc_ref_end)


def test_dp_reference_is_the_dp_plan():
    p = TripProblem.create(load_cycle("udds").repeat(4))
    start = get_strategy("aecms").solve(p).options["engine_start_fuel_g"]
    ref = soc_reference_by_sample(p, "dp", start)
    dp = get_strategy("dp", soc_points=1401, engine_start_fuel_g=start).solve(p)
    np.testing.assert_allclose(ref, dp.soc, atol=1e-9)


@pytest.mark.parametrize("strategy", ["aecms", "aecms_preview"])
def test_a_replans_reference_wins(strategy):
    """simcore.replan hands the vehicle a curve; no option replaces it."""
    p = TripProblem.create(load_cycle("udds").repeat(3))
    d = np.asarray(p.cycle.distance_m)
    rp = with_soc_reference(p, [0.0, d[-1]], [p.soc_init, 0.4])
    a = get_strategy(strategy, soc_reference="dp").solve(rp)
    b = get_strategy(strategy, soc_reference="linear").solve(rp)
    np.testing.assert_array_equal(a.soc, b.soc)


def test_preview_with_the_dp_reference_depletes_on_a_hill():
    """UDDS up a 3 % grade for its first half, back down, 3 round trips (204 m of climb):
    eq. 4.6's line leaves the preview A-ECMS 0.02 above the floor; the DP's path takes it to
    within 0.005 (measured 0.270 against 0.253)."""
    c = load_cycle("udds")
    g = np.where(np.arange(c.time_s.size) < c.time_s.size // 2, 0.03, 0.0)
    p = TripProblem.create(DriveCycle("hill", c.time_s, c.speed_mps, g).round_trip().repeat(3))
    lin = get_strategy("aecms_preview", soc_reference="linear").solve(p)
    dpr = get_strategy("aecms_preview", soc_reference="dp").solve(p)
    assert dpr.soc_final <= p.soc_min + 0.01 < lin.soc_final
    assert dpr.co2.co2_g < lin.co2.co2_g
    assert dpr.soc_floor_violation_steps == 0


@pytest.mark.parametrize("strategy", ["aecms", "aecms_preview"])
def test_the_defaults_deplete_on_a_hill_and_beat_ev_cs(strategy):
    """Issue #23 item 3's target for the defaults (docs/VEHICLE.md, 'A-ECMS SOC references'),
    on the hill above: within 0.02 of the floor and not above ev_cs; the thesis's law on
    eq. 4.6 (kp = 2) is the contrast."""
    c = load_cycle("udds")
    g = np.where(np.arange(c.time_s.size) < c.time_s.size // 2, 0.03, 0.0)
    p = TripProblem.create(DriveCycle("hill", c.time_s, c.speed_mps, g).round_trip().repeat(3))
    ev_cs = get_strategy("ev_cs").solve(p)
    got = get_strategy(strategy).solve(p)
    assert got.soc_final <= p.soc_min + 0.02
    assert got.co2.co2_g <= ev_cs.co2.co2_g
    assert got.soc_floor_violation_steps == 0
    thesis = get_strategy(strategy, soc_reference="linear", feedback="eq47", kp=2.0).solve(p)
    assert thesis.soc_final > got.soc_final
