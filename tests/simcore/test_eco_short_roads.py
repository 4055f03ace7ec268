"""The eco grid on short roads (issue #25 item 6): 1.5-2 km with a stop or a +-6 % hill, the
default solve within 0.5 % of a grid 4x finer than the default, where the default grid alone
was 1-2 % above it."""

from __future__ import annotations

import numpy as np
import pytest

import simcore.eco_velocity as E
from simcore.vehicle import load_vehicle

S_FACTOR = 2.33  # an equivalence factor near CO2 parity on the battery basis


@pytest.fixture(scope="module")
def veh():
    return load_vehicle("challenge_x_phev")


def stop_road(step_m):  # 1.8 km at 20 m/s with a 20 s stop half-way
    fs = np.arange(0.0, 1800.0 + 1e-9, 0.5)
    return E.eco_road_from_constraints(
        fs, np.full(fs.size, 20.0), [900.0], [20.0], [0.0, 1800.0], [0.0, 0.0], step_m
    )


def hill_road(step_m):  # 2 km at 25 m/s: 600 m up at 6 %, 600 m down at 6 %
    fs = np.arange(0.0, 2000.0 + 1e-9, 0.5)
    pd = np.array([0.0, 400.0, 400.1, 1000.0, 1000.1, 1600.0, 1600.1, 2000.0])
    pg = np.array([0.0, 0.0, 0.06, 0.06, -0.06, -0.06, 0.0, 0.0])
    return E.eco_road_from_constraints(fs, np.full(fs.size, 25.0), [], [], pd, pg, step_m)


def _solve(veh, make, k, budget, **kw):
    return E.eco_velocity(
        make(E.DISTANCE_STEP_M / k),
        veh,
        equivalence_factor=S_FACTOR,
        time_budget_s=budget,
        kinetic_step_j_per_kg=E.KINETIC_STEP_J_PER_KG / k,
        if_infeasible="fastest",
        **kw,
    )


@pytest.mark.parametrize("make", [stop_road, hill_road], ids=["stop", "hill"])
def test_short_roads_converge_to_a_4x_finer_grid(veh, make):
    k = E.short_road_refinement(make(E.DISTANCE_STEP_M))
    assert 2 <= k <= E.SHORT_ROAD_MAX_REFINE
    fastest = _solve(veh, make, 1, 0.0).min_time_s  # the default grid's fastest profile
    budget = 1.03 * fastest
    # the reference: 4x finer than the default grid in both steps, its price search run to
    # convergence
    fine = _solve(veh, make, 4, budget, time_tolerance_s=0.02, cost_tolerance=1e-6)
    default_grid = _solve(veh, make, 1, budget)
    solved = _solve(veh, make, k, budget)  # what the plan solves (trip_eco_velocity)
    assert fine.time_budget_met and solved.time_budget_met
    assert solved.trip_time_s <= budget + 1e-9
    assert abs(solved.co2_model_g / fine.co2_model_g - 1.0) <= 0.005
    # the default grid alone is not converged on the hill (what the refinement is for). On the
    # stop road it was (+0.8 % and more) until issue #23 item 6: the light-braking steps the
    # coarse grid sampled paid the rear machine's no-load loss; now they cost the accessories
    # alone and the default grid comes within 0.03 % there.
    if make is hill_road:
        assert default_grid.co2_model_g / fine.co2_model_g - 1.0 > 0.008


def test_long_roads_keep_the_default_grid():
    fs = np.arange(0.0, 20_000.0 + 1e-9, 2.0)
    road = E.eco_road_from_constraints(
        fs, np.full(fs.size, 25.0), [5_000.0, 12_000.0], [20.0, 20.0], [0.0, 2e4], [0.0, 0.0]
    )
    assert E.short_road_refinement(road) == 1
