"""Eco velocity in the plan: CO2 on the eco profile <= CO2 on the predicted one for the same
strategy (315 North preset, Portland up to Council Crest), budget kept, the CLI and the API."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.services.planner import PlanOptions, plan
from app.services.presets import THESIS_315_NORTH as T

STRATEGIES = ["ev_cs", "aecms"]


def _check_eco(p, slack):
    eco = p["eco"]
    assert eco["time_slack"] == slack
    assert eco["time_budget_s"] == pytest.approx(p["trip"]["duration_s"] * (1 + slack))
    assert eco["time_budget_met"]
    assert eco["trip_time_s"] <= eco["time_budget_s"]
    for name in STRATEGIES:
        pred, on_eco = p["strategies"][name], eco["strategies"][name]
        assert on_eco["co2_g"] <= pred["co2_g"], name
        assert eco["co2_saved"][name]["co2_g"] == pytest.approx(pred["co2_g"] - on_eco["co2_g"])
        # the same trip: distance within the 1 Hz trapezoid error
        assert on_eco["distance_m"] == pytest.approx(pred["distance_m"], rel=5e-3)
    ch = eco["chart"]
    assert len(ch["eco"]["distance_m"]) == len(ch["eco"]["speed_mps"]) > 10
    assert max(ch["eco"]["speed_mps"]) <= max(ch["speed_limit"]["speed_mps"]) + 1e-6
    return eco


@pytest.mark.slow
@pytest.mark.parametrize("slack", [0.0, 0.05])
def test_315_north_eco_saves_co2_for_every_strategy(slack):
    opts = PlanOptions(
        region=T["region"],
        via=list(T["via"]),
        round_trips=T["round_trips"],
        strategies=STRATEGIES,
        eco_time_slack=slack,
    )
    p = plan(T["origin"], T["destination"], opts).to_dict()
    eco = _check_eco(p, slack)
    assert not eco["within_all_electric_range"]
    # the stops the eco profile makes are the predictor's: 4 round trips of the same road
    assert eco["mandatory_stops"] % 4 in (0, 3)  # turnarounds and the ends are stops too


@pytest.mark.slow
@pytest.mark.parametrize("slack", [0.0, 0.05])
def test_portland_council_crest_eco_saves_co2_for_every_strategy(slack):
    opts = PlanOptions(region="portland", strategies=STRATEGIES, eco_time_slack=slack)
    p = plan((45.5189, -122.6780), (45.4986, -122.7083), opts).to_dict()
    _check_eco(p, slack)
    assert p["elevation"]["ascent_m"] > 200  # the climb is there


def test_slack_zero_never_overruns_silently():
    opts = PlanOptions(region="columbus", strategies=["aecms"], eco_time_slack=0.0)
    p = plan((39.9981, -83.0400), (40.0309, -83.0291), opts).to_dict()
    eco = p["eco"]
    if eco["time_budget_met"]:
        assert eco["trip_time_s"] <= eco["time_budget_s"]
        assert eco["time_note"] is None
    else:  # the plan says by how much, and what slack would do
        assert eco["min_time_s"] > eco["time_budget_s"]
        assert "time_slack" in eco["time_note"]


def test_a_budget_the_default_grid_misses_is_met_on_a_finer_grid():
    """trip_eco_velocity refines the grid when its default cannot keep the budget: a budget
    between the default grid's fastest profile and the twice-finer grid's."""
    from app.services.eco import trip_eco_road, trip_eco_velocity
    from app.services.planner import join_profiles, route_legs
    from gis.regions import load_region
    from simcore.eco_velocity import DISTANCE_STEP_M, KINETIC_STEP_J_PER_KG, eco_velocity
    from simcore.vehicle import load_vehicle

    region, veh = load_region("columbus"), load_vehicle("challenge_x_phev")
    pts = [(39.9981, -83.0400), (40.0309, -83.0291)]
    prof = join_profiles(region, route_legs(region, pts, "distance", veh, None), True)
    kw = {"driver": "typical", "seed": None, "equivalence_factor": 2.3}
    _, fast1 = trip_eco_velocity(
        prof, veh, round_trips=None, time_budget_s=1.0, soc_min=0.25, soc_max=0.95, name="eco", **kw
    )
    assert not fast1.time_budget_met and fast1.options["refined"] == 1
    road2 = trip_eco_road(prof, "typical", None, None, DISTANCE_STEP_M / 2)
    fast2 = eco_velocity(
        road2,
        veh,
        equivalence_factor=2.3,
        time_budget_s=1.0,
        if_infeasible="fastest",
        kinetic_step_j_per_kg=KINETIC_STEP_J_PER_KG / 2,
    )
    assert (
        fast2.trip_time_s < fast1.trip_time_s - 1.0
    )  # a finer grid launches faster (its law holds over shorter segments)
    budget = 0.5 * (fast1.trip_time_s + fast2.trip_time_s)
    _, eco = trip_eco_velocity(
        prof,
        veh,
        round_trips=None,
        time_budget_s=budget,
        soc_min=0.25,
        soc_max=0.95,
        name="eco",
        **kw,
    )
    assert eco.options["refined"] == 2
    assert eco.time_budget_met and eco.trip_time_s <= budget


def test_plan_option_rejects_a_bad_slack():
    from app.services.planner import PlanOptionError

    with pytest.raises(PlanOptionError, match="time_slack"):
        PlanOptions(eco_time_slack=2.0).validate()


def test_cli_plan_eco(capsys):
    from app.cli import main

    rc = main(
        [
            "plan",
            "--from",
            "39.9981,-83.0400",
            "--to",
            "40.0309,-83.0291",
            "--strategies",
            "aecms",
            "--eco",
            "--time-slack",
            "0.1",
            "--json",
        ]
    )
    assert rc == 0
    p = json.loads(capsys.readouterr().out)
    assert p["eco"]["time_slack"] == 0.1
    v = p["eco"]["velocity"]
    assert np.all(np.diff(v["time_s"]) > 0)
    assert (
        main(
            [
                "plan",
                "--from",
                "39.9981,-83.0400",
                "--to",
                "40.0309,-83.0291",
                "--time-slack",
                "0.1",
            ]
        )
        == 2
    )
    assert "--time-slack needs --eco" in capsys.readouterr().err


def test_api_plan_with_eco_velocity(client):
    from tests.app.conftest import SHORT_PLAN

    r = client.post(
        "/v1/plans",
        json={**SHORT_PLAN, "strategies": ["aecms"], "eco_velocity": {"time_slack": 0.1}},
    )
    assert r.status_code == 201, r.text
    eco = r.json()["eco"]
    assert eco["time_slack"] == 0.1 and "aecms" in eco["strategies"]
    bad = client.post("/v1/plans", json={**SHORT_PLAN, "eco_velocity": {"time_slack": 3}})
    assert bad.status_code == 422
    assert "time_slack" in bad.text
    unknown = client.post("/v1/plans", json={**SHORT_PLAN, "eco_velocity": {"slack": 0.1}})
    assert unknown.status_code == 422
