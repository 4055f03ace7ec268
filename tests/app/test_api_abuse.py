"""The API tried as an attacker would (issue #10): every case here failed before the fix.

Request fields that reach a loader are catalogue ids (a path never touches the filesystem);
admission holds under 120 truly concurrent clients; bugs read as logged 500s, users' errors as
4xx with their own problem type; chunked bodies over the limit are 413; SOC bounds outside the
battery's window are refused before queuing; the schema is strict (patterns, enums, JSON
types); a 405 lists every method; long GET URLs answer problem+json; security headers, CORS
off by default and only documented body types; slow clients are cut off on deadlines; hints
name the surface in use; optional API keys with per-key rate limits and per-key plans.

The live-server cases (real ``phev-planner serve``, real sockets: the burst, chunked bodies,
long URLs, slow bytes, half-open connections) are in tests/app/test_api_abuse_server.py, so
that the parallel run gives them their own worker.
"""

from __future__ import annotations

import json
import logging
import sys

import pytest

from tests.app.conftest import BROADWAY, KINNEAR, SHORT_PLAN

PROBLEM = "application/problem+json"
URN = "urn:phev-planner:problem:"


def assert_problem(r, status: int, slug: str, *words: str) -> dict:
    assert r.status_code == status, r.text[:2000]
    assert r.headers["content-type"].startswith(PROBLEM)
    p = r.json()
    assert p["type"] == URN + slug, p
    for w in words:
        assert w in p["detail"], (w, p["detail"])
    return p


# ---- 1. request fields are ids, never paths ---------------------------------------------------
class FileOpens:
    """Record every file the process opens (``sys.addaudithook``: an audit event on each open)."""

    def __init__(self) -> None:
        self.paths: list[str] = []
        self.active = False
        sys.addaudithook(self._hook)  # hooks cannot be removed; ``active`` turns it off

    def _hook(self, event: str, args) -> None:
        if self.active and event == "open" and args and isinstance(args[0], (str, bytes)):
            self.paths.append(str(args[0]))


@pytest.fixture(scope="module")
def file_opens() -> FileOpens:
    return FileOpens()


@pytest.mark.parametrize(
    "vehicle",
    [
        "/etc/shadow",
        "/etc/passwd",
        "../simcore/data/vehicles/template",
        "C:\\x.toml",
        "challenge_x_phev.toml",
        "Challenge_X_PHEV",
        "",
    ],
)
def test_vehicle_paths_fail_validation_and_touch_no_file(client, file_opens, tmp_path, vehicle):
    file_opens.paths.clear()
    file_opens.active = True
    try:
        r = client.post("/v1/plans", json=SHORT_PLAN | {"vehicle": vehicle})
    finally:
        file_opens.active = False
    p = assert_problem(r, 422, "validation-error")
    assert any(e["field"] == "vehicle" for e in p["errors"]), p
    assert "/etc" not in " ".join(file_opens.paths)
    assert not [f for f in file_opens.paths if f.endswith(".toml")], file_opens.paths


def test_an_existing_and_a_missing_file_answer_alike(client, tmp_path):
    """No oracle: the answer does not depend on whether a file exists."""
    real = tmp_path / "car.toml"
    real.write_text("[body]\nmass_kg = 1700\n")
    a = client.post("/v1/plans", json=SHORT_PLAN | {"vehicle": str(real)}).json()
    b = client.post("/v1/plans", json=SHORT_PLAN | {"vehicle": str(tmp_path / "nope.toml")}).json()
    for p in (a, b):
        p["detail"] = p["detail"].replace(str(real), "X").replace(str(tmp_path / "nope.toml"), "X")
        p["errors"][0]["message"] = p["errors"][0]["message"].split("(got")[0]
    assert a == b and a["type"] == URN + "validation-error"


