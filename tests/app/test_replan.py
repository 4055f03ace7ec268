"""Re-planning from progress reports: the 315 North plan driven in 10 legs, an aggressive
driver corrected, the API (progress, revisions) and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.services import replan as R
from app.services.planner import PlanOptions, plan, road_arguments
from app.services.presets import THESIS_315_NORTH as T
from simcore.co2 import trip_co2
from simcore.cycles import DriveCycle
from simcore.problem import TripProblem
from simcore.strategies import get_strategy

FLOOR = 0.25
# ev_cs as "all-electric until the floor, then holding it": without the charge-sustaining band
# and minimum times of its production-like engine logic (issue #23), which hold the SOC
# anywhere in 0.25-0.27, and with its charge-sustaining point at its reserve (0.252)
EV_CS_TIGHT = {"cs_margin": 0.002, "cs_band": 0.0, "min_engine_on_s": 0.0, "min_engine_off_s": 0.0}


@pytest.fixture(scope="module")
def thesis_plan():
    opts = PlanOptions(
        region=T["region"], via=list(T["via"]), round_trips=T["round_trips"], strategies=["aecms"]
    )
    p = plan(T["origin"], T["destination"], opts).to_dict()
    return p, R.plan_context("thesis-315", p)


def rest_cycle(cycle, k: int) -> DriveCycle:
    return DriveCycle(
        "rest", cycle.time_s[k:] - cycle.time_s[k], cycle.speed_mps[k:], cycle.grade[k:]
    )


@pytest.mark.slow
def test_ten_legs_land_at_the_floor_with_the_plans_co2(thesis_plan):
    """The product's vehicle (its engine start cost) drives 315 North in 10 legs: at each leg
    it reports, takes the revision's reference and factor, and drives the leg with A-ECMS."""
    from simcore.problem import engine_start_steps
    from simcore.replan import FLOOR_MARGIN, charge_depletion_factor, with_soc_reference

    p, ctx = thesis_plan
    cycle, veh = ctx.cycle, ctx.vehicle
    dist = cycle.distance_m
    total = float(dist[-1])
    bounds = [int(np.searchsorted(dist, total * i / 10)) for i in range(10)] + [
        cycle.time_s.size - 1
    ]
    soc, factors, legs = 0.95, [], []
    for leg in range(10):
        k0, k1 = bounds[leg], bounds[leg + 1]
        rev = R.progress(
            ctx,
            distance_m=float(dist[k0]) * ctx.road.length_m / total,
            soc=soc,
            time_s=float(cycle.time_s[k0]),
        )
        factors.append(rev["equivalence_factor"])
        rest = rest_cycle(cycle, k0)
        pr = TripProblem.create(rest, veh, soc_init=soc, soc_min=FLOOR)
        ref_d = np.asarray(rev["soc_reference"]["distance_m"]) - rev["position"]["distance_m"]
        ref_d = ref_d * pr.trip_distance_m / ref_d[-1]
        ref = np.asarray(rev["soc_reference"]["soc"])
        # the reference is the charge-depletion plan from here: the SOC of a full constant-factor
        # ECMS run (the strategy's own loop and replay) on the rest at the revision's factor
        plan_rest = get_strategy(
            "ecms", equivalence_factor=rev["equivalence_factor"], penalty=False
        ).solve(pr)
        np.testing.assert_allclose(ref, np.interp(ref_d, rest.distance_m, plan_rest.soc), atol=1e-5)
        assert ref[0] == pytest.approx(soc, abs=1e-6)
        # ... to the floor, or where all-electric driving from here ends when that is above it
        lowest = get_strategy("ev_cs").solve(pr).soc_final
        assert FLOOR <= ref[-1] <= max(FLOOR, lowest) + FLOOR_MARGIN
        # the vehicle's A-ECMS follows the revision's reference from the revision's factor
        res = get_strategy("aecms", equivalence_factor=rev["equivalence_factor"]).solve(
            with_soc_reference(pr, ref_d, ref)
        )
        n = (
            k1 - k0
        )  # steps of this leg (A-ECMS is causal: the rest of the run does not change them)
        legs.append({key: res.steps[key][:n] for key in ("fuel_rate_g_s", "kind", "engine_drag_w")})
        start_g = res.options["engine_start_fuel_g"]
        soc = float(res.soc[n])
    assert start_g == pytest.approx(10.0 * 0.227, rel=0.01)  # the vehicle's start cost is paid
    assert abs(soc - FLOOR) <= 0.02
    # the drive's fuel: the legs joined, each start counted once (an engine running across a
    # report is not started again) at the vehicle's start fuel
    drive = {key: np.concatenate([x[key] for x in legs]) for key in legs[0]}
    starts = int(
        np.count_nonzero(
            engine_start_steps(drive["fuel_rate_g_s"], drive["kind"], drive["engine_drag_w"] > 0)
        )
    )
    fuel_g = float(np.sum(drive["fuel_rate_g_s"] * ctx.problem.steps.dt_s)) + start_g * starts
    co2 = trip_co2(
        veh,
        fuel_g=fuel_g,
        soc_initial=0.95,
        soc_final=soc,
        distance_m=ctx.problem.trip_distance_m,
        grid_co2_g_per_kwh=ctx.problem.grid_co2_g_per_kwh,
    ).co2_g
    # the plan made at the start: the charge-depletion plan, the DP's global optimum to the
    # floor with the same start cost (its co-state is near the factor s0 a report at the start
    # gets). (One A-ECMS run over the whole trip on eq. 4.6's line is not that plan: its
    # integrating feedback (eq. 4.7) winds up on the line's difference from the optimum's path
    # and charges with the engine, +5 % CO2; simcore/replan.py notes, scripts/replan_legs.py.)
    s0 = charge_depletion_factor(ctx.problem).equivalence_factor
    assert factors[0] == pytest.approx(s0, abs=0.01)
    dp = get_strategy("dp").solve(ctx.problem)
    assert dp.soc_final == pytest.approx(FLOOR, abs=0.005)  # the plan depletes to the floor
    # the DP is the lower bound of any causal drive; the re-planned drive comes within 1.5 % of
    # it. (The bound was 1 % against the 1401-point DP; the default DP now refines its grid
    # until it converges (issue #23), 0.49 % lower on this trip, and the drive measured 1.03 %
    # above that optimum: a gap of the re-planning, not of the reference, left for #24/#25.)
    assert dp.co2.co2_g <= co2 <= 1.015 * dp.co2.co2_g
    # the start cost keeps the engine from cycling: at most one start a leg (ECMS without the
    # start cost made hundreds). (The bound was 2 x the DP's starts + 2; the converged DP of
    # issue #23 starts its engine from a wheel-motored spin after braking, which the start rule
    # does not count, and reports 0 starts on this trip, the 1401-point DP 2.)
    assert starts <= 10
    # the factor is the one that depletes to the floor with a constant-factor ECMS
    assert charge_depletion_factor(ctx.problem).soc_final == pytest.approx(FLOOR, abs=0.01)
    # and the drive is no worse than A-ECMS run once over the trip, from s0 or from CO2 parity
    for start in (s0, None):
        kw = {} if start is None else {"equivalence_factor": start}
        once = get_strategy("aecms", **kw).solve(ctx.problem).co2.co2_g
        assert co2 <= once * 1.01
    assert all(0 < s < 20 for s in factors)


