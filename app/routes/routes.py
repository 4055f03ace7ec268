"""``GET /v1/routes``: least-cost route between two points, as a GeoJSON Feature."""

from __future__ import annotations

import re
from typing import Annotated, Any

from fastapi import APIRouter, Query
from starlette.concurrency import run_in_threadpool

from app.problems import ApiProblem
from app.routes import ERRORS
from app.schemas import RouteFeature
from app.services.catalogue import ID_PATTERN
from app.vocabulary import RouteCost

router = APIRouter(prefix="/v1", tags=["routes"], responses={k: ERRORS[k] for k in (422, 500)})


#: ``LAT,LON`` in degrees within -90..90 and -180..180, as the OpenAPI schema states it
#: (plain decimals, no spaces or exponents). :func:`parse_latlon` checks it itself, so that its
#: 422 says what to change (pydantic's would quote the pattern).
LATLON_PATTERN = (
    r"^[-+]?(?:90(?:\.0+)?|[1-8]?[0-9](?:\.[0-9]+)?),"
    r"[-+]?(?:180(?:\.0+)?|(?:1[0-7][0-9]|[1-9]?[0-9])(?:\.[0-9]+)?)$"
)


def parse_latlon(text: str, field: str) -> tuple[float, float]:
    """``"lat,lon"`` [deg] -> (lat, lon); a 422 naming ``field`` otherwise."""
    if re.match(LATLON_PATTERN, text) is None:  # what the schema states ($: one final \n too)
        msg = f"expected LAT,LON in degrees (-90..90, -180..180), e.g. 39.9981,-83.04; got {text!r}"
        raise ApiProblem(
            422,
            "validation-error",
            "Invalid request",
            f"{field}: {msg}",
            errors=[{"field": field, "in": "query", "message": msg, "type": "latlon"}],
        )
    lat, lon = (float(x) for x in text.split(","))
    return lat, lon


def _route(
    region_name: str, a: tuple[float, float], b: tuple[float, float], cost: str
) -> dict[str, Any]:
    from app.services.catalogue import get_region, get_vehicle
    from gis.routing import route

    region = get_region(region_name)
    if cost == "co2":
        from app.services.trip import eco_route

        r = eco_route(region, a, b, get_vehicle("challenge_x_phev"))
    else:
        r = route(region, a, b, cost=cost)
    feature = r.to_geojson()
    feature["properties"]["origin_snap_m"] = r.summary().get("origin_snap_m")
    feature["properties"]["destination_snap_m"] = r.summary().get("destination_snap_m")
    return feature


@router.get(
    "/routes", response_model=RouteFeature, summary="Route between two points (GeoJSON Feature)"
)
async def get_route(
    from_: Annotated[
        str,
        Query(
            alias="from",
            description="origin LAT,LON [deg]",
            examples=["39.9981,-83.0400"],
            max_length=100,
            json_schema_extra={"pattern": LATLON_PATTERN},  # checked by parse_latlon
        ),
    ],
    to: Annotated[
        str,
        Query(
            description="destination LAT,LON [deg]",
            examples=["40.0309,-83.0291"],
            max_length=100,
            json_schema_extra={"pattern": LATLON_PATTERN},  # checked by parse_latlon
        ),
    ],
    region: Annotated[
        str, Query(description="region (`GET /v1/regions`)", max_length=64, pattern=ID_PATTERN)
    ] = "columbus",
    cost: Annotated[RouteCost, Query(description="what the route minimises")] = "distance",
) -> dict[str, Any]:
    """The least-cost route (uniform-cost search on the OpenStreetMap road graph): a GeoJSON
    LineString Feature whose properties give ``length_m``, ``time_s`` (the ETA: cruise, turns,
    signals and stops, as the predicted drive will take them), the
    itinerary (road names and lengths) and the attribution that must travel with it."""
    a = parse_latlon(from_, "from")
    b = parse_latlon(to, "to")
    return await run_in_threadpool(_route, region, a, b, cost)
