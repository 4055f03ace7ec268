"""``GET /v1/elevation`` (points) and ``POST /v1/elevation`` (a polyline): DEM elevation and grade."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Query
from pydantic import Field
from starlette.concurrency import run_in_threadpool

from app.deps import ServicesDep
from app.problems import ApiProblem
from app.routes import ERRORS
from app.routes.routes import LATLON_PATTERN, parse_latlon
from app.schemas import ElevationOut, ElevationPolyline
from app.services.catalogue import ID_PATTERN

router = APIRouter(
    prefix="/v1", tags=["elevation"], responses={k: ERRORS[k] for k in (400, 413, 415, 422, 500)}
)

# GET points: each "LAT,LON" at most 32 characters, sent as at most 42 bytes ("points=", the
# comma escaped as %2C, "&"), so 150 points make a query of at most 6.3 KB: inside uvicorn's
# request-head limit (PHEV_MAX_HEADER_BYTES) and the 8 KB request line of common proxies
# (nginx large_client_header_buffers). Longer polylines: POST.
GET_MAX_POINTS = 150
POINT_MAX_CHARS = 32


def _f(x: Any, digits: int = 3) -> list[float | None]:
    return [
        None if not np.isfinite(v) else round(float(v), digits) for v in np.asarray(x, dtype=float)
    ]


def _points(region_name: str, pts: list[tuple[float, float]]) -> dict:
    from app.services.catalogue import get_region
    from gis.geodesy import polyline_cumulative_m
    from gis.grade import ascent_descent_m
    from gis.profile import sample_elevation

    region = get_region(region_name)
    lat = np.array([p[0] for p in pts])
    dem_name = region.dem.name if region.dem is not None else "none"
    lon = np.array([p[1] for p in pts])
    z = sample_elevation(region, lat, lon)
    d = polyline_cumulative_m(lon, lat) if len(pts) > 1 else np.zeros(1)
    grade = np.full(len(pts), np.nan)
    if len(pts) > 1:
        dd = np.diff(d)
        seg = np.where(dd > 0, np.diff(z) / np.where(dd > 0, dd, 1.0), 0.0)
        grade[1:] = seg  # grade of the segment ending at each point
        grade[0] = seg[0]
    asc, desc = ascent_descent_m(z) if len(pts) > 1 else (0.0, 0.0)
    return {
        "region": region.name,
        "grade_source": f"dem:{dem_name}",
        "ascent_m": float(asc),
        "descent_m": float(desc),
        "distance_m": _f(d, 1),
        "elevation_m": _f(z, 2),
        "grade": _f(grade, 5),
        "points": [
            {
                "lat_deg": float(a),
                "lon_deg": float(b),
                "elevation_m": None if not np.isfinite(c) else float(c),
            }
            for a, b, c in zip(lat, lon, z, strict=True)
        ],
        "attribution": region.attribution,
    }


@router.get("/elevation", response_model=ElevationOut, summary="Elevation at points")
async def get_elevation(
    svc: ServicesDep,
    points: Annotated[
        # stated in the schema; checked below with messages that say what to change
        list[
            Annotated[
                str,
                Field(json_schema_extra={"pattern": LATLON_PATTERN, "maxLength": POINT_MAX_CHARS}),
            ]
        ],
        Query(
            description=f"LAT,LON [deg], repeatable, at most {GET_MAX_POINTS} (a URL "
            "must stay short; POST a polyline for more)",
            min_length=1,
            examples=[["45.5155,-122.6793", "45.5122,-122.6587"]],
        ),
    ],
    region: Annotated[
        str,
        Query(
            description="region with a DEM (portland, andorra; `GET /v1/regions`)",
            max_length=64,
            pattern=ID_PATTERN,
        ),
    ] = "portland",
) -> dict[str, Any]:
    """Bilinear DEM elevation at each point; with two or more points also the grade of each
    segment (rise/run, assigned to the point that ends it) and the ascent/descent.

    At most 150 points of at most 32 characters each: a longer URL would outgrow what servers
    and proxies accept (8 KB request lines are common). For a longer polyline,
    `POST /v1/elevation`."""
    limit = min(GET_MAX_POINTS, svc.settings.max_polyline_points)
    if len(points) > limit:
        raise ApiProblem(
            422,
            "too-many-points",
            "Too many points",
            f"{len(points)} points in the URL; GET takes at most {limit}: POST /v1/elevation takes up "
            f"to {svc.settings.max_polyline_points} as a JSON polyline",
        )
    for i, p in enumerate(points):
        if len(p) > POINT_MAX_CHARS:
            raise ApiProblem(
                422,
                "validation-error",
                "Invalid request",
                f"points[{i}]: at most {POINT_MAX_CHARS} characters (LAT,LON in degrees)",
                errors=[
                    {
                        "field": f"points[{i}]",
                        "in": "query",
                        "message": "too long",
                        "type": "string_too_long",
                    }
                ],
            )
    pts = [parse_latlon(p, f"points[{i}]") for i, p in enumerate(points)]
    return await run_in_threadpool(_points, region, pts)


def _polyline(body: ElevationPolyline, max_points: int) -> dict:
    from app.services.catalogue import get_region
    from gis.geodesy import polyline_cumulative_m
    from gis.profile import elevation_along

    region = get_region(body.region)
    lat = np.array([p.lat_deg for p in body.points])
    lon = np.array([p.lon_deg for p in body.points])
    length = float(polyline_cumulative_m(lon, lat)[-1])
    n = int(length / body.spacing_m) + 2
    if n > max_points:
        raise ApiProblem(
            422,
            "profile-too-long",
            "Profile too long",
            f"the polyline is {length:.0f} m; at spacing_m={body.spacing_m} that is {n} samples, over the "
            f"limit of {max_points} (PHEV_MAX_PROFILE_POINTS): increase spacing_m or shorten it",
        )
    ep = elevation_along(
        region,
        lon,
        lat,
        spacing_m=body.spacing_m,
        on_missing="flag" if body.allow_gaps else "error",
    )
    return {
        "region": region.name,
        "grade_source": ep.grade_source,
        "ascent_m": float(ep.ascent_m),
        "descent_m": float(ep.descent_m),
        "distance_m": _f(ep.distance_m, 1),
        "elevation_m": _f(ep.elevation_m, 2),
        "grade": _f(ep.grade, 5),
        "attribution": region.attribution,
    }


@router.post(
    "/elevation", response_model=ElevationOut, summary="Elevation and grade along a polyline"
)
async def post_elevation(body: ElevationPolyline, svc: ServicesDep) -> dict[str, Any]:
    """Samples the DEM every ``spacing_m`` along the polyline, bridges voids up to 100 m,
    smooths over 150 m and differentiates: elevation, grade (rise/run, clipped to ±0.30),
    ascent and descent, and ``grade_source``."""
    if len(body.points) > svc.settings.max_polyline_points:
        raise ApiProblem(
            422,
            "too-many-points",
            "Too many points",
            f"{len(body.points)} vertices; the limit is {svc.settings.max_polyline_points}",
        )
    return await run_in_threadpool(_polyline, body, svc.settings.max_profile_points)