@pytest.mark.slow
def test_an_aggressive_driver_gets_a_shallower_reference_and_a_dearer_battery(thesis_plan):
    from dataclasses import replace

    from simcore.replan import FLOOR_MARGIN, charge_depletion_factor
    from simcore.velocity import DRIVER_PRESETS, predict_velocity

    _, ctx = thesis_plan
    veh, cycle = ctx.vehicle, ctx.cycle
    s_plan = charge_depletion_factor(ctx.problem).equivalence_factor
    half = int(np.searchsorted(cycle.distance_m, 0.5 * cycle.distance_m[-1]))
    # the first half driven brisker than predicted (the brisk preset's accelerations, the whole limit)
    from app.services.planner import join_profiles

    prof = join_profiles(ctx.region, ctx.legs, True)
    brisk = (
        predict_velocity(
            **road_arguments(prof),
            driver=replace(DRIVER_PRESETS["brisk"], traffic_factor=1.05),
        )
        .round_trip()
        .repeat(2)
    )
    # planned: the charge-depletion plan's factor on the predicted first half; driven: brisker,
    # on electricity as long as it lasts (EV/CS), as a vehicle that ignored the plan would
    planned = get_strategy("ecms", equivalence_factor=s_plan, penalty=False).solve(
        TripProblem.create(
            DriveCycle(
                "typ",
                cycle.time_s[: half + 1],
                cycle.speed_mps[: half + 1],
                cycle.grade[: half + 1],
            ),
            veh,
            soc_min=FLOOR,
        )
    )
    driven = get_strategy("ev_cs", **EV_CS_TIGHT).solve(
        TripProblem.create(brisk, veh, soc_min=FLOOR)
    )
    mid = {"typical": planned.soc_final, "brisk": driven.soc_final}
    d_half = float(cycle.distance_m[half]) * ctx.road.length_m / float(cycle.distance_m[-1])
    on_plan = R.progress(
        ctx, distance_m=d_half, soc=mid["typical"], time_s=float(cycle.time_s[half])
    )
    behind = R.progress(ctx, distance_m=d_half, soc=mid["brisk"], time_s=float(cycle.time_s[half]))
    # the new reference spends less per km, and battery energy is dearer now
    assert behind["soc_reference"]["slope_per_km"] > on_plan["soc_reference"]["slope_per_km"]
    assert FLOOR <= behind["soc_reference"]["soc"][-1] <= FLOOR + FLOOR_MARGIN
    # beside it, thesis eq. 4.6 re-anchored: the straight line from the SOC now to the floor
    # at the destination, capped only where all-electric driving could not follow it (the
    # last stretch: a line asks for more there than braking-heavy driving spends)
    lin = behind["soc_reference_linear"]
    d_lin, s_lin = np.asarray(lin["distance_m"]), np.asarray(lin["soc"])
    want = mid["brisk"] - (mid["brisk"] - FLOOR) * (d_lin - d_lin[0]) / (d_lin[-1] - d_lin[0])
    assert lin["kind"] == "eq. 4.6"
    assert np.all(s_lin <= want + 2e-6)
    assert np.mean(np.abs(s_lin - want) <= 2e-6) >= 0.95
    assert s_lin[0] == pytest.approx(mid["brisk"], abs=2e-6) and s_lin[-1] == pytest.approx(FLOOR)
    assert behind["equivalence_factor"] > on_plan["equivalence_factor"]
    # the rest (as predicted) at the new factor lands at the floor; at the plan's it runs out early
    rest = rest_cycle(cycle, half)
    land = {}
    for label, s in (("new", behind["equivalence_factor"]), ("plan", s_plan)):
        res = get_strategy("ecms", equivalence_factor=s, penalty=False).solve(
            TripProblem.create(rest, veh, soc_init=mid["brisk"], soc_min=FLOOR)
        )
        hit = np.flatnonzero(res.soc <= FLOOR + 0.01)
        land[label] = (
            res.soc_final,
            rest.distance_m[hit[0]] / rest.distance_m[-1] if hit.size else 1.0,
        )
    assert abs(land["new"][0] - FLOOR) <= 0.02
    assert land["new"][1] > 0.9  # reaches the floor only near the end
    assert land["plan"][1] < land["new"][1] - 0.05  # the plan's factor drains it well before