def test_unknown_ids_say_where_to_list_the_valid_ones(client):
    p = assert_problem(
        client.post("/v1/plans", json=SHORT_PLAN | {"vehicle": "etc"}),
        422,
        "unknown-vehicle",
        "'etc'",
        "challenge_x_phev",
        "GET /v1/vehicles",
    )
    assert "path" not in p["detail"]  # the HTTP surface never takes one
    assert_problem(
        client.post("/v1/plans", json=SHORT_PLAN | {"region": "atlantis"}),
        422,
        "unknown-region",
        "atlantis",
        "columbus",
        "GET /v1/regions",
    )
    assert_problem(
        client.post("/v1/simulations", json={"cycle": "nope"}),
        422,
        "unknown-cycle",
        "udds",
        "GET /v1/cycles",
    )
    assert_problem(
        client.post("/v1/simulations", json={"cycle": "udds", "vehicle": "etc"}),
        422,
        "unknown-vehicle",
        "GET /v1/vehicles",
    )


@pytest.mark.parametrize(
    "request_",
    [
        ("post", "/v1/plans", {"json": SHORT_PLAN | {"region": "../columbus"}}, "region"),
        ("post", "/v1/simulations", {"json": {"cycle": "../../etc/passwd"}}, "cycle"),
        ("post", "/v1/simulations", {"json": {"cycle": "trace:/etc/passwd"}}, "cycle"),
        (
            "post",
            "/v1/elevation",
            {"json": {"region": "/tmp", "points": [KINNEAR, BROADWAY]}},
            "region",
        ),
        (
            "get",
            "/v1/routes?from=39.9981,-83.04&to=40.0309,-83.0291&region=..%2Fcolumbus",
            {},
            "region",
        ),
        ("get", "/v1/elevation?points=45.5155,-122.6793&region=/etc", {}, "region"),
        (
            "post",
            "/v1/simulations?vehicle=/etc/passwd",
            {"content": "time_s,speed_mps\n0,0\n1,1\n", "headers": {"content-type": "text/csv"}},
            "vehicle",
        ),
    ],
)
def test_every_loader_field_is_an_id(client, request_):
    method, url, kw, field = request_
    p = assert_problem(getattr(client, method)(url, **kw), 422, "validation-error")
    assert any(e["field"] == field for e in p["errors"]), p


# ---- 2. admission holds under a burst -----------------------------------------------------------
# ---- 7. bugs are logged 500s; users' errors keep their own types -----------------------------------
@pytest.mark.parametrize(
    "bug",
    [
        KeyError("edge_speed"),
        IndexError("list index out of range"),
        ValueError("operands could not be broadcast together"),
    ],
)
def test_a_bug_is_a_logged_500_with_an_error_id(client, monkeypatch, caplog, bug):
    import app.routes.routes as routes

    def broken(*args, **kwargs):
        raise bug

    monkeypatch.setattr(routes, "_route", broken)
    with caplog.at_level(logging.ERROR, logger="phev_planner.api"):
        r = client.get("/v1/routes", params={"from": "39.9981,-83.04", "to": "40.0309,-83.0291"})
    p = assert_problem(r, 500, "internal-error", "bug")
    error_id = p["error_id"]
    assert error_id in p["detail"]
    logged = [rec for rec in caplog.records if error_id in rec.getMessage()]
    assert logged and logged[0].exc_info is not None and logged[0].exc_info[1] is bug


@pytest.mark.parametrize("dest", [KINNEAR, {"lat_deg": 39.99812, "lon_deg": -83.0400}])
def test_origin_equal_to_destination_has_its_own_problem(client, dest):
    p = assert_problem(
        client.post("/v1/plans", json=SHORT_PLAN | {"destination": dest}),
        422,
        "same-origin-destination",
        "same place",
        "choose a destination",
    )
    assert "distance_m" not in p["detail"] and "points" not in p["detail"]
    assert_problem(
        client.get("/v1/routes", params={"from": "39.9981,-83.04", "to": "39.9981,-83.04"}),
        422,
        "same-origin-destination",
    )


