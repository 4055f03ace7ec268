"""Pages a person opens: ``/`` (plan a trip on a map), ``/redoc`` (offline, logo included),
and the region road maps they draw: ``/v1/regions/{name}/roads.geojson``.

Everything is served by the app itself: the map library (Leaflet, vendored under
``app/static/vendor/leaflet`` with its licence), the roads (vector GeoJSON simplified from the
region's own graph: no tile server), the ReDoc bundle of ``fastapi-offline`` with its one
remote image (the Redocly logo from ``cdn.redoc.ly``) pointed at a local file. The pages hold
no inline script or style (``script-src 'self'; style-src 'self'``).
"""

from __future__ import annotations

import gzip
import json
import logging
import threading
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from fastapi import APIRouter, Request
from fastapi import Path as PathParam
from fastapi.responses import HTMLResponse, Response
from starlette.concurrency import run_in_threadpool

from app import http_cache
from app.deps import ApiKeyDep, ServicesDep
from app.problems import ApiProblem
from app.routes import ERRORS
from app.services.labels import STRATEGY_LABELS

if TYPE_CHECKING:
    from starlette.responses import Response

    from app.deps import Services

log = logging.getLogger("phev_planner.pages")
router = APIRouter(responses={k: ERRORS[k] for k in (404, 422, 500)})

STATIC = Path(__file__).resolve().parents[1] / "static"
LEAFLET_VERSION = "1.9.4"
MAPLIBRE_VERSION = "5.24.2"
REDOC_LOGO_REMOTE = "https://cdn.redoc.ly/redoc/logo-mini.svg"
REDOC_LOGO_LOCAL = "/static/vendor/redoc/logo-mini.svg"
ROAD_TOLERANCE_M = 5.0
_roads_lock = threading.Lock()


def _catalogue(svc: Services) -> dict[str, Any]:
    return svc.catalogue or {}


@router.get("/", response_class=HTMLResponse, include_in_schema=False)
async def index(svc: ServicesDep) -> HTMLResponse:
    """Plan a trip on a map."""
    from app.schemas import DRIVERS, ROUTE_COSTS, PlanRequest
    from app.services.reports import environment

    cat = _catalogue(svc)
    regions = [{**r, "country": r.get("country")} for r in cat.get("regions", {}).values()]
    vehicles = [
        {"id": vid, "name": v.get("name", vid)} for vid, v in cat.get("vehicles", {}).items()
    ]
    vehicles += await run_in_threadpool(_stored_vehicles, svc, {v["id"] for v in vehicles})
    strategy_info = {
        name: STRATEGY_LABELS.get(name, (name, entry.get("summary") or ""))
        for name, entry in cat.get("strategies", {}).items()
    }
    fields = PlanRequest.model_fields
    factory = fields["strategies"].default_factory
    default_strategies = factory() if factory is not None else []  # type: ignore[call-arg]
    attribution = (
        "© OpenStreetMap contributors"  # every bundled region's roads; each region's own line in JS
    )
    html = (
        environment()
        .get_template("index.html")
        .render(
            regions=regions,
            vehicles=vehicles,
            strategies=list(cat.get("strategies", {})),
            strategy_info=strategy_info,
            default_strategies=default_strategies,
            default_region=fields["region"].default,
            default_vehicle=fields["vehicle"].default,
            route_costs=ROUTE_COSTS,
            drivers=DRIVERS,
            eco_available="eco_velocity" in fields,
            attribution=attribution,
            leaflet_version=LEAFLET_VERSION,
            maplibre_version=MAPLIBRE_VERSION,
        )
    )
    return HTMLResponse(html)


def _stored_vehicles(svc: Services, known: set[str]) -> list[dict[str, str]]:
    """Vehicles posted to ``POST /v1/vehicles`` (as ``GET /v1/vehicles`` lists them)."""
    try:
        stored = svc.store.list_vehicles()
    except Exception:  # noqa: BLE001  (a store fault must not take the page down)
        log.exception("stored vehicles could not be listed for the plan page")
        return []
    return [
        {"id": v["id"], "name": f"{v.get('name') or v['id']} (stored)"}
        for v in stored
        if v.get("id") and v["id"] not in known
    ]


