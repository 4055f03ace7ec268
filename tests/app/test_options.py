"""One options model end to end (issue #22 item 1): a plan made with every non-default option
keeps every one of them through the store, the re-plan, the route comparison, the preflight
and a re-run; and the CO2 settings travel as one value."""

from __future__ import annotations

import json

import pytest

from app.schemas import PlanOptions, PlanRequest
from app.services import replan as R
from app.services.planner import plan
from app.services.presets import KINNEAR_RD, NORTH_BROADWAY
from simcore.co2 import Co2BasisError, Co2Settings, trip_co2

#: Every option away from its default: the CO2 settings (wall basis, charger 0.8, a grid
#: intensity), a strategy option (kp), a plan-and-strategy option (control_step_w), the
#: driver, the route cost, the SOC start, the seed and the route comparison.
NON_DEFAULT = dict(
    region="columbus",
    route_cost="co2",
    strategies=["aecms"],
    co2_basis="wall",
    charger_efficiency=0.8,
    grid_co2_g_per_kwh=450.0,
    kp=1.5,
    control_step_w=500.0,
    driver="brisk",
    seed=7,
    soc_init=0.8,
    compare_routes=True,
    full_velocity=True,
)


def _latlon(p):
    return {"lat_deg": p[0], "lon_deg": p[1]}


@pytest.fixture(scope="module")
def made():
    """The plan, as the store keeps it (JSON), and its options object."""
    opts = PlanOptions(**NON_DEFAULT)
    p = plan(KINNEAR_RD, NORTH_BROADWAY, opts).to_dict()
    p.pop("traces")
    stored = json.loads(json.dumps(p))  # what the store writes and reads back
    return opts, stored


def test_every_option_survives_the_store(made):
    opts, stored = made
    back = PlanOptions.model_validate(stored["options"])
    assert back == opts
    # each non-default option by name, so a field the model forgets to keep fails here
    for key, value in NON_DEFAULT.items():
        assert getattr(back, key) == value, key
    assert back.strategy_kwargs("aecms") == {"kp": 1.5, "control_step_w": 500.0}


def test_the_request_gives_the_same_options_object(made):
    """The HTTP request (flat fields, via as objects, eco as a nested object) gives the same
    typed options as the library call."""
    opts, _ = made
    body = {
        "origin": _latlon(KINNEAR_RD),
        "destination": _latlon(NORTH_BROADWAY),
        **NON_DEFAULT,
    }
    req = PlanRequest.model_validate(body)
    assert req.options() == opts
    via = (40.01, -83.035)
    with_eco = PlanRequest.model_validate(
        {**body, "via": [_latlon(via)], "eco_velocity": {"time_slack": 0.05}}
    ).options()
    assert with_eco.via == [via] and with_eco.eco_time_slack == 0.05
    assert PlanOptions.model_validate(with_eco.as_dict()) == with_eco


def test_the_replan_context_keeps_every_option_and_the_plans_co2(made):
    """Before #22 the re-plan kept a hand-written list of option names: a wall-basis plan was
    re-priced on the battery basis (charger 0.86) and the strategy options were dropped."""
    from simcore.strategies import get_strategy

    opts, stored = made
    ctx = R.plan_context("options-test", stored)
    assert ctx.opts == opts
    pb = ctx.problem
    assert (pb.co2_basis, pb.charger_efficiency, pb.grid_co2_g_per_kwh) == ("wall", 0.8, 450.0)
    assert pb.control_step_w == 500.0 and pb.soc_init == 0.8
    assert pb.co2_settings == opts.co2
    # the re-plan's trip re-run with the plan's own strategy and options prices CO2 as the
    # fresh plan did, on the same basis
    res = get_strategy("aecms", **ctx.opts.strategy_kwargs("aecms")).solve(pb)
    fresh = stored["strategies"]["aecms"]
    assert res.co2.co2_basis == fresh["co2_basis"] == "wall"
    assert res.co2.co2_g == pytest.approx(fresh["co2_g"], rel=1e-9)
    # and the wall basis is what it says: the battery basis's grid term over 0.8, at 450 g/kWh
    battery = trip_co2(
        pb.vehicle,
        fuel_g=res.co2.fuel_g,
        soc_initial=res.soc_initial,
        soc_final=res.soc_final,
        distance_m=pb.trip_distance_m,
        grid_co2_g_per_kwh=450.0,
    )
    assert res.co2.grid_co2_g == pytest.approx(battery.grid_co2_g / 0.8, rel=1e-12)


