"""Charge-depletion plans (#11): the CO2 basis, the DP's terminal SOC and objective, the SOC
floor at standstill, the all-electric range, engine starts."""

from __future__ import annotations

import numpy as np
import pytest

from simcore.co2 import trip_co2
from simcore.cycles import DriveCycle, load_cycle
from simcore.problem import InvalidOptionError, TripProblem, replay
from simcore.strategies import get_strategy
from simcore.vehicle import load_vehicle
from tests.simcore.engine_rule import starts_of

CAUSAL = ["ev_cs", "ecms", "aecms", "aecms_preview"]


def _with_stop(cycle: DriveCycle, stop_s: int) -> DriveCycle:
    t = np.concatenate([cycle.time_s, cycle.time_s[-1] + np.arange(1, stop_s + 1, dtype=float)])
    v = np.concatenate([cycle.speed_mps, np.zeros(stop_s)])
    return DriveCycle(f"{cycle.name} + {stop_s} s stop", t, v, np.zeros_like(t))


@pytest.fixture(scope="module")
def udds6_long_stop() -> TripProblem:
    return TripProblem.create(_with_stop(load_cycle("udds").repeat(6), 3600))


def test_battery_basis_prices_the_cells_energy_and_wall_divides_by_the_charger():
    """Against an independent integral of the OCV table (trapezoid on a fine grid)."""
    veh = load_vehicle()
    s = np.linspace(0.3, 0.9, 200_001)
    e_kwh = veh.capacity_c * np.trapezoid(np.interp(s, veh.ocv_soc, veh.ocv_v), s) / 3.6e6
    kw = dict(
        fuel_g=0.0, soc_initial=0.9, soc_final=0.3, distance_m=1609.344, grid_co2_g_per_kwh=567.0
    )
    batt = trip_co2(veh, **kw)
    wall = trip_co2(veh, **kw, co2_basis="wall", charger_efficiency=0.8)
    assert batt.co2_basis == "battery" and wall.co2_basis == "wall"
    assert batt.grid_energy_kwh == pytest.approx(e_kwh, rel=1e-9)
    assert batt.grid_co2_g == pytest.approx(567.0 * e_kwh, rel=1e-9)
    assert wall.grid_co2_g == pytest.approx(567.0 * e_kwh / 0.8, rel=1e-9)
    assert wall.battery_energy_kwh == pytest.approx(batt.battery_energy_kwh)
    assert "battery energy" in batt.caption and "0.8" in wall.caption


def test_default_basis_is_the_thesis_and_reaches_every_result():
    p = TripProblem.create(load_cycle("udds"))
    assert p.co2_basis == "battery"
    r = get_strategy("ev_cs").solve(p)
    summary = r.summary()
    assert summary["co2_basis"] == "battery" and summary["options"]["co2_basis"] == "battery"
    pw = TripProblem.create(load_cycle("udds"), co2_basis="wall")
    rw = get_strategy("ev_cs").solve(pw)
    # same controls, same physics: only the price of the battery's energy changes
    assert rw.co2.fuel_g == pytest.approx(r.co2.fuel_g)
    assert rw.co2.grid_co2_g == pytest.approx(r.co2.grid_co2_g / pw.vehicle.charger_eff, rel=1e-12)


@pytest.mark.parametrize(
    "bad",
    [
        {"co2_basis": "plug"},
        {"co2_basis": "wall", "charger_efficiency": 1.5},
        {"co2_basis": "wall", "charger_efficiency": 0.0},
    ],
)
def test_bad_basis_is_an_option_error(bad):
    with pytest.raises(InvalidOptionError):
        TripProblem.create(load_cycle("udds"), **bad)


@pytest.mark.parametrize("name", CAUSAL)
def test_causal_strategies_hold_the_floor_through_a_long_stop(udds6_long_stop, name):
    """UDDS x 6 then an hour stopped: the 700 W accessories would drain ~2.5 kWh; the engine
    idles and the BAS covers them instead, and nothing falls below soc_min."""
    p = udds6_long_stop
    r = get_strategy(name).solve(p)
    assert r.soc_floor_violation_steps == 0
    assert r.soc.min() >= p.soc_min - 1e-9
    s = r.steps
    stop = slice(p.cycle.n_steps - 3600, None)
    charging = s["bas_elec_w"][stop] < 0
    # wherever the engine runs while stopped, the BAS delivers exactly the accessory load
    # (the battery neither drains nor charges): an energy balance, not a stored number
    np.testing.assert_allclose(-s["bas_elec_w"][stop][charging], p.vehicle.aux_w, rtol=1e-12)
    np.testing.assert_allclose(s["battery_power_w"][stop][charging], 0.0, atol=1e-9)
    assert np.all(s["fuel_rate_g_s"][stop][charging] > 0)