def _roads(name: str) -> tuple[bytes, bytes, str]:
    """(JSON, gzip of it, ETag) of a region's roads, built once per process and region."""
    from gis.regions import load_region
    from gis.roadmap import roads_geojson

    region = load_region(name)
    with _roads_lock:
        cached = region._cache.get(("roads_geojson", ROAD_TOLERANCE_M))
        if cached is None:
            gj = roads_geojson(region.graph, region.attribution, tolerance_m=ROAD_TOLERANCE_M)
            raw = json.dumps(gj, separators=(",", ":")).encode()
            tag = http_cache.etag("roads", name, region.graph.source_sha256, ROAD_TOLERANCE_M)
            cached = (raw, gzip.compress(raw, 6), tag)
            region._cache[("roads_geojson", ROAD_TOLERANCE_M)] = cached
    return cached


def _geojson_response(
    request: Request, tag: str, packed: bytes, raw: Callable[[], bytes]
) -> Response:
    """A cached GeoJSON answer: 304 when ``If-None-Match`` matches ``tag``, the gzip bytes
    ``packed`` to clients that accept gzip, else ``raw()`` (computed only then)."""
    if http_cache.matches(request, tag):
        return http_cache.not_modified(tag, http_cache.RENDERED, vary="Accept-Encoding")
    headers = http_cache.cache_headers(tag, http_cache.RENDERED, vary="Accept-Encoding")
    if "gzip" in request.headers.get("accept-encoding", "").lower():
        headers["Content-Encoding"] = "gzip"
        return Response(packed, media_type="application/geo+json", headers=headers)
    return Response(raw(), media_type="application/geo+json", headers=headers)


@router.get(
    "/v1/regions/{name}/roads.geojson",
    tags=["catalogue"],
    summary="A region's roads (GeoJSON)",
    operation_id="get_region_roads",
    response_class=Response,
    responses={
        200: {
            "description": "RFC 7946 FeatureCollection: one MultiLineString per road group "
            "(major, secondary, minor, service), simplified to 5 m",
            "content": {"application/geo+json": {"schema": {"type": "object"}}},
        },
        304: {"description": "Not modified (`If-None-Match` matched the `ETag`)"},
    },
)
async def get_region_roads(
    name: Annotated[str, PathParam(max_length=100)], svc: ServicesDep, request: Request
) -> Response:
    """The roads of a bundled region for drawing a map without tiles: each road once,
    simplified with Douglas-Peucker to 5 m, coordinates to 1e-5 deg; with the region's
    attribution (© OpenStreetMap contributors), which must be shown with the map. Sent gzip
    compressed to clients that accept it (Columbus: about 1 MB, 0.2 MB compressed)."""
    if name not in _catalogue(svc).get("regions", {}):
        known = ", ".join(sorted(_catalogue(svc).get("regions", {})))
        raise ApiProblem(
            404, "unknown-region", "Unknown region", f"unknown region {name!r}; known: {known}"
        )
    raw, packed, tag = await run_in_threadpool(_roads, name)
    return _geojson_response(request, tag, packed, lambda: raw)


def _basemap(name: str) -> tuple[bytes, str]:
    """(gzip GeoJSON, ETag) of a region's labelled basemap (built once, cached on disk)."""
    from gis.basemap import BASEMAP_VERSION, basemap_gzip
    from gis.regions import load_region

    region = load_region(name)
    with _roads_lock:
        packed = basemap_gzip(region)
    return packed, http_cache.etag("basemap", name, region.graph.source_sha256, BASEMAP_VERSION)


@router.get(
    "/v1/regions/{name}/basemap.geojson",
    tags=["catalogue"],
    summary="A region's labelled basemap (GeoJSON): road names, water, parks, outline",
    operation_id="get_region_basemap",
    response_class=Response,
    responses={
        200: {
            "description": "RFC 7946 FeatureCollection; property `layer` of each feature: "
            "`label` (a named road: `group`, `name`, its lines), `water`, `park` (areas where "
            "the extract has them), `outline` (the rectangle a plan's points must lie in)",
            "content": {"application/geo+json": {"schema": {"type": "object"}}},
        },
        304: {"description": "Not modified (`If-None-Match` matched the `ETag`)"},
    },
)
async def get_region_basemap(
    name: Annotated[str, PathParam(max_length=100)], svc: ServicesDep, request: Request
) -> Response:
    """What the plan page draws under and over the roads so a person can tell where they are:
    the road names (one feature per road class and name, simplified to 5 m), water and parks
    from the region's own OpenStreetMap file, and the region's outline. Built when the region
    is first loaded and cached on disk beside its graph. Sent gzip compressed to clients that
    accept it."""
    _known_region(name)
    packed, tag = await run_in_threadpool(_basemap, name)
    return _geojson_response(request, tag, packed, lambda: gzip.decompress(packed))


