"""``POST /v1/evaluations`` and ``GET /v1/evaluations/{id}`` (issue #24 item 3): a small
evaluation runs as a job on the server's workers, its JSON has the issue's shape (item 4) and
the numbers of the same evaluation computed directly with :mod:`simcore.evaluation`; bad input
is a 422 naming the field, an unknown id a 404, the per-key limit a 429."""

from __future__ import annotations

import time

import pytest

from tests.app.conftest import BROADWAY, KINNEAR

BODY = {
    "origin": KINNEAR,
    "destination": BROADWAY,
    "region": "columbus",
    "soc_init": 0.3,
    "realizations": 2,
    "seed": 3,
}


@pytest.fixture(scope="module")
def api_settings(tmp_path_factory):
    from app.settings import Settings

    # one evaluation at a time (the limit is tested); no warm-up: the first job loads the kernels
    return Settings(
        store_path=tmp_path_factory.mktemp("store") / "plans.sqlite",
        workers=1,
        max_evaluations_per_key=1,
    )


def wait_done(client, url: str, timeout_s: float = 600.0) -> dict:
    deadline = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < deadline:
        r = client.get(url)
        assert r.status_code == 200, r.text
        job = r.json()
        seen.append((job["stage"], job["progress"]))
        if job["status"] in ("succeeded", "failed"):
            job["_seen"] = seen
            return job
        time.sleep(0.5)
    raise AssertionError(f"evaluation not done in {timeout_s} s: {seen[-3:]}")


def direct(body: dict) -> dict:
    """The same evaluation computed here, on simcore.evaluation's functions directly."""
    from app.services.planner import PlanOptions
    from app.services.trip import plan_trip, problem_kwargs, road_arguments, trip_points
    from app.services.user_vehicles import lookup_vehicle
    from gis.regions import load_region
    from simcore.evaluation import evaluate_cycle, evaluate_realization, make_plan, summarize

    opts = PlanOptions(region="columbus", soc_init=body["soc_init"], strategies=["ev_cs"])
    veh = lookup_vehicle(opts.vehicle)
    origin = (body["origin"]["lat_deg"], body["origin"]["lon_deg"])
    dest = (body["destination"]["lat_deg"], body["destination"]["lon_deg"])
    trip = plan_trip(load_region("columbus"), veh, trip_points(origin, dest, opts), opts)
    plan = make_plan(trip.cycle, veh, problem_kwargs(opts))
    road = road_arguments(trip.profile)
    runs = [
        evaluate_realization(plan, road, body["seed"], i, "typical")
        for i in range(body["realizations"])
    ]
    return summarize(runs, evaluate_cycle(plan, trip.cycle))


def run_cli(body: dict) -> dict:
    import contextlib
    import io
    import json

    from app.cli import main

    o, d = body["origin"], body["destination"]
    argv = ["evaluate", "--from", f"{o['lat_deg']},{o['lon_deg']}"]
    argv += ["--to", f"{d['lat_deg']},{d['lon_deg']}", "--soc-init", str(body["soc_init"])]
    argv += ["--realizations", str(body["realizations"]), "--seed", str(body["seed"])]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main([*argv, "--workers", "0", "--json"]) == 0
    return json.loads(out.getvalue())