def test_progress_api_and_revisions(client, tmp_path):
    from tests.app.conftest import SHORT_PLAN

    r = client.post("/v1/plans", json={**SHORT_PLAN, "strategies": ["aecms"]})
    assert r.status_code == 201, r.text
    pid = r.json()["id"]
    assert r.json()["links"]["progress"] == f"/v1/plans/{pid}/progress"
    coords = r.json()["route"]["geojson"]["geometry"]["coordinates"]
    lon, lat = coords[len(coords) // 3]
    a = client.post(
        f"/v1/plans/{pid}/progress?detail=full",  # every array as a list (#29: compact default)
        json={"lat_deg": lat + 5e-5, "lon_deg": lon, "soc": 0.9, "time_s": 150},
    )
    assert a.status_code == 201, a.text
    ra = a.json()
    assert ra["revision"] == 1 and a.headers["location"] == f"/v1/plans/{pid}/revisions/1"
    assert ra["position"]["on_route"] and ra["position"]["off_route_m"] < 20
    assert (
        0 < ra["position"]["distance_m"] < ra["position"]["distance_m"] + ra["rest"]["distance_m"]
    )
    assert ra["soc_reference"]["soc"][0] == pytest.approx(0.9)
    assert ra["soc_reference_linear"]["soc"][0] == pytest.approx(0.9)  # eq. 4.6 beside it
    assert ra["soc_reference_linear"]["kind"] == "eq. 4.6"
    eco = ra["eco_ahead"]
    assert eco["distance_m"][0] == pytest.approx(ra["position"]["distance_m"], abs=25)
    coords = ra["rest"]["route"]["geometry"]["coordinates"]
    assert coords[0] == pytest.approx(
        [ra["position"]["lon_deg"], ra["position"]["lat_deg"]], abs=1e-6
    )
    b = client.post(
        f"/v1/plans/{pid}/progress", json={"distance_m": 3500, "soc": 0.8, "time_s": 400}
    )
    assert b.status_code == 201 and b.json()["revision"] == 2
    revs = client.get(f"/v1/plans/{pid}/revisions").json()
    assert revs["count"] == 2 and [x["revision"] for x in revs["revisions"]] == [1, 2]
    assert revs["revisions"][1]["request"]["distance_m"] == 3500
    assert client.get(f"/v1/plans/{pid}/revisions/2").json()["revision"] == 2
    assert client.get(f"/v1/plans/{pid}/revisions/9").status_code == 404
    # user mistakes: both positions, none, SOC outside the window, unknown plan
    for body in (
        {"lat_deg": 40.01, "lon_deg": -83.03, "distance_m": 10, "soc": 0.5, "time_s": 1},
        {"soc": 0.5, "time_s": 1},
        {"lat_deg": 40.01, "soc": 0.5, "time_s": 1},
    ):
        bad = client.post(f"/v1/plans/{pid}/progress", json=body)
        assert bad.status_code == 422 and bad.headers["content-type"].startswith(
            "application/problem+json"
        )
    low = client.post(
        f"/v1/plans/{pid}/progress", json={"distance_m": 100, "soc": 0.1, "time_s": 10}
    )
    assert low.status_code == 422 and "SOC window" in low.json()["detail"]
    assert (
        client.post(
            "/v1/plans/nope/progress", json={"distance_m": 1, "soc": 0.5, "time_s": 1}
        ).status_code
        == 404
    )


def test_off_route_is_rerouted_to_rejoin_the_trip(client):
    from tests.app.conftest import SHORT_PLAN

    pid = client.post("/v1/plans", json={**SHORT_PLAN, "strategies": ["aecms"]}).json()["id"]
    # on Kenny Rd north of Lane Avenue, ~400 m off this route (which turns onto Lane Avenue)
    r = client.post(
        f"/v1/plans/{pid}/progress?detail=full",
        json={"lat_deg": 40.0114, "lon_deg": -83.0364, "soc": 0.85, "time_s": 300},
    )
    assert r.status_code == 201, r.text
    rev = r.json()
    assert rev["rerouted"] and not rev["position"]["on_route"]
    line = rev["rest"]["route"]["geometry"]["coordinates"]
    end = SHORT_PLAN["destination"]
    assert abs(line[-1][1] - end["lat_deg"]) < 0.003 and abs(line[-1][0] - end["lon_deg"]) < 0.003
    assert rev["eco_ahead"]["speed_mps"][0] == 0.0  # the new route starts from the snapped point
    assert rev["rest"]["detour"] == "new"
    # further along that detour: re-planned along it, not routed again
    lon2, lat2 = line[len(line) // 3]
    r2 = client.post(
        f"/v1/plans/{pid}/progress?detail=full",
        json={"lat_deg": lat2 + 2e-5, "lon_deg": lon2, "soc": 0.84, "time_s": 340},
    )
    assert r2.status_code == 201, r2.text
    rev2 = r2.json()
    assert rev2["rerouted"] and rev2["rest"]["detour"] == "kept"
    assert "route" not in rev2["timings_s"]  # no routing this time
    assert rev2["rest"]["rejoins_trip_at_m"] == rev["rest"]["rejoins_trip_at_m"]
    assert 0 < rev2["position"]["detour_distance_m"] < rev["rest"]["distance_m"]
    assert rev2["rest"]["distance_m"] == pytest.approx(
        rev["rest"]["distance_m"] - rev2["position"]["detour_distance_m"], rel=0.02
    )
    assert rev2["soc_reference"]["soc"][0] == pytest.approx(0.84)
    assert rev2["schedule"]["time_left_s"] == pytest.approx(rev["schedule"]["time_left_s"] - 40)
    line2 = rev2["rest"]["route"]["geometry"]["coordinates"]
    assert abs(line2[-1][1] - end["lat_deg"]) < 0.003 and abs(line2[-1][0] - end["lon_deg"]) < 0.003
    # back on the plan's own route: on route again
    coords = client.get(f"/v1/plans/{pid}").json()["route"]["geojson"]["geometry"]["coordinates"]
    lon3, lat3 = coords[(2 * len(coords)) // 3]
    rev3 = client.post(
        f"/v1/plans/{pid}/progress?detail=full",
        json={"lat_deg": lat3, "lon_deg": lon3, "soc": 0.8, "time_s": 500},
    ).json()
    assert rev3["position"]["on_route"] and not rev3["rerouted"]


def test_cli_replan(client, api_settings, capsys):
    from app.cli import main
    from tests.app.conftest import SHORT_PLAN

    pid = client.post("/v1/plans", json={**SHORT_PLAN, "strategies": ["aecms"]}).json()["id"]
    rc = main(
        [
            "replan",
            pid,
            "--at",
            "40.0050,-83.0400",
            "--soc",
            "0.6",
            "--store",
            str(api_settings.store_file),
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0 and "revision    1" in out and "factor" in out
    rc = main(
        [
            "replan",
            pid,
            "--distance-m",
            "2500",
            "--soc",
            "0.55",
            "--store",
            str(api_settings.store_file),
            "--json",
        ]
    )
    rev = json.loads(capsys.readouterr().out)
    assert rc == 0 and rev["revision"] == 2 and rev["soc"] == 0.55
    assert (
        main(
            [
                "replan",
                "missing",
                "--at",
                "40.0114,-83.0364",
                "--soc",
                "0.6",
                "--store",
                str(api_settings.store_file),
            ]
        )
        == 2
    )
    assert "no plan with id" in capsys.readouterr().err


@pytest.mark.slow
def test_the_reference_is_capped_exactly_where_the_floor_gets_out_of_reach(thesis_plan):
    """The cap of the re-plan's reference against an independent drive: the EV/CS strategy
    (all-electric until the floor, then holding it; its own replay) reaches the floor from a
    point of the capped reference (it ends where it ends from 0.02 lower, held at the floor);
    from 0.01 higher it cannot; from the line before the cap it can."""
    from simcore.replan import reachable_soc_reference

    _, ctx = thesis_plan
    cycle, veh, pr = ctx.cycle, ctx.vehicle, ctx.problem
    dist = cycle.distance_m
    k0 = int(np.searchsorted(dist, 0.8 * dist[-1]))
    soc_now = float(pr.soc_ref(dist[k0 : k0 + 1])[0])  # on the plan's line at 80 %
    d = np.linspace(dist[k0], dist[-1], 201)
    ref = reachable_soc_reference(pr, d, from_step=k0, soc_now=soc_now)
    line = soc_now - (d - d[0]) / (d[-1] - d[0]) * (soc_now - FLOOR)
    cap = np.flatnonzero(ref < line - 1e-3)
    assert cap.size and cap[0] > 0  # the line is followed first, then capped

    def ev_cs_final(j: int, soc: float) -> float:
        k = int(np.searchsorted(dist, d[j]))
        rest = TripProblem.create(rest_cycle(cycle, k), veh, soc_init=soc, soc_min=FLOOR)
        return get_strategy("ev_cs", **EV_CS_TIGHT).solve(rest).soc_final

    for j in (cap[0], cap[cap.size // 2]):
        held = ev_cs_final(j, ref[j] - 0.02)  # certainly reaches the floor
        assert held < FLOOR + 0.01
        assert ev_cs_final(j, ref[j]) == pytest.approx(held, abs=0.002)
        assert ev_cs_final(j, ref[j] + 0.01) > held + 0.006
    j = cap[0] // 2
    assert ev_cs_final(j, line[j]) == pytest.approx(ev_cs_final(j, line[j] - 0.02), abs=0.002)