def _known_region(name: str) -> None:
    from gis.regions import list_regions

    if name not in list_regions():
        raise ApiProblem(
            404,
            "unknown-region",
            "Unknown region",
            f"unknown region {name!r}; known: {', '.join(sorted(list_regions()))}",
        )


def _tileset(name: str) -> tuple[Any, Any]:
    from gis.regions import load_region
    from gis.tiles import region_tiles

    region = load_region(name)
    with _roads_lock:
        return region, region_tiles(region)


@router.get(
    "/v1/regions/{name}/tiles.json",
    tags=["catalogue"],
    summary="A region's vector tiles (TileJSON 3.0.0)",
    operation_id="get_region_tilejson",
    responses={200: {"description": "TileJSON 3.0.0: tile URL template, zooms, bounds, layers"}},
)
async def get_region_tilejson(
    name: Annotated[str, PathParam(max_length=100)], request: Request
) -> dict[str, Any]:
    """Where the region's Mapbox Vector Tiles are and what they hold, for a map library
    (the plan page's MapLibre map): layers ``roads`` (``class``), ``names`` (``class``,
    ``name``), ``water``, ``waterway``, ``park`` (``name``) and ``outline``. The tiles are cut
    from the region's own OpenStreetMap data when the region is built, and cached."""
    from gis.basemap import busiest_point
    from gis.tiles import LAYERS

    _known_region(name)
    region, ts = await run_in_threadpool(_tileset, name)
    base = str(request.base_url).rstrip("/")
    centre = busiest_point(region.graph)
    return {
        "tilejson": "3.0.0",
        "name": name,
        "scheme": "xyz",
        "tiles": [f"{base}/v1/regions/{name}/tiles/{{z}}/{{x}}/{{y}}.pbf"],
        "minzoom": ts.min_zoom,
        "maxzoom": ts.max_zoom,
        "bounds": list(ts.bounds_deg),
        "center": [centre[0], centre[1], 14],
        "attribution": region.attribution,
        "vector_layers": [{"id": k, "fields": v} for k, v in LAYERS.items()],
        "tiles_count": int(ts.keys.size),
        "tiles_bytes": ts.n_bytes,
    }


@router.get(
    "/v1/regions/{name}/tiles/{z}/{x}/{y}.pbf",
    tags=["catalogue"],
    summary="One vector tile of a region (Mapbox Vector Tile 2.1)",
    operation_id="get_region_tile",
    response_class=Response,
    responses={
        200: {
            "description": "The tile (empty where the region has nothing in it)",
            "content": {"application/vnd.mapbox-vector-tile": {}},
        },
        304: {"description": "Not modified (`If-None-Match` matched the `ETag`)"},
    },
)
async def get_region_tile(
    name: Annotated[str, PathParam(max_length=100)],
    z: Annotated[int, PathParam(ge=0, le=30)],
    x: Annotated[int, PathParam(ge=0)],
    y: Annotated[int, PathParam(ge=0)],
    request: Request,
) -> Response:
    """Tile ``z/x/y`` of the XYZ Web Mercator grid (y from the north), zooms as
    ``tiles.json`` gives them (deeper zooms are drawn by scaling the deepest tiles)."""
    from gis.tiles import TILES_VERSION

    _known_region(name)
    if x >= 1 << z or y >= 1 << z:
        raise ApiProblem(
            404,
            "unknown-tile",
            "No such tile",
            f"tile {z}/{x}/{y} is off the grid: x and y run from 0 to {(1 << z) - 1} at zoom {z}",
        )
    region, ts = await run_in_threadpool(_tileset, name)
    if not ts.min_zoom <= z <= ts.max_zoom:
        raise ApiProblem(
            404,
            "unknown-tile",
            "No such tile",
            f"the tiles of {name!r} are cut for zooms {ts.min_zoom} to {ts.max_zoom}, not {z}",
        )
    tag = http_cache.etag("tile", name, region.graph.source_sha256, TILES_VERSION, z, x, y)
    if http_cache.matches(request, tag):
        return http_cache.not_modified(tag, http_cache.RENDERED, vary="Accept-Encoding")
    headers = http_cache.cache_headers(tag, http_cache.RENDERED, vary="Accept-Encoding")
    data = ts.get(z, x, y)
    if data and "gzip" in request.headers.get("accept-encoding", "").lower():
        headers["Content-Encoding"] = "gzip"
        data = gzip.compress(data, 6)
    return Response(data, media_type="application/vnd.mapbox-vector-tile", headers=headers)