def test_the_route_comparison_prices_the_plans_route_as_the_plan(made):
    """The co2 row of the comparison is the plan's own route (route_cost co2) under the
    plan's own problem: same strategy, CO2 settings and control_step_w, so the same CO2."""
    _, stored = made
    rows = {r["route_cost"]: r for r in stored["route_comparison"]}
    assert set(rows) == {"distance", "time", "co2"}
    assert {r["co2_basis"] for r in rows.values()} == {"wall"}
    assert rows["co2"]["length_m"] == pytest.approx(stored["route"]["length_m"], rel=1e-12)
    assert rows["co2"]["co2_g"] == pytest.approx(stored["strategies"]["aecms"]["co2_g"], rel=1e-9)


def test_a_rerun_and_the_preflight_see_the_same_trip(made):
    from app.services.preflight import preflight_plan
    from app.settings import Settings

    opts, stored = made
    again = plan(KINNEAR_RD, NORTH_BROADWAY, PlanOptions.model_validate(stored["options"]))
    assert again.options == opts
    assert again.to_dict()["strategies"]["aecms"]["co2_g"] == pytest.approx(
        stored["strategies"]["aecms"]["co2_g"], rel=1e-9
    )
    est = preflight_plan(KINNEAR_RD, NORTH_BROADWAY, stored["options"], Settings())
    assert est.n_steps == len(stored["velocity"]["time_s"])  # full_velocity: every step


def test_the_worker_takes_the_preflights_trip(made, monkeypatch):
    """The preflight's legs, profile and velocity go to the worker, which does not route
    again, and the plan is the one computed from scratch."""
    from app.services import planner
    from app.services.preflight import preflight_plan
    from app.settings import Settings

    opts, stored = made
    est = preflight_plan(KINNEAR_RD, NORTH_BROADWAY, stored["options"], Settings())
    assert est.trip is not None

    def no_routing(*args, **kwargs):
        raise AssertionError("the worker routed again")

    monkeypatch.setattr(planner, "route_legs", no_routing)
    monkeypatch.setattr(planner, "join_profiles", no_routing)
    monkeypatch.setattr(planner, "cycle_from_profile", no_routing)
    worker = planner.plan(
        KINNEAR_RD, NORTH_BROADWAY, opts.model_copy(update={"compare_routes": False}), trip=est.trip
    ).to_dict()
    # the same road (the ETA is left out: gis prices a route's turns and curves a little
    # differently once a time route has cached the region's arrays, 0.0004 s in 503 s here)
    assert worker["route"]["geojson"]["geometry"] == stored["route"]["geojson"]["geometry"]
    assert worker["route"]["length_m"] == stored["route"]["length_m"]
    assert worker["velocity"]["speed_mps"] == stored["velocity"]["speed_mps"]
    assert worker["strategies"]["aecms"]["co2_g"] == pytest.approx(
        stored["strategies"]["aecms"]["co2_g"], rel=1e-9
    )


def test_co2_settings_are_checked_once():
    with pytest.raises(Co2BasisError, match="co2_basis"):
        Co2Settings(basis="plug")
    with pytest.raises(Co2BasisError, match="charger_efficiency"):
        Co2Settings(basis="wall", charger_efficiency=1.2)
    with pytest.raises(Co2BasisError, match="grid_co2_g_per_kwh"):
        Co2Settings(grid_co2_g_per_kwh=-1.0)


def test_the_vocabulary_matches_simcore():
    from app.vocabulary import DEFAULT_STRATEGIES, DRIVERS
    from simcore.strategies import list_strategies
    from simcore.velocity import DRIVER_PRESETS

    assert set(DRIVERS) == set(DRIVER_PRESETS)
    assert set(DEFAULT_STRATEGIES) <= set(list_strategies())
    assert [str(s) for s in PlanOptions().strategies] == list(DEFAULT_STRATEGIES)


def test_request_fields_keep_every_bound_of_the_strategy_options():
    """The request's generated strategy-option fields state each option's bounds and pattern
    (schemathesis's positive_data_acceptance found a DP ``terminal`` of "" refused by the
    strategy although the request schema allowed it)."""
    from app.schemas import PlanRequest, SimulationRequest
    from simcore.strategies import option_fields

    names = ("ge", "gt", "le", "lt", "max_length", "pattern")
    json_key = {
        "ge": "minimum",
        "gt": "exclusiveMinimum",
        "le": "maximum",
        "lt": "exclusiveMaximum",
        "max_length": "maxLength",
        "pattern": "pattern",
    }
    checked = 0
    for model in (PlanRequest, SimulationRequest):
        props = model.model_json_schema()["properties"]
        for name, f in option_fields().items():
            want = {
                json_key[b]: getattr(m, b) for m in f.field.metadata for b in names if hasattr(m, b)
            }
            if not want:
                continue
            prop = props[name]
            got = next(a for a in prop.get("anyOf", [prop]) if a.get("type") != "null")
            for k, v in want.items():
                assert got.get(k) == v, (model.__name__, name, k)
                checked += 1
    assert checked > 20  # the options do have bounds (and terminal its pattern)
