"""``GET /v1/regions/{name}/places``: search a region's OSM names (streets, intersections,
places, addresses); ``GET /v1/regions/{name}/nearest``: the road a point snaps to, with its name
(the page's click)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any

from fastapi import APIRouter, Query
from fastapi import Path as PathParam
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from app.problems import ApiProblem
from app.routes import ERRORS
from app.services.catalogue import ID_PATTERN
from gis.places import KINDS, MAX_QUERY_CHARS, MAX_RESULTS

if TYPE_CHECKING:
    from gis.regions import Region

router = APIRouter(
    prefix="/v1", tags=["catalogue"], responses={k: ERRORS[k] for k in (404, 422, 500)}
)


class PlaceResult(BaseModel):
    name: str = Field(description="as in OpenStreetMap, e.g. 'Kinnear Road & Kenny Road'")
    kind: str = Field(description=f"one of {', '.join(KINDS)}")
    lat_deg: float
    lon_deg: float
    score: float = Field(description="match quality, 0-100 (fuzzy: typos still match)")


class NearestRoad(BaseModel):
    lat_deg: float = Field(description="the point on the road [deg]")
    lon_deg: float
    distance_m: float = Field(description="from the given point to the road [m]")
    name: str = Field(description="the road's name, its ref, or 'an unnamed <class> road'")
    highway: str = Field(description="OSM highway class")


def _region(name: str) -> Region:
    """The region of the path: an unknown name is a 404 listing the known ones."""
    from app.services.catalogue import get_region, region_ids
    from gis.errors import UnknownRegionError

    try:
        return get_region(name)
    except UnknownRegionError:
        raise ApiProblem(
            404,
            "unknown-region",
            "Unknown region",
            f"unknown region {name!r}; known: {', '.join(region_ids())}",
        ) from None


def _search(name: str, q: str, limit: int) -> list[dict]:
    from gis.places import place_index

    region = _region(name)
    try:
        found = place_index(region).search(q, limit)
    except ValueError as exc:  # an empty query (only spaces): say what to give
        raise ApiProblem(
            422,
            "validation-error",
            "Invalid request",
            f"q: {exc}",
            errors=[{"field": "q", "in": "query", "message": str(exc), "type": "value_error"}],
        ) from None
    return [p.__dict__ for p in found]


@router.get(
    "/regions/{name}/places",
    response_model=list[PlaceResult],
    summary="Search a region's streets, intersections, places and addresses",
    operation_id="search_region_places",
)
async def search_places(
    name: Annotated[str, PathParam(max_length=64, pattern=ID_PATTERN)],
    q: Annotated[
        str,
        Query(
            min_length=1,
            max_length=MAX_QUERY_CHARS,
            description="a street ('Kinnear Road'), two streets joined by '&', 'and', '@' or "
            "'/' for their intersection, a place or an address; fuzzy (typos match)",
            examples=["Kinnear Road & Kenny Road"],
        ),
    ],
    limit: Annotated[int, Query(ge=1, le=MAX_RESULTS, description="most results")] = 10,
) -> list[dict[str, Any]]:
    """Names from the region's own OpenStreetMap data, best match first: streets (a point on
    the road), intersections of two named roads (the shared node), and named places and
    addresses where the extract has them. An empty list when nothing matches well (score
    below 70 of 100)."""
    return await run_in_threadpool(_search, name, q.strip() or q, limit)


def _nearest(name: str, lat: float, lon: float) -> dict:
    from gis.places import road_at

    return road_at(_region(name), lat, lon)


@router.get(
    "/regions/{name}/nearest",
    response_model=NearestRoad,
    summary="The road nearest a point, with its name",
    operation_id="get_region_nearest_road",
)
async def nearest_road(
    name: Annotated[str, PathParam(max_length=64, pattern=ID_PATTERN)],
    lat_deg: Annotated[float, Query(ge=-90, le=90)],
    lon_deg: Annotated[float, Query(ge=-180, le=180)],
) -> dict[str, Any]:
    """The routable road a plan from this point would start on (the same snapping rules as
    a plan), the point on it and its name. A point outside the region or farther than the
    snap limit from any road is a 422 saying so."""
    return await run_in_threadpool(_nearest, name, lat_deg, lon_deg)