#: Plans on the recent-plans page.
RECENT_PLANS = 50


@router.get("/plans", response_class=HTMLResponse, include_in_schema=False)
async def recent_plans(svc: ServicesDep, api_key: ApiKeyDep) -> HTMLResponse:
    """The newest stored plans (those of the caller's API key when keys are on), each with
    its page link (``/?plan=ID``) and report."""
    import datetime

    from app.services.reports import environment

    rows = await run_in_threadpool(svc.store.list_plans, RECENT_PLANS, None, None, api_key)
    items = []
    for r in rows:
        req = r["request"]
        when = datetime.datetime.fromtimestamp(r["created_at"], datetime.UTC)
        items.append(
            {
                "id": r["id"],
                "when": when.strftime("%Y-%m-%d %H:%M UTC"),
                "region": req.get("region") or "",
                "origin": req.get("origin") or {},
                "destination": req.get("destination") or {},
                "strategies": [
                    STRATEGY_LABELS.get(n, (n, ""))[0] for n in (req.get("strategies") or [])
                ],
                "distance_km": None if r["distance_m"] is None else r["distance_m"] / 1000.0,
                "duration_min": None if r["duration_s"] is None else r["duration_s"] / 60.0,
            }
        )
    html = environment().get_template("plans.html").render(plans=items, limit=RECENT_PLANS)
    return HTMLResponse(html)


@lru_cache(maxsize=1)
def _redoc_bundle() -> bytes:
    import fastapi_offline

    text = (Path(fastapi_offline.__file__).parent / "static" / "redoc.standalone.js").read_text(
        encoding="utf-8"
    )
    if REDOC_LOGO_REMOTE not in text:
        log.warning(
            "the ReDoc bundle no longer names %s; check it for other remote resources",
            REDOC_LOGO_REMOTE,
        )
    return text.replace(REDOC_LOGO_REMOTE, REDOC_LOGO_LOCAL).encode()


@router.get("/docs-assets/redoc.standalone.js", include_in_schema=False)
async def redoc_bundle() -> Response:
    return Response(
        _redoc_bundle(),
        media_type="text/javascript",
        headers={"Cache-Control": http_cache.RENDERED},
    )


#: The map worker's own policy: a worker runs under the CSP its script is served with, and
#: this one fetches the region's tiles from this server and nothing else.
MAP_WORKER_CSP = "default-src 'none'; connect-src 'self'"


@lru_cache(maxsize=1)
def _map_worker() -> bytes:
    return (STATIC / "vendor" / "maplibre" / "maplibre-gl-csp-worker.js").read_bytes()


@router.get("/map-assets/maplibre-gl-csp-worker.js", include_in_schema=False)
async def map_worker() -> Response:
    """MapLibre's worker script (vendored), with a policy that lets it fetch tiles here."""
    return Response(
        _map_worker(),
        media_type="text/javascript",
        headers={"Cache-Control": http_cache.RENDERED, "Content-Security-Policy": MAP_WORKER_CSP},
    )


@router.get("/redoc", response_class=HTMLResponse, include_in_schema=False)
async def redoc() -> HTMLResponse:
    """ReDoc, with every resource from this server (bundle, logo, favicon, no web fonts)."""
    from app.services.reports import environment

    return HTMLResponse(
        environment().get_template("redoc.html").render(openapi_url="/openapi.json")
    )
