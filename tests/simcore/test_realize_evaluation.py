"""Tests of simcore.evaluation: strategies on realized drives, the hindsight bound (issue #24)."""

from __future__ import annotations

import numpy as np
import pytest

from simcore.evaluation import (
    EVALUATED_STRATEGIES,
    evaluate_cycle,
    evaluate_realization,
    make_plan,
    speed_rmse_mps,
    summarize,
)
from simcore.simulate import simulate
from simcore.vehicle import load_vehicle
from simcore.velocity import predict_velocity
from simcore.velocity.realize import DriveVariability, join_passes, realize_trip


def _road() -> dict:
    """A 4 km road with a hill: two limits, signals, a stop sign."""
    d = np.arange(0.0, 4000.0 + 1e-9, 10.0)
    lim = np.where(d < 2000, 13.4, 22.0)
    grade = 0.03 * np.sin(d / 600.0)
    stops = np.array([500.0, 1200.0, 2100.0, 3000.0])
    return dict(
        distance_m=d,
        speed_limit_mps=lim,
        stop_distance_m=stops,
        stop_kind=["signal", "stop", "signal", "signal"],
        grade=grade,
    )


ROAD = _road()
#: a low starting SOC so that the floor is reached on 2 round trips (about 16 km)
KW = {"soc_init": 0.33, "soc_min": 0.25}
ROUND_TRIPS = 2


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("challenge_x_phev")


@pytest.fixture(scope="module")
def predicted():
    return predict_velocity(**ROAD, seed=None).round_trip().repeat(ROUND_TRIPS)


@pytest.fixture(scope="module")
def plan(predicted, vehicle):
    return make_plan(predicted, vehicle, KW)


@pytest.fixture(scope="module")
def plan_run(plan, predicted):
    return evaluate_cycle(plan, predicted)


def test_zero_variability_gives_the_plans_numbers(plan, plan_run):
    r = evaluate_realization(
        plan, ROAD, 9, 0, variability=DriveVariability.none(), round_trips=ROUND_TRIPS
    )
    for name in EVALUATED_STRATEGIES:
        assert r["strategies"][name] == plan_run["strategies"][name], name
    assert r["hindsight_dp"]["co2_g_per_mi"] == plan_run["hindsight_dp"]["co2_g_per_mi"]
    assert r["speed_rmse_mps"] == 0.0


def test_plan_numbers_are_the_strategies_own(plan, plan_run, predicted, vehicle):
    """On the predicted drive the evaluation's ev_cs, aecms (eq. 4.6), the DP factor's ECMS and
    the hindsight DP are the registry's strategies run directly, and the DP reference's
    A-ECMS ends where the DP plan does (it follows the plan's own path)."""
    direct = {
        "ev_cs": simulate(predicted, vehicle, "ev_cs", **KW),
        "aecms_linear": simulate(predicted, vehicle, "aecms", soc_reference="linear", **KW),
        "ecms_dp_factor": simulate(
            predicted,
            vehicle,
            "ecms",
            **KW,
            equivalence_factor=plan.dp_equivalence_factor,
            penalty=False,
        ),
    }
    for name, res in direct.items():
        assert plan_run["strategies"][name]["co2_g_per_mi"] == res.co2.co2_g_per_mi, name
    free = simulate(predicted, vehicle, "dp", terminal="free", **KW)
    assert plan_run["hindsight_dp"]["co2_g_per_mi"] == free.co2.co2_g_per_mi


def test_hindsight_dp_bounds_every_strategy_on_every_realization(plan):
    for i in range(3):
        r = evaluate_realization(plan, ROAD, 21, i, round_trips=ROUND_TRIPS)
        h = r["hindsight_dp"]["co2_g_per_mi"]
        assert r["speed_rmse_mps"] > 0.0
        for name, s in r["strategies"].items():
            assert s["soc_floor_violation_steps"] == 0, name
            assert h <= s["co2_g_per_mi"], (i, name, h, s["co2_g_per_mi"])


def test_same_seed_same_numbers(plan):
    a = [evaluate_realization(plan, ROAD, 4, i, round_trips=ROUND_TRIPS) for i in range(2)]
    b = [evaluate_realization(plan, ROAD, 4, i, round_trips=ROUND_TRIPS) for i in range(2)]
    assert a == b
    out = summarize(a, a[0])
    assert out["realizations"] == 2
    for name in EVALUATED_STRATEGIES:
        assert len(out["strategies"][name]["co2_g_per_mi"]) == 2
        assert len(out["strategies"][name]["soc_end"]) == 2
    assert len(out["hindsight_dp"]["co2_g_per_mi"]) == 2
    assert out["speed_rmse_mps"] == [x["speed_rmse_mps"] for x in a]


def test_speed_rmse_of_a_uniform_offset():
    """Two constant-speed drives 1 m/s apart differ by 1 m/s RMS on the distance grid
    (apart from the launch and the stop, which the grid sees at their distances)."""
    from simcore.cycles import DriveCycle

    t = np.arange(0.0, 1001.0)
    a = DriveCycle("a", t, np.full(t.size, 10.0))
    b = DriveCycle("b", t, np.full(t.size, 11.0))
    assert speed_rmse_mps(a, b) == pytest.approx(1.0, abs=1e-12)
    trip = realize_trip(ROAD, 1, 0, passes=2)
    cyc = join_passes([p.cycle for p in trip], "x")
    assert speed_rmse_mps(cyc, cyc) == 0.0