def test_a_user_error_class_is_a_4xx_but_a_plain_valueerror_is_not():
    from app.errors import is_user_error
    from gis.errors import BadCostError, NoRouteError, RegionDataError
    from simcore.errors import CycleError, UnknownVehicleError

    for exc in (NoRouteError("x"), CycleError("x"), UnknownVehicleError("x")):
        assert is_user_error(exc, "http") and is_user_error(exc, "cli")
    for exc in (
        ValueError("x"),
        KeyError("x"),
        IndexError("x"),
        LookupError("x"),
        BadCostError("x"),
        FileNotFoundError("x"),
    ):
        assert not is_user_error(exc, "http")
    # the operator's files: the CLI user named them; behind the API they are the server's
    assert is_user_error(RegionDataError("x"), "cli") and not is_user_error(
        RegionDataError("x"), "http"
    )


# ---- 9. SOC bounds inside the battery's window, checked before queuing --------------------------------
@pytest.mark.parametrize(
    "soc",
    [
        {"soc_init": 0.1, "soc_min": 0.05},
        {"soc_init": 1.0},
        {"soc_min": 0.1},
        {"soc_init": 0.96, "soc_min": 0.3},
    ],
)
def test_soc_outside_the_vehicle_window_is_refused_at_once(client, soc):
    before = client.app.state.services.store.job_counts()
    # the rules are simcore.problem.soc_window's; the schema applies them to catalogue vehicles
    assert_problem(
        client.post("/v1/plans", json=SHORT_PLAN | soc),
        422,
        "validation-error",
        "window",
        "0.25",
        "0.95",
    )
    assert client.app.state.services.store.job_counts() == before  # nothing was queued
    assert_problem(
        client.post("/v1/simulations", json={"cycle": "udds"} | soc),
        422,
        "validation-error",
        "window",
    )


def test_the_window_check_before_queuing_holds_without_the_schema():
    """The preflight applies the same rules to a vehicle from the catalogue (stored vehicles
    skip the schema's check), so no bad window reaches a worker."""
    from app.services.catalogue import get_vehicle
    from app.services.preflight import check_soc_window
    from simcore.errors import InvalidOptionError

    v = get_vehicle("challenge_x_phev")
    with pytest.raises(InvalidOptionError, match="window"):
        check_soc_window(v, 0.1, 0.05)
    with pytest.raises(InvalidOptionError, match="window"):
        check_soc_window(v, 1.0, None)
    check_soc_window(v, 0.6, 0.3)


def test_soc_inside_the_window_is_planned(client):
    r = client.post(
        "/v1/plans", json=SHORT_PLAN | {"soc_init": 0.6, "soc_min": 0.3, "strategies": ["ev_cs"]}
    )
    assert r.status_code == 201, r.text[:500]
    res = r.json()["strategies"]["ev_cs"]
    assert res["soc_initial"] == pytest.approx(0.6) and res["soc_final"] >= 0.3 - 1e-3


# ---- 10. the schema says what is valid ---------------------------------------------------------------
@pytest.mark.parametrize(
    "change, field",
    [
        ({"origin": {"lat_deg": "39.9981", "lon_deg": -83.04}}, "origin.lat_deg"),
        ({"origin": {"lat_deg": True, "lon_deg": -83.04}}, "origin.lat_deg"),
        ({"use_grade": 0}, "use_grade"),
        ({"use_grade": "true"}, "use_grade"),
        ({"round_trips": 2.0}, "round_trips"),
        ({"round_trips": "2"}, "round_trips"),
        ({"soc_points": True}, "soc_points"),
        ({"strategies": ["dp", "dp"]}, "strategies"),
    ],
)
def test_json_types_are_strict(client, change, field):
    p = assert_problem(client.post("/v1/plans", json=SHORT_PLAN | change), 422, "validation-error")
    assert any(e["field"] == field for e in p["errors"]), p


