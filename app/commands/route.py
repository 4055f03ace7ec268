"""``phev-planner route``: least-cost route between two points of a bundled region."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

from app.vocabulary import ROUTE_COSTS

if TYPE_CHECKING:
    import argparse


def latlon(text: str) -> tuple[float, float]:
    """Parse ``"lat,lon"`` [deg]."""
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected LAT,LON in degrees, got {text!r}") from exc
    return lat, lon


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "route",
        help="shortest or fastest route between two points",
        description="Route between two points of a region (uniform-cost search on the "
        "OpenStreetMap road graph). Map data © OpenStreetMap contributors.",
    )
    p.add_argument(
        "--region",
        default=None,
        help="region (bundled: columbus, portland, andorra; yours: phev-planner regions list); "
        "default: the region holding the points",
    )
    p.epilog = (
        "Coordinates are LAT,LON in degrees; a negative one may follow the flag "
        "directly (--from -33.9,18.4)."
    )
    p.add_argument(
        "--from", dest="origin", required=True, type=latlon, metavar="LAT,LON", help="origin"
    )
    p.add_argument(
        "--to",
        dest="destination",
        required=True,
        type=latlon,
        metavar="LAT,LON",
        help="destination",
    )
    p.add_argument(
        "--cost",
        choices=ROUTE_COSTS,
        default="distance",
        help="minimise length, travel time (turns, signals and stops included) or "
        "the predicted CO2 of the default vehicle (as `plan --route-cost co2`)",
    )
    p.add_argument(
        "--max-snap-m",
        type=float,
        default=500.0,
        help="maximum distance from a point to the road [m] (default 500)",
    )
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print the route summary as JSON")
    out.add_argument("--geojson", action="store_true", help="print an RFC 7946 GeoJSON Feature")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gis.regions import load_region
    from gis.routing import route

    if args.region is None:
        from gis.regions import region_for_points

        args.region = region_for_points([args.origin, args.destination])
    region = load_region(args.region)
    if args.cost == "co2":
        from app.services.trip import eco_route
        from simcore.vehicle import load_vehicle

        r = eco_route(
            region, args.origin, args.destination, load_vehicle(), max_snap_m=args.max_snap_m
        )
    else:
        r = route(region, args.origin, args.destination, cost=args.cost, max_snap_m=args.max_snap_m)
    if args.geojson:
        print(json.dumps(r.to_geojson()))
        return 0
    if args.json:
        print(json.dumps(r.summary(), indent=2))
        return 0
    print(
        f"route in {region.name} by {r.cost}: {r.length_m / 1000:.2f} km, "
        f"about {r.time_s / 60:.1f} min (turns, signals and stops included)"
    )
    if max(r.origin_snap_m, r.destination_snap_m) >= 1.0:
        print(
            f"origin {r.origin_snap_m:.0f} m and destination {r.destination_snap_m:.0f} m "
            "from the road"
        )
    print(f"{'road':<44} {'ref':<10} {'km':>7}")
    for leg in r.itinerary:
        name = leg["name"] or f"({leg['highway']})"
        print(f"{name[:44]:<44} {leg['ref'][:10]:<10} {leg['length_m'] / 1000:>7.2f}")
    print(r.attribution)
    return 0