def test_a_small_evaluation_completes_with_the_issues_shape_and_the_direct_numbers(client):
    r = client.post("/v1/evaluations", json=BODY)
    assert r.status_code == 202, r.text
    job = r.json()
    assert r.headers["Location"] == f"/v1/evaluations/{job['id']}"
    assert job["kind"] == "evaluation" and job["status"] in ("queued", "running")
    assert job["realizations"] == 2 and job["seed"] == 3 and job["result"] is None

    # the per-key limit (1 in this module): a second one while the first runs is a 429
    second = client.post("/v1/evaluations", json=BODY)
    assert second.status_code == 429, second.text
    assert second.json()["type"].endswith("evaluation-limit")
    assert "PHEV_MAX_EVALUATIONS_PER_KEY" in second.json()["detail"]
    assert second.headers["Retry-After"]

    # not deleted while it runs (its coordinator would write it back)
    busy = client.delete(r.headers["Location"])
    assert busy.status_code == 409, busy.text
    assert busy.json()["type"].endswith("job-unfinished")
    done = wait_done(client, r.headers["Location"])
    assert done["status"] == "succeeded", done["error"]
    assert done["progress"] == 1.0 and done["stage"] == "done"
    progress = [p for _, p in done["_seen"]]
    assert progress == sorted(progress)  # never goes back

    res = done["result"]
    # the issue's item 4 shape
    assert res["realizations"] == 2 and res["seed"] == 3
    assert len(res["speed_rmse_mps"]) == 2
    assert len(res["hindsight_dp"]["co2_g_per_mi"]) == 2
    assert len(res["strategies"]) == 7
    for name, s in res["strategies"].items():
        assert len(s["co2_g_per_mi"]) == 2 and len(s["soc_end"]) == 2, name

    # the same numbers computed directly (another process, the same seed)
    ref = direct(BODY)
    assert res["speed_rmse_mps"] == ref["speed_rmse_mps"]
    assert res["hindsight_dp"]["co2_g_per_mi"] == ref["hindsight_dp"]["co2_g_per_mi"]
    assert set(res["strategies"]) == set(ref["strategies"])
    for name, s in ref["strategies"].items():
        assert res["strategies"][name]["co2_g_per_mi"] == s["co2_g_per_mi"], name
        assert res["strategies"][name]["soc_end"] == s["soc_end"], name

    # and what `phev-planner evaluate --json` prints for the same trip and seed
    cli = run_cli(BODY)
    for name, s in cli["strategies"].items():
        assert res["strategies"][name]["co2_g_per_mi"] == s["co2_g_per_mi"], name
    assert res["hindsight_dp"]["co2_g_per_mi"] == cli["hindsight_dp"]["co2_g_per_mi"]

    # the report page: the distribution plot and the table
    page = client.get(f"/evaluations/{job['id']}")
    assert page.status_code == 200
    assert page.text.count("<svg") == 2 and "hindsight DP" in page.text
    for name in res["strategies"]:
        assert f'<th scope="row">{name}</th>' in page.text

    # deleted once finished: then unknown
    assert client.delete(r.headers["Location"]).status_code == 204
    assert client.get(r.headers["Location"]).status_code == 404
    assert client.delete(r.headers["Location"]).status_code == 404


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"realizations": 0}, "realizations"),
        ({"realizations": 201}, "realizations"),
        ({"realizations": "3"}, "realizations"),
        ({"seed": -1}, "seed"),
        ({"variability_scale": 4.0}, "variability_scale"),
        ({"strategies": ["dp"]}, "strategies"),
        ({"origin": None}, "origin"),
    ],
)
def test_bad_input_is_a_422_naming_the_field(client, change, field):
    body = {k: v for k, v in (BODY | change).items() if v is not None}
    r = client.post("/v1/evaluations", json=body)
    assert r.status_code == 422, r.text
    p = r.json()
    assert p["type"].endswith("validation-error")
    assert field in p["detail"], p["detail"]


def test_a_point_outside_the_region_is_a_422_before_any_job(client):
    body = BODY | {"destination": {"lat_deg": 41.5, "lon_deg": -81.7}}  # Cleveland
    r = client.post("/v1/evaluations", json=body)
    assert 400 <= r.status_code < 500 and r.status_code != 429, r.text
    assert "Location" not in r.headers


def test_unknown_ids_are_404(client):
    r = client.get("/v1/evaluations/nonexistent0000")
    assert r.status_code == 404
    assert r.json()["type"].endswith("unknown-evaluation")
    assert client.get("/evaluations/nonexistent0000").status_code == 404
    # a plan job's id is not an evaluation
    plan = client.post(
        "/v1/plans",
        json={"origin": KINNEAR, "destination": BROADWAY, "strategies": ["ev_cs"]},
        headers={"Prefer": "respond-async"},
    )
    assert plan.status_code == 202, plan.text
    assert client.get(f"/v1/evaluations/{plan.json()['id']}").status_code == 404