def test_strict_types_on_elevation_and_simulations(client):
    body = {
        "region": "portland",
        "points": [
            {"lat_deg": 45.5155, "lon_deg": -122.6793},
            {"lat_deg": 45.5122, "lon_deg": -122.6587},
        ],
    }
    p = assert_problem(
        client.post("/v1/elevation", json=body | {"allow_gaps": 0}), 422, "validation-error"
    )
    assert p["errors"][0]["field"] == "allow_gaps"
    assert client.post("/v1/elevation", json=body | {"allow_gaps": True}).status_code == 200
    p = assert_problem(
        client.post("/v1/simulations", json={"cycle": "udds", "repeat": "2"}),
        422,
        "validation-error",
    )
    assert p["errors"][0]["field"] == "repeat"


def test_openapi_names_patterns_and_enums(client):
    from simcore.strategies import list_strategies

    spec = client.get("/openapi.json").json()
    comps = spec["components"]["schemas"]
    plan = comps["PlanRequest"]["properties"]
    from app.services.catalogue import CYCLE_PATTERN, ID_PATTERN

    assert plan["vehicle"]["pattern"] == ID_PATTERN and plan["region"]["pattern"] == ID_PATTERN
    assert sorted(comps["StrategyName"]["enum"]) == sorted(list_strategies())
    assert plan["strategies"]["items"] == {"$ref": "#/components/schemas/StrategyName"}
    sim = comps["SimulationRequest"]["properties"]
    assert sim["cycle"]["anyOf"][0]["pattern"] == CYCLE_PATTERN
    assert comps["ElevationPolyline"]["properties"]["region"]["pattern"] == ID_PATTERN
    params = {p["name"]: p for p in spec["paths"]["/v1/routes"]["get"]["parameters"]}
    assert params["region"]["schema"]["pattern"] == ID_PATTERN


def test_405_allow_lists_every_method_of_the_path(client):
    r = client.put("/v1/elevation", json={})
    p = assert_problem(r, 405, "method-not-allowed", "GET", "POST")
    assert {m.strip() for m in r.headers["allow"].split(",")} == {"GET", "POST"}
    assert p["detail"]
    r = client.delete("/v1/cycles")
    assert_problem(r, 405, "method-not-allowed")
    assert r.headers["allow"] == "GET"


def test_get_elevation_within_its_limit_fits_a_url(client):
    pts = [f"45.{5100 + i:04d}123456,-122.{6700 + i:04d}12345" for i in range(150)]
    assert all(len(p) <= 32 for p in pts)
    url = (
        "/v1/elevation?"
        + "&".join(f"points={p}" for p in pts).replace(",", "%2C")
        + "&region=portland"
    )
    assert len(url) < 8192  # the request line common proxies accept
    r = client.get(url)
    assert r.status_code == 200, r.text[:500]
    assert len(r.json()["points"]) == 150
    more = "/v1/elevation?" + "&".join(f"points={p}" for p in pts + pts[:1]) + "&region=portland"
    assert_problem(client.get(more), 422, "too-many-points", "POST /v1/elevation")


# ---- 11. headers, CORS, content types --------------------------------------------------------------------
def test_security_headers_on_json_html_and_errors(client):
    for r in (client.get("/v1/regions"), client.get("/v1/plans/nope"), client.get("/docs")):
        assert r.headers["x-content-type-options"] == "nosniff"
        assert r.headers["x-frame-options"] == "DENY"
        assert r.headers["referrer-policy"] == "no-referrer"
        assert "frame-ancestors 'none'" in r.headers["content-security-policy"]
    assert (
        client.get("/v1/regions").headers["content-security-policy"]
        == "default-src 'none'; frame-ancestors 'none'"
    )


def test_report_page_csp_allows_only_its_own_resources(client):
    r = client.post("/v1/plans", json=SHORT_PLAN | {"strategies": ["ev_cs"]})
    page = client.get(f"/v1/plans/{r.json()['id']}/report")
    assert page.status_code == 200
    csp = dict(d.strip().split(" ", 1) for d in page.headers["content-security-policy"].split(";"))
    assert csp["script-src"] == "'self'" and csp["default-src"] == "'none'"
    assert csp["img-src"] == "'self' data:" and csp["frame-ancestors"] == "'none'"
    assert "<script" not in page.text  # nothing inline that the policy would have to allow


