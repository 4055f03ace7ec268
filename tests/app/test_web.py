"""The web side of the API (TestClient): per-step trace CSV, the plan listing, HTTP caching,
ISO 8601 timestamps, links, content negotiation, the region road maps, the plan page and the
report's content (units, no-DEM message, identical SOC lines)."""

from __future__ import annotations

import csv
import datetime as dt
import gzip
import io
import math
import re

import numpy as np
import pytest

from tests.app.conftest import SHORT_PLAN

PROBLEM = "application/problem+json"
# Portland: downtown (SW 5th Ave) up to the West Hills, with the USGS NED DEM
PORTLAND = {
    "origin": {"lat_deg": 45.5155, "lon_deg": -122.6793},
    "destination": {"lat_deg": 45.4990, "lon_deg": -122.7080},
    "region": "portland",
}


@pytest.fixture(scope="module")
def plan(client) -> dict:
    r = client.post("/v1/plans", json=SHORT_PLAN)
    assert r.status_code == 201, r.text
    return r.json()


def _rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


# ---- trace.csv -------------------------------------------------------------------------------
def test_trace_csv_columns_and_totals(client, plan):
    """The per-step series integrate to the totals simcore reports for the same run."""
    for name in ("ev_cs", "aecms"):
        r = client.get(plan["links"]["traces"][name])
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
        assert "attachment" in r.headers["content-disposition"]
        rows = _rows(r.text)
        assert list(rows[0]) == [
            "time_s",
            "distance_m",
            "speed_mps",
            "grade",
            "soc",
            "engine_power_w",
            "motor_power_w",
            "battery_power_w",
            "brake_power_w",
            "fuel_rate_g_s",
            "wheel_power_w",
            "aero_power_w",
            "rolling_power_w",
            "grade_power_w",
            "inertia_power_w",
            "engine_drag_w",
            "driveline_loss_w",
            "motor_loss_w",
            "starter_alternator_loss_w",
            "battery_loss_w",
            "engine_loss_w",
            "accessories_w",
            "shortfall_w",
        ]
        col = {k: np.array([float(row[k]) for row in rows]) for k in rows[0]}
        s = plan["strategies"][name]
        dt_s = np.diff(np.append(col["time_s"], s["duration_s"]))
        assert np.allclose(dt_s, 1.0)  # the 1 Hz cycle, one row per step
        assert len(rows) == round(s["duration_s"])
        # fuel: the sum of rate x step is the run's fuel mass (float32 storage: 7 digits per value)
        assert np.sum(col["fuel_rate_g_s"] * dt_s) == pytest.approx(s["fuel_g"], rel=1e-5, abs=1e-3)
        assert col["soc"][0] == pytest.approx(s["soc_initial"], abs=1e-6)
        assert col["distance_m"][0] == 0 and np.all(np.diff(col["distance_m"]) >= 0)
        assert (
            col["distance_m"][-1] < s["distance_m"] <= col["distance_m"][-1] + 40.0
        )  # last step < 40 m/s x 1 s
        assert np.all(col["brake_power_w"] >= 0) and np.all(col["fuel_rate_g_s"] >= 0)
        # the audit's road-load terms add up to the wheel power given plus the shortfall
        road = (
            col["aero_power_w"]
            + col["rolling_power_w"]
            + col["grade_power_w"]
            + col["inertia_power_w"]
        )
        np.testing.assert_allclose(
            road, col["wheel_power_w"] + col["shortfall_w"], rtol=1e-5, atol=0.5
        )
    ev = _rows(client.get(plan["links"]["traces"]["ev_cs"]).text)
    # EV/CS starts electric: no fuel while SOC is well above the floor
    assert all(float(row["fuel_rate_g_s"]) == 0 for row in ev if float(row["soc"]) > 0.5)


def test_trace_csv_errors(client, plan):
    r = client.get(f"/v1/plans/{plan['id']}/trace.csv", params={"strategy": "dp"})
    assert r.status_code == 422 and r.headers["content-type"].startswith(PROBLEM)
    assert "ev_cs" in r.json()["detail"]
    assert (
        client.get(f"/v1/plans/{plan['id']}/trace.csv").status_code == 422
    )  # strategy is required
    assert client.get("/v1/plans/nope/trace.csv", params={"strategy": "ev_cs"}).status_code == 404


