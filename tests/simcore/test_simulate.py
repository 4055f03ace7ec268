"""The backward model end to end with the EV/CS baseline: balance, limits, behaviour."""

from __future__ import annotations

import numpy as np
import pytest

from simcore.cycles import DriveCycle, load_cycle
from simcore.problem import engine_start_steps
from simcore.simulate import Co2Settings, InvalidOptionError, TripProblem, co2_settings, simulate
from simcore.strategies import UnknownStrategyError, get_strategy
from simcore.units import M_PER_MI


@pytest.fixture(scope="module")
def udds6():
    return simulate(load_cycle("udds").repeat(6), strategy="ev_cs")


def energy_residual_w(r) -> np.ndarray:
    """engine + battery terminal = wheel + friction brake + driveline + machine losses + aux."""
    s = r.steps
    lhs = s["engine_power_w"] + s["battery_power_w"]
    rhs = (
        s["wheel_power_w"]
        + s["brake_power_w"]
        + s["driveline_loss_w"]
        + s["machine_loss_w"]
        + s["engine_drag_w"]
        + 700.0
    )
    return (lhs - rhs) / (np.abs(lhs) + np.abs(rhs) + 1.0)


def test_energy_balance_closes_every_step(udds6):
    assert np.max(np.abs(energy_residual_w(udds6))) < 1e-6


def test_battery_energy_balance(udds6):
    """Chemical energy out of the cells = terminal energy + I^2 R loss, summed over the trip,
    equals the open-circuit energy of the SOC swing (the SOC update is by charge)."""
    from simcore.co2 import battery_energy_between_j

    s = udds6.steps
    veh = TripProblem.create(load_cycle("udds")).vehicle
    chem_j = np.sum((s["battery_power_w"] + s["battery_loss_w"]) * s["dt_s"])
    ocv_j = battery_energy_between_j(veh, udds6.soc_final, udds6.soc_initial)
    assert chem_j == pytest.approx(ocv_j, rel=2e-3)


def test_soc_stays_in_window_and_limits_hold(udds6):
    assert udds6.soc.min() >= 0.25 - 1e-9
    assert udds6.soc.max() <= 0.95 + 1e-12
    s = udds6.steps
    assert s["battery_current_a"].min() >= -150.0 - 1e-9
    assert s["battery_power_w"].min() >= -40000.0 - 1e-6
    assert s["motor_power_w"].max() <= 67000.0 + 1e-6
    assert s["brake_power_w"].min() >= 0.0


def test_regeneration_is_cut_at_full_battery():
    # starting full, the first braking must not push SOC above soc_max: friction takes it
    r = simulate(load_cycle("udds"), strategy="ev_cs", soc_init=0.95)
    assert r.soc.max() <= 0.95 + 1e-12


def test_ev_cs_on_udds6_follows_trace_electric_then_sustaining(udds6):
    assert udds6.shortfall_steps == 0
    fuel = udds6.steps["fuel_rate_g_s"]
    first_fuel = int(np.argmax(fuel > 0))
    # all-electric first: no fuel until the SOC is near soc_min ...
    assert udds6.soc[first_fuel] < 0.25 + 0.02
    # ... and after that the SOC is sustained near soc_min
    tail = udds6.soc[first_fuel:]
    assert np.all(np.abs(tail - 0.26) < 0.02)
    assert udds6.co2.fuel_g > 0


def test_all_electric_range_close_to_design(udds6):
    """The thesis designed the pack for 20 miles all-electric (section 3.1.2)."""
    d = udds6.distance_m[int(np.argmax(udds6.steps["fuel_rate_g_s"] > 0))] / M_PER_MI
    assert 15.0 < d < 30.0


def test_engine_starts_when_motor_alone_cannot_meet_demand():
    # US06 asks for more than 67 kW at times: the engine must help even with a full battery
    # (without a minimum on-time the engine runs only at such steps; with the default 60 s
    # it starts only at them and then runs its minimum on-time, idling through stops)
    r = simulate(load_cycle("us06"), strategy="ev_cs", min_engine_on_s=0.0)
    s = r.steps
    assert r.shortfall_steps == 0
    assert np.any(s["engine_power_w"] > 0)
    on = s["engine_power_w"] > 0
    assert np.all(s["wheel_power_w"][on] > 0)
    assert r.soc_final > 0.5  # still charge depleting
    held = simulate(load_cycle("us06"), strategy="ev_cs")
    h = held.steps
    starts = engine_start_steps(h["fuel_rate_g_s"], h["kind"], h["engine_drag_w"] > 0.0)
    assert starts.any() and np.all(h["wheel_power_w"][starts] > 0)
    assert held.soc_final > 0.5


def test_co2_is_fuel_plus_grid(udds6):
    c = udds6.co2
    assert c.co2_g == pytest.approx(c.fuel_g * 2.8237 + c.grid_energy_kwh * 567.0, rel=1e-4)
    assert c.co2_g_per_mi == pytest.approx(c.co2_g / (udds6.distance_m[-1] / M_PER_MI))


def test_grid_intensity_override_changes_only_grid_share():
    cyc = load_cycle("udds")
    a = simulate(cyc, strategy="ev_cs")
    b = simulate(cyc, strategy="ev_cs", co2=Co2Settings(grid_co2_g_per_kwh=0.0))
    assert b.co2.co2_g == pytest.approx(a.co2.fuel_co2_g)


def test_shortfall_is_recorded_not_dropped():
    # 0 -> 40 m/s in 4 s asks ~10 m/s^2: far beyond the powertrain
    t = np.arange(8.0)
    v = np.array([0, 10, 20, 30, 40, 40, 20, 0.0])
    r = simulate(DriveCycle("launch", t, v), strategy="ev_cs")
    assert r.shortfall_steps >= 3
    assert r.shortfall_energy_j > 1e5


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(soc_min=0.96),
        dict(soc_init=0.2, soc_min=0.25),
        dict(soc_init=1.2),
        dict(control_step_w=0.0),
    ],
)
def test_bad_options(kwargs):
    with pytest.raises(InvalidOptionError):
        simulate(load_cycle("udds"), strategy="ev_cs", **kwargs)


def test_a_bad_co2_setting():
    # the three CO2 settings are one value since #22 item 6 (simulate(co2=...)); a bad one
    # given separately is still the InvalidOptionError naming it
    with pytest.raises(InvalidOptionError, match="grid_co2_g_per_kwh"):
        simulate(load_cycle("udds"), strategy="ev_cs", co2=co2_settings(grid_co2_g_per_kwh=-1.0))


def test_unknown_strategy():
    with pytest.raises(UnknownStrategyError, match="unknown strategy 'fastest'"):
        get_strategy("fastest")


def test_result_series_shapes(udds6):
    n = len(udds6.time_s)
    assert udds6.soc.shape == (n,)
    for name, series in udds6.steps.items():
        assert series.shape == (n - 1,), name
    cols = udds6.trace_columns()
    assert set(cols) >= {
        "time_s",
        "speed_mps",
        "grade",
        "soc",
        "engine_power_w",
        "motor_power_w",
        "battery_power_w",
        "fuel_rate_g_s",
        "brake_power_w",
    }