def test_cors_is_off_by_default(client):
    r = client.options(
        "/v1/plans",
        headers={"Origin": "https://evil.example", "Access-Control-Request-Method": "POST"},
    )
    assert "access-control-allow-origin" not in r.headers
    r = client.get("/v1/regions", headers={"Origin": "https://evil.example"})
    assert "access-control-allow-origin" not in r.headers


@pytest.mark.parametrize(
    "path, ctype",
    [
        ("/v1/plans", "text/plain"),
        ("/v1/plans", "application/x-www-form-urlencoded"),
        ("/v1/plans", "multipart/form-data; boundary=x"),
        ("/v1/plans", None),
        ("/v1/simulations", "text/plain"),
        ("/v1/elevation", "text/plain"),
    ],
)
def test_a_cross_origin_simple_post_is_not_parsed(client, path, ctype):
    body = json.dumps(SHORT_PLAN if path == "/v1/plans" else {"cycle": "udds"})
    headers = {"content-type": ctype} if ctype else {}
    r = client.post(path, content=body, headers=headers)
    assert_problem(r, 415, "unsupported-media-type")


# ---- 6. slow clients ---------------------------------------------------------------------------------------
# ---- 13. hints name the surface in use ---------------------------------------------------------------------
def test_hints_name_the_http_field_not_the_python_keyword(client):
    # a polyline leaving Portland's DEM
    body = {
        "region": "portland",
        "points": [
            {"lat_deg": 45.5155, "lon_deg": -122.6793},
            {"lat_deg": 45.5155, "lon_deg": -121.0},
        ],
    }
    p = assert_problem(client.post("/v1/elevation", json=body), 422, "no-elevation")
    assert '"allow_gaps": true' in p["detail"] and "on_missing" not in p["detail"]
    p = assert_problem(
        client.get("/v1/elevation", params={"points": "39.9981,-83.04", "region": "columbus"}),
        422,
        "no-elevation",
        "GET /v1/regions",
    )
    assert "region_from_paths" not in p["detail"]