def test_plan_json_has_no_stored_traces(client, plan):
    assert "traces" not in plan
    assert "traces" not in client.get(plan["links"]["self"]).json()


# ---- content negotiation ---------------------------------------------------------------------
@pytest.mark.parametrize(
    "how",
    [
        {"headers": {"Accept": "text/csv"}},
        {"params": {"format": "csv"}},
        {"headers": {"Accept": "application/json;q=0.5, text/csv"}},
    ],
)
def test_plan_as_csv(client, plan, how):
    r = client.get(plan["links"]["self"], **how)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert "accept" in r.headers["vary"].lower()
    rows = {row["strategy"]: row for row in _rows(r.text)}
    assert set(rows) == {"ev_cs", "aecms"}
    for name, row in rows.items():
        assert float(row["co2_g_per_mi"]) == pytest.approx(plan["strategies"][name]["co2_g_per_mi"])


@pytest.mark.parametrize(
    "accept", [None, "application/json", "*/*", "text/csv;q=0.2, application/json"]
)
def test_plan_as_json_by_default(client, plan, accept):
    r = client.get(plan["links"]["self"], headers={"Accept": accept} if accept else {})
    assert r.headers["content-type"].startswith("application/json") and r.json()["id"] == plan["id"]


# ---- timestamps and links --------------------------------------------------------------------
def test_iso_timestamps_and_links_on_plans_and_jobs(client, plan):
    created = dt.datetime.fromisoformat(plan["created_at"])
    assert created.tzinfo is not None and plan["created_at"].endswith("Z")
    assert abs((dt.datetime.now(dt.UTC) - created).total_seconds()) < 600
    links = plan["links"]
    assert links["plan"] == links["self"] == f"/v1/plans/{plan['id']}"
    for key in ("self", "report", "route", "trace", "job"):
        assert client.get(links[key]).status_code == 200, key
    job = client.get(links["job"]).json()
    assert job["status"] == "succeeded" and job["links"]["plan"] == links["self"]
    for key in ("created_at", "updated_at"):
        assert dt.datetime.fromisoformat(job[key]) >= created - dt.timedelta(seconds=60)
    for key in ("self", "plan", "report", "route", "trace"):
        assert client.get(job["links"][key]).status_code == 200, key


def test_openapi_documents_links(client):
    spec = client.get("/openapi.json").json()
    created = spec["paths"]["/v1/plans"]["post"]["responses"]["201"]
    ops = {op["operationId"] for path in spec["paths"].values() for op in path.values()}
    assert {link["operationId"] for link in created["links"].values()} <= ops
    assert (
        "text/csv"
        in spec["paths"]["/v1/plans/{plan_id}/trace.csv"]["get"]["responses"]["200"]["content"]
    )


# ---- listing ---------------------------------------------------------------------------------
def test_listing_pages_newest_first_and_filters_by_region(client, plan):
    made = [
        client.post("/v1/plans", json=SHORT_PLAN | {"strategies": ["ev_cs"]}).json()
        for _ in range(3)
    ]
    made.append(client.post("/v1/plans", json=PORTLAND | {"strategies": ["ev_cs"]}).json())
    seen, url = [], "/v1/plans?limit=2"
    while url:
        page = client.get(url).json()
        assert len(page["items"]) <= 2
        seen += page["items"]
        url = page["links"].get("next")
    ids = [p["id"] for p in seen]
    assert len(ids) == len(set(ids))  # no plan on two pages
    assert {p["id"] for p in made} | {plan["id"]} <= set(ids)
    stamps = [dt.datetime.fromisoformat(p["created_at"]) for p in seen]
    assert stamps == sorted(stamps, reverse=True)
    assert ids.index(made[-1]["id"]) < ids.index(made[0]["id"])
    only = client.get("/v1/plans", params={"region": "portland", "limit": 100}).json()["items"]
    assert [p["id"] for p in only] == [made[-1]["id"]] and only[0]["strategies"] == ["ev_cs"]
    first = seen[ids.index(made[0]["id"])]
    assert first["distance_m"] == pytest.approx(made[0]["trip"]["distance_m"])
    assert first["links"]["report"] == made[0]["links"]["report"]


