"""Road routes as drive cycles for ``cycle="route:..."`` points: named routes, parsing, the cycle.

The cycle of a route is built on the worker through the planner's own route -> profile ->
velocity helpers, cached per process.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

from app.errors import UserError

if TYPE_CHECKING:
    from simcore.cycles import DriveCycle

#: Named routes: (region, [origin, via..., destination]) as (lat_deg, lon_deg).
NAMED_ROUTES: dict[str, tuple[str, list[tuple[float, float]]]] = {}


def _named_routes() -> dict[str, tuple[str, list[tuple[float, float]]]]:
    if not NAMED_ROUTES:
        from app.services.presets import THESIS_315_NORTH as P

        NAMED_ROUTES["315_north"] = (P["region"], [P["origin"], *P["via"], P["destination"]])
        # Downtown Portland (SW Broadway at SW Main) up the West Hills to Council Crest:
        # ~300 m of climb in 7.3 km on the USGS NED DEM bundled with the portland region.
        NAMED_ROUTES["portland_council_crest"] = (
            "portland",
            [(45.5189, -122.6780), (45.4986, -122.7083)],
        )
    return NAMED_ROUTES


def parse_route(name: str) -> tuple[str, list[tuple[float, float]]]:
    """``route:<named>`` or ``route:<region>:lat,lon;lat,lon[;...]`` -> (region, points)."""
    body = name.split(":", 1)[1] if name.startswith("route:") else name
    named = _named_routes()
    if body in named:
        return named[body]
    if ":" not in body:
        raise UserError(
            f"unknown route {name!r}: use one of {', '.join('route:' + k for k in named)} "
            "or route:<region>:lat,lon;lat,lon[;...]"
        )
    region, pts = body.split(":", 1)
    try:
        points = [tuple(float(x) for x in p.split(",")) for p in pts.split(";") if p.strip()]
    except ValueError:
        raise UserError(f"route {name!r}: points must be lat,lon pairs separated by ';'") from None
    if len(points) < 2 or any(len(p) != 2 for p in points):
        raise UserError(f"route {name!r}: give at least an origin and a destination as lat,lon")
    return region, [(p[0], p[1]) for p in points]


@functools.lru_cache(maxsize=32)
def resolve_route_cycle(name: str, use_grade: bool = True) -> DriveCycle:
    """The one-way predicted-velocity :class:`DriveCycle` of a route (typical driver, no
    traffic randomness), grade from the region's DEM when ``use_grade`` (zero without a DEM).
    """
    from app.schemas import PlanOptions
    from app.services.trip import plan_trip
    from gis.regions import load_region
    from simcore.vehicle import load_vehicle

    region_name, points = parse_route(name)
    label = name.split(":", 1)[1] if ":" in name else name
    opts = PlanOptions(region=region_name, use_grade=use_grade)
    return plan_trip(load_region(region_name), load_vehicle(), points, opts, name=label).cycle


def route_has_dem(name: str) -> bool:
    from gis.regions import load_region

    return bool(load_region(parse_route(name)[0]).has_dem)