def test_each_surface_words_the_same_remedy_its_own_way(capsys):
    import numpy as np

    from app.cli import main
    from app.errors import user_message
    from gis.errors import DemCoverageError
    from gis.profile import elevation_along
    from gis.regions import load_region

    with pytest.raises(DemCoverageError) as e:  # a polyline running off Portland's DEM
        elevation_along(
            load_region("portland"), np.array([-122.6793, -121.0]), np.array([45.5155, 45.5155])
        )
    assert "on_missing='flag'" in str(e.value)  # the library's keyword
    assert "--allow-gaps" in user_message(e.value, "cli") and "on_missing" not in user_message(
        e.value, "cli"
    )
    assert '"allow_gaps": true' in user_message(e.value, "http")
    # the CLI end to end: a region without a DEM
    assert main(["elevation", "--region", "columbus", "--points", "39.9981,-83.04"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "region 'columbus' has no DEM" in err
    assert "region_from_paths" not in err and "portland" in err


# ---- 14. API keys, per-key rate limit, plans per key -----------------------------------------------------------
@pytest.fixture(scope="module")
def keyed(tmp_path_factory):
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.security import key_hash
    from app.settings import Settings

    settings = Settings(
        store_path=tmp_path_factory.mktemp("keys") / "plans.sqlite",
        workers=1,
        executor="thread",
        warmup=False,
        api_keys=[f"alice:{key_hash('alice-key')}", f"bob:{key_hash('bob-key')}"],
        rate_limit_burst=5,
        rate_limit_per_min=6,
    )
    with TestClient(create_app(settings), raise_server_exceptions=False) as c:
        yield c


def test_keys_are_required_and_checked(keyed):
    assert_problem(keyed.get("/v1/regions"), 401, "unauthorized", "Authorization: Bearer")
    r = keyed.get("/v1/regions", headers={"Authorization": "Bearer wrong"})
    assert_problem(r, 401, "unauthorized", "not valid")
    assert r.headers["www-authenticate"].startswith("Bearer")
    assert (
        keyed.get("/v1/regions", headers={"Authorization": "Bearer alice-key"}).status_code == 200
    )
    assert keyed.get("/v1/regions", headers={"X-API-Key": "bob-key"}).status_code == 200
    assert keyed.get("/healthz").status_code == 200  # probes stay open


def test_plans_are_visible_only_to_the_key_that_made_them(keyed):
    r = keyed.post(
        "/v1/plans", json=SHORT_PLAN | {"strategies": ["ev_cs"]}, headers={"X-API-Key": "bob-key"}
    )
    assert r.status_code == 201, r.text[:500]
    pid = r.json()["id"]
    assert keyed.get(f"/v1/plans/{pid}", headers={"X-API-Key": "bob-key"}).status_code == 200
    for path, slug in (
        (f"/v1/plans/{pid}", "unknown-plan"),
        (f"/v1/jobs/{pid}", "unknown-job"),
        (f"/v1/plans/{pid}/report", "unknown-plan"),
        (f"/v1/plans/{pid}/route.geojson", "unknown-plan"),
    ):
        assert_problem(
            keyed.get(path, headers={"Authorization": "Bearer alice-key"}), 404, slug, pid
        )


def test_rate_limit_per_key_answers_429_with_retry_after(keyed):
    from app.security import KeyRing

    ring = KeyRing(["k:" + "0" * 64], per_min=60, burst=3)
    for _ in range(3):
        ring.admit("k", now=100.0)
    from app.problems import ApiProblem

    with pytest.raises(ApiProblem) as e:
        ring.admit("k", now=100.0)
    assert e.value.status == 429 and e.value.headers["Retry-After"] == "1"
    ring.admit("k", now=101.0)  # one token back after 1 s at 60/min
    # over HTTP (burst 5, 6/min): alice runs out; bob (3 requests so far) is not affected
    codes = [
        keyed.get("/v1/cycles", headers={"X-API-Key": "alice-key"}).status_code for _ in range(8)
    ]
    assert codes[-1] == 429 and set(codes) <= {200, 429}
    r = keyed.get("/v1/cycles", headers={"X-API-Key": "alice-key"})
    assert_problem(r, 429, "rate-limited", "alice")
    assert 1 <= int(r.headers["retry-after"]) <= 10
    assert keyed.get("/v1/cycles", headers={"X-API-Key": "bob-key"}).status_code == 200


def test_a_trip_of_a_few_metres_is_planned(client):
    """It raised a plain ValueError inside the velocity model (zero stops, zero turn angles read
    as a mismatch), which the API used to answer as a 422 ``invalid-request``: a bug read as the
    user's error. Fixed, it plans."""
    dest = {"lat_deg": 39.9981, "lon_deg": -83.03995}  # ~4 m east along Kinnear Rd
    r = client.post("/v1/plans", json=SHORT_PLAN | {"destination": dest, "strategies": ["ev_cs"]})
    assert r.status_code == 201, r.text[:500]
    assert 1 < r.json()["route"]["length_m"] < 20


def test_new_api_key_prints_a_key_whose_hash_is_the_entry(capsys):
    import hashlib

    from app.cli import main
    from app.settings import Settings

    assert main(["serve", "--new-api-key", "carol"]) == 0
    out = capsys.readouterr().out.splitlines()
    key = out[0].rsplit(" ", 1)[1]
    entry = out[1].rsplit(" ", 1)[1]
    assert entry == "carol:" + hashlib.sha256(key.encode()).hexdigest() and len(key) >= 40
    assert Settings(api_keys=[entry]).api_keys == [entry]  # the settings take it as it is
    with pytest.raises(ValueError, match="SHA256HEX"):
        Settings(api_keys=[f"carol:{key}"])  # a key itself is refused: only its hash is stored