@pytest.mark.parametrize(
    "params", [{"cursor": "%%%"}, {"cursor": "bm90IGEgY3Vyc29y"}, {"limit": 0}, {"limit": 101}]
)
def test_listing_rejects_bad_paging(client, params):
    r = client.get("/v1/plans", params=params)
    assert r.status_code == 422 and r.headers["content-type"].startswith(PROBLEM)


# ---- HTTP caching ----------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["self", "route", "report", "trace", "svg", "roads"])
def test_etag_and_304(client, plan, which):
    url = {
        "svg": f"/v1/plans/{plan['id']}/plots/soc.svg",
        "roads": "/v1/regions/columbus/roads.geojson",
    }.get(which)
    url = url or plan["links"][which]
    r = client.get(url)
    assert r.status_code == 200
    tag = r.headers["etag"]
    assert re.fullmatch(r'"[0-9a-f]{32}"', tag) and "max-age=" in r.headers["cache-control"]
    again = client.get(url, headers={"If-None-Match": tag})
    assert again.status_code == 304 and again.content == b"" and again.headers["etag"] == tag
    assert client.get(url, headers={"If-None-Match": f'"other", W/{tag}'}).status_code == 304
    assert client.get(url, headers={"If-None-Match": '"other"'}).status_code == 200


def test_etag_differs_by_representation(client, plan):
    tags = {
        client.get(plan["links"]["report"], params={"units": u}).headers["etag"]
        for u in ("si", "us")
    }
    tags.add(client.get(plan["links"]["self"], headers={"Accept": "text/csv"}).headers["etag"])
    tags.add(client.get(plan["links"]["self"]).headers["etag"])
    assert len(tags) == 4


# ---- region roads ----------------------------------------------------------------------------
def _haversine_m(lon1, lat1, lon2, lat2):
    r = 6_371_008.8
    p1, p2 = np.radians(lat1), np.radians(lat2)
    a = (
        np.sin((p2 - p1) / 2) ** 2
        + np.cos(p1) * np.cos(p2) * np.sin(np.radians(lon2 - lon1) / 2) ** 2
    )
    return 2 * r * np.arcsin(np.sqrt(a))