def test_floor_violations_are_counted():
    """Engine never on over a stop from just above the floor: the count equals the samples
    below it, from the accessory drain computed by hand (charge per second / capacity)."""
    veh = load_vehicle()
    n = 600
    cyc = DriveCycle("stop", np.arange(n + 1, dtype=float), np.zeros(n + 1))
    p = TripProblem.create(cyc, soc_init=0.2510)
    r = replay(p, np.zeros(n), strategy="engine off")
    voc = np.interp(0.25, veh.ocv_soc, veh.ocv_v)
    i_a = (voc - np.sqrt(voc * voc - 4 * veh.r_discharge_ohm * veh.aux_w)) / (
        2 * veh.r_discharge_ohm
    )
    dsoc = i_a / veh.capacity_c  # per second, OCV flat to 0.1 % over 0.001 SOC
    first_below = int(np.ceil((0.2510 - 0.25) / dsoc))
    assert abs(r.soc_floor_violation_steps - (n + 1 - first_below)) <= 1
    assert r.summary()["soc_floor_violation_steps"] == r.soc_floor_violation_steps


@pytest.fixture(scope="module")
def udds6() -> TripProblem:
    return TripProblem.create(load_cycle("udds").repeat(6))


def test_dp_terminal_target_and_floor(udds6):
    h = (udds6.soc_max - udds6.soc_min) / 1400
    target = get_strategy("dp", terminal="0.5").solve(udds6)
    assert abs(target.soc_final - 0.5) <= h + 1e-6 and target.extras["terminal_reached"]
    floor = get_strategy("dp").solve(udds6)
    assert floor.options["terminal"] == "floor"
    # the charge-depletion plan reaches the floor within one grid step (issue #11 item 2), and
    # never below it
    assert 0.0 <= floor.soc.min() - udds6.soc_min <= h and floor.extras["terminal_reached"]
    assert floor.soc_floor_violation_steps == 0
    # keeping half the battery costs CO2 on a trip that could use it all
    assert target.co2.co2_g > floor.co2.co2_g


def test_dp_fuel_objective_uses_no_more_fuel(udds6):
    # within the grid's discretisation error: on the default grid the fuel plan is 0.09 % off
    # its own optimum here (1535.4 g against the CO2 plan's 1534.0 g); on 401 points 0.25 %
    co2 = get_strategy("dp", terminal="free").solve(udds6)
    fuel = get_strategy("dp", terminal="free", objective="fuel").solve(udds6)
    assert fuel.co2.fuel_g <= co2.co2.fuel_g * (1 + 1e-3)
    assert co2.co2.co2_g <= fuel.co2.co2_g * (1 + 1e-3)


@pytest.mark.parametrize("bad", ["empty", "1.5", "-0.1"])
def test_dp_bad_terminal(bad):
    with pytest.raises(InvalidOptionError, match="terminal"):
        get_strategy("dp", terminal=bad)


def test_all_electric_range_and_the_reference():
    """One UDDS (7.5 mi) is within the all-electric range; six are not."""
    short = TripProblem.create(load_cycle("udds"))
    long = TripProblem.create(load_cycle("udds").repeat(6))
    assert short.within_all_electric_range and not long.within_all_electric_range
    ev = get_strategy("ev_cs").solve(short)
    assert ev.co2.fuel_g == 0.0  # all-electric: the independent check of the estimate
    assert short.all_electric_end_soc == pytest.approx(ev.soc_final, abs=1e-9)
    assert short.soc_ref_end == pytest.approx(ev.soc_final) and long.soc_ref_end == long.soc_min
    dp = get_strategy("dp").solve(short)
    assert not dp.extras["terminal_reached"]  # the floor is out of reach: said, not pretended
    # ... and not chased: the all-electric drive is one of the DP's plans, so the charge-
    # depletion DP costs no more than it (a penalty towards the unreachable floor made it burn
    # fuel to end a few Wh lower)
    assert dp.co2.co2_g <= ev.co2.co2_g * (1 + 1e-4)
    assert dp.soc_final == pytest.approx(ev.soc_final, abs=2e-3)


def test_engine_starts_are_counted(udds6):
    for name in ["ev_cs", "aecms", "dp"]:
        r = get_strategy(name).solve(udds6)
        s = r.steps
        # the start rule by a different route (forward fill, tests/simcore/engine_rule.py)
        want = starts_of(s["fuel_rate_g_s"], udds6.table().kind, s["engine_drag_w"])
        assert r.engine_starts == int(want.sum())
        # at most one start per run of fuel steps (the runs the old count gave)
        on = s["fuel_rate_g_s"] > 0
        edges = np.flatnonzero(np.diff(np.concatenate(([0], on.astype(int), [0]))) == 1)
        assert r.engine_starts <= edges.size
        assert r.summary()["engine_starts"] == r.engine_starts
    assert get_strategy("ev_cs").solve(TripProblem.create(load_cycle("udds"))).engine_starts == 0