def test_the_operation_is_documented_with_an_example(client):
    spec = client.get("/openapi.json").json()
    op = spec["paths"]["/v1/evaluations"]["post"]
    assert {"202", "422", "429"} <= set(op["responses"])
    ref = op["requestBody"]["content"]["application/json"]["schema"]["$ref"].rsplit("/", 1)[-1]
    schema = spec["components"]["schemas"][ref]
    assert schema["properties"]["realizations"]["maximum"] == 200
    assert schema["examples"][0]["realizations"] >= 1
    # the trip fields of a plan, but not the ones an evaluation refuses
    assert {"origin", "destination", "via", "round_trips", "soc_init"} <= set(schema["properties"])
    assert not {"strategies", "eco_velocity"} & set(schema["properties"])
    assert "/v1/evaluations/{evaluation_id}" in spec["paths"]


def test_a_queued_evaluation_is_claimed_by_the_heartbeat(client):
    """A job a stopped server returned to the queue (here: one written queued, no owner) is
    taken by the next heartbeat and completes with the numbers of a direct run."""
    from app.store import new_id
    from app.store.evaluations import create_evaluation_job

    body = BODY | {"realizations": 1, "seed": 11}
    request = {**body, "region": "columbus"}
    job_id = new_id()
    store = client.app.state.services.store
    create_evaluation_job(store, job_id, request, owner=None, lease_s=30.0, api_key_id=None)
    assert client.get(f"/v1/evaluations/{job_id}").json()["status"] == "queued"
    done = wait_done(client, f"/v1/evaluations/{job_id}")
    assert done["status"] == "succeeded", done["error"]
    ref = direct(body)
    for name, s in ref["strategies"].items():
        assert done["result"]["strategies"][name]["co2_g_per_mi"] == s["co2_g_per_mi"], name


def test_an_evaluation_through_a_real_server(tmp_path):
    """The same job through `phev-planner serve` (uvicorn, worker processes): 202, poll, the
    direct numbers; the report page holds the plot."""
    import httpx

    from tests.app.conftest import LiveServer

    body = BODY | {"realizations": 1, "seed": 7}
    server = LiveServer(tmp_path / "plans.sqlite", PHEV_WARMUP="false").start(timeout_s=180)
    try:
        with httpx.Client(base_url=server.url, timeout=60) as c:
            r = c.post("/v1/evaluations", json=body)
            assert r.status_code == 202, r.text
            done = wait_done(c, r.headers["Location"])
            assert done["status"] == "succeeded", done["error"]
            assert done["links"] == {
                "self": r.headers["Location"],
                "report": f"/evaluations/{done['id']}",
            }
            page = c.get(done["links"]["report"])
            assert page.status_code == 200 and page.text.count("<svg") == 2
    finally:
        server.stop()
    ref = direct(body)
    for name, s in ref["strategies"].items():
        assert done["result"]["strategies"][name]["co2_g_per_mi"] == s["co2_g_per_mi"], name
    assert done["result"]["hindsight_dp"]["co2_g_per_mi"] == ref["hindsight_dp"]["co2_g_per_mi"]


def test_the_store_counts_and_reads_evaluations_per_key(tmp_path):
    """With API keys a key counts and reads only its own evaluations (the 429 and 507 limits
    are per key); a plan job is never an evaluation."""
    from app.store import Store
    from app.store.evaluations import (
        count_evaluations,
        count_unfinished_evaluations,
        create_evaluation_job,
        finish_evaluation_job,
        get_evaluation_job,
    )

    store = Store(tmp_path / "s.sqlite")
    for jid, key in (("a1", "alice"), ("a2", "alice"), ("b1", "bob")):
        create_evaluation_job(store, jid, {"seed": 1}, owner="me", lease_s=30, api_key_id=key)
    store.create_job("p1", "plan", {"x": 1}, owner="me", api_key_id="alice")
    assert finish_evaluation_job(store, "a1", {"seed": 1}, {"realizations": 1}, attempt=1)
    assert not finish_evaluation_job(store, "p1", {}, {}, attempt=1)  # not an evaluation
    assert count_unfinished_evaluations(store, "alice") == 1
    assert count_evaluations(store, "alice") == 2 and count_evaluations(store, None) == 3
    assert get_evaluation_job(store, "a1", "bob") is None
    assert get_evaluation_job(store, "p1", "alice") is None
    a1 = get_evaluation_job(store, "a1", "alice")
    assert a1 is not None and a1["status"] == "succeeded"
    assert a1["request"] == {"seed": 1} and a1["result"] == {"realizations": 1}