def test_region_roads_geojson(client):
    """Every road once, simplified: the drawn length stays within 2 % of the graph's
    undirected road length (gis.osm's ellipsoidal edge lengths), all inside the region."""
    from gis.regions import load_region

    r = client.get("/v1/regions/portland/roads.geojson", headers={"Accept-Encoding": "gzip"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/geo+json")
    gj = r.json()  # httpx decodes the gzip body
    assert gj["type"] == "FeatureCollection" and "OpenStreetMap" in gj["properties"]["attribution"]
    assert {f["properties"]["group"] for f in gj["features"]} == {
        "major",
        "secondary",
        "minor",
        "service",
    }
    drawn = 0.0
    lon0, lat0, lon1, lat1 = gj["bbox"]
    for f in gj["features"]:
        for line in f["geometry"]["coordinates"]:
            a = np.asarray(line)
            assert a.shape[0] >= 2
            assert np.all(
                (a[:, 0] >= lon0 - 1e-5)
                & (a[:, 0] <= lon1 + 1e-5)
                & (a[:, 1] >= lat0 - 1e-5)
                & (a[:, 1] <= lat1 + 1e-5)
            )
            drawn += float(np.sum(_haversine_m(a[:-1, 0], a[:-1, 1], a[1:, 0], a[1:, 1])))
    g = load_region("portland").graph
    once = (g.edge_twin < 0) | (np.arange(g.n_edges) < g.edge_twin)
    assert 0.98 < drawn / float(g.edge_length_m[once].sum()) <= 1.001
    raw = client.get("/v1/regions/portland/roads.geojson", headers={"Accept-Encoding": "identity"})
    assert "content-encoding" not in raw.headers
    assert len(gzip.compress(raw.content)) < len(raw.content) / 3


def test_region_roads_unknown(client):
    r = client.get("/v1/regions/atlantis/roads.geojson")
    assert r.status_code == 404 and "columbus" in r.json()["detail"]


# ---- pages -----------------------------------------------------------------------------------
def test_plan_page_is_self_contained(client):
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    html = r.text
    assert "<style" not in html and "style=" not in html and " on" + "click=" not in html
    scripts = re.findall(r"<script\b[^>]*>(.*?)</script>", html, re.S)
    assert scripts and all(s.strip() == "" for s in scripts)  # only src= scripts
    for src in re.findall(r'(?:src|href)="([^"]+)"', html):
        if not src.startswith("/"):
            continue
        assert client.get(src).status_code == 200, src
    assert not re.search(r'(?:src|rel="stylesheet" href)="https?:', html)
    for name in ("columbus", "portland", "andorra"):
        assert f'value="{name}"' in html
    assert client.get("/static/vendor/leaflet/LICENSE").text.startswith("BSD 2-Clause License")


def _table(html: str) -> dict[str, list[str]]:
    body = html.split('<table id="results">', 1)[1].split("</table>", 1)[0]
    rows = re.findall(r'<th scope="row">([^<]+)</th>(.*?)</tr>', body, re.S)
    return {name: re.findall(r"<td>([^<]*)</td>", cells) for name, cells in rows}


def test_report_units_and_no_dem(client, plan):
    """One unit system per page; SI and US agree with simcore's own g/km and g/mi."""
    si = client.get(plan["links"]["report"], params={"units": "si"}).text
    us = client.get(plan["links"]["report"], params={"units": "us"}).text
    assert "CO2 [g/km]" in si and "g/mi" not in si.split("<h2>Charts</h2>")[0]
    assert "CO2 [g/mi]" in us and "g/km" not in us.split("<h2>Charts</h2>")[0]
    for name, s in plan["strategies"].items():
        assert float(_table(si)[name][0]) == pytest.approx(s["co2_g_per_km"], abs=0.051)
        assert float(_table(us)[name][0]) == pytest.approx(s["co2_g_per_mi"], abs=0.051)
        assert float(_table(si)[name][2]) == pytest.approx(s["fuel_gal"] * 3.785411784, abs=0.0006)
    assert "No elevation data for this region" in si  # Columbus has no DEM
    # the CO2 basis read back from the plan's totals is the thesis's (3.3): B20 9.09 kg/gal, grid 0.567 kg/kWh
    assert "battery energy spent at 567 g/kWh" in si  # the stated basis: the thesis's (3.3)
    if any((s.get("fuel_gal") or 0) > 1e-6 for s in plan["strategies"].values()):
        assert "fuel 9.09 kg CO2 per gallon" in si
    assert "grid 567 g CO2 per kWh" in si
    assert client.get(plan["links"]["report"]).text == us  # a US region defaults to US units
    assert 'href="?units=us"' in si and 'href="?units=si"' in us


def test_report_with_dem_and_identical_lines(client):
    r = client.post(
        "/v1/plans", json=PORTLAND | {"strategies": ["ev_cs", "aecms", "aecms_preview"]}
    )
    assert r.status_code == 201, r.text
    p = r.json()
    html = client.get(p["links"]["report"]).text
    assert (
        "No elevation data" not in html and "grade (right)" in html and "elevation (left)" in html
    )
    soc = {k: np.asarray(v["soc_trace"]["soc"]) for k, v in p["strategies"].items()}
    same = float(np.max(np.abs(soc["aecms_preview"] - soc["ev_cs"]))) < 0.002
    assert ("aecms_preview (same as ev_cs)" in html) == same  # labelled exactly when they coincide
    svg = client.get(f"/v1/plans/{p['id']}/plots/soc.svg", params={"size": "narrow"}).text
    for name in p["strategies"]:
        assert f">{name}" in svg  # a legend entry for each line (real SVG text)
    assert "SOC_ref" in svg


def test_identical_soc_detection():
    from app.schemas import PlanStrategy, SocTrace
    from app.services.charts import identical_soc

    base = list(np.linspace(0.95, 0.3, 50))

    def strategy(name: str, soc: list[float]) -> PlanStrategy:  # a plan's typed strategy
        return PlanStrategy(strategy=name, soc_trace=SocTrace(distance_m=[], soc=soc, soc_ref=[]))

    strategies = {
        "a": strategy("a", base),
        "b": strategy("b", [x + 0.001 for x in base]),
        "c": strategy("c", [x + 0.01 for x in base]),
        "d": strategy("d", [x - 0.0005 for x in base]),
    }
    assert identical_soc(strategies) == {"b": "a", "d": "a"}


def test_svg_is_csp_safe_and_ids_are_prefixed():
    from app.services.charts import csp_safe_svg

    raw = (
        '<?xml?><svg width="1" height="1"><metadata>m</metadata><style type="text/css">*{}</style>'
        '<defs><clipPath id="p1"><rect/></clipPath></defs><path style="fill: #fff; stroke-width: 0.8" '
        'clip-path="url(#p1)"/><use xlink:href="#m1"/><path id="m1"/></svg>'
    )
    out = csp_safe_svg(raw, "soc-wide-")
    assert "style" not in out and "metadata" not in out
    assert 'fill="#fff" stroke-width="0.8"' in out
    assert 'id="soc-wide-p1"' in out and "url(#soc-wide-p1)" in out and 'href="#soc-wide-m1"' in out
    assert out.startswith('<svg stroke-linejoin="round" stroke-linecap="butt" ')


def test_unit_conversions_are_exact():
    from app.services.units import SI, US

    assert US.distance_of(1609.344) == 1.0 and SI.distance_of(1000.0) == 1.0
    assert SI.co2_rate_of(160.9344) == pytest.approx(100.0)
    assert math.isclose(US.kg_per_mass, 0.45359237) and math.isclose(SI.gal_to_fuel, 3.785411784)


def test_report_shows_the_eco_velocity_when_planned(client, plan):
    assert 'id="plot-eco"' not in client.get(plan["links"]["report"]).text  # not planned: not shown
    r = client.post(
        "/v1/plans",
        json=SHORT_PLAN | {"strategies": ["ev_cs"], "eco_velocity": {"time_slack": 0.05}},
    )
    assert r.status_code == 201, r.text
    p = r.json()
    html = client.get(p["links"]["report"], params={"units": "si"}).text
    assert 'id="plot-eco"' in html and "speed [km/h]" in html and "speed limit" in html
    page = client.get("/").text
    assert 'id="eco"' in page and 'id="time_slack"' in page


def test_vector_tiles_served_with_tilejson_etag_and_errors(client):
    """The plan page's tiles: TileJSON names the template and zooms; a tile in the region is a
    protobuf (its first field is a layer, tag 0x1a) with an ETag that answers 304; a tile far
    from the region is empty; off the grid or outside the zooms is a 404 problem."""
    import math

    meta = client.get("/v1/regions/portland/tiles.json").json()
    assert meta["tilejson"] == "3.0.0" and meta["minzoom"] == 9 and meta["maxzoom"] == 14
    assert meta["tiles"][0].endswith("/v1/regions/portland/tiles/{z}/{x}/{y}.pbf")
    assert {v["id"] for v in meta["vector_layers"]} >= {"roads", "names", "outline"}
    lon, lat = meta["center"][0], meta["center"][1]  # a point among Portland's roads
    z = 14
    x = int((lon + 180) / 360 * 2**z)
    y = int((1 - math.asinh(math.tan(math.radians(lat))) / math.pi) / 2 * 2**z)
    r = client.get(f"/v1/regions/portland/tiles/{z}/{x}/{y}.pbf")
    assert (
        r.status_code == 200 and r.headers["content-type"] == "application/vnd.mapbox-vector-tile"
    )
    assert r.content[:1] == b"\x1a" and b"roads" in r.content
    again = client.get(r.url, headers={"If-None-Match": r.headers["etag"]})
    assert again.status_code == 304
    empty = client.get(f"/v1/regions/portland/tiles/{z}/0/0.pbf")
    assert empty.status_code == 200 and empty.content == b""
    off = client.get("/v1/regions/portland/tiles/3/8/0.pbf")
    assert off.status_code == 404 and off.json()["type"].endswith("unknown-tile")
    deep = client.get(f"/v1/regions/portland/tiles/16/{x * 4}/{y * 4}.pbf")
    assert deep.status_code == 404 and "9 to 14" in deep.json()["detail"]
    assert client.get("/v1/regions/atlantis/tiles.json").status_code == 404
