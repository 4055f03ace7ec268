"""``phev-planner elevation``: DEM elevation at points, or the profile along a route."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

from app.commands.route import latlon
from app.errors import UserError

if TYPE_CHECKING:
    import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "elevation",
        help="elevation at points or along a route",
        description="Bilinear DEM elevation at points (--points), or the smoothed elevation "
        "and grade profile along a route (--from/--to).",
    )
    p.add_argument(
        "--region",
        required=True,
        help="region with a DEM (bundled: portland, andorra; yours: phev-planner regions list)",
    )
    p.add_argument(
        "--points", nargs="+", type=latlon, metavar="LAT,LON", help="points to sample (one or more)"
    )
    p.add_argument(
        "--from", dest="origin", type=latlon, metavar="LAT,LON", help="route origin (with --to)"
    )
    p.add_argument(
        "--to", dest="destination", type=latlon, metavar="LAT,LON", help="route destination"
    )
    p.add_argument(
        "--cost",
        choices=("distance", "time"),
        default="distance",
        help="route cost of --from/--to (default distance)",
    )
    p.add_argument("--spacing-m", type=float, default=10.0, help="sample spacing [m] (default 10)")
    p.add_argument(
        "--every-m",
        type=float,
        default=250.0,
        help="table row spacing for a route profile [m] (default 250)",
    )
    p.add_argument(
        "--allow-gaps", action="store_true", help="flag points outside the DEM instead of failing"
    )
    p.add_argument("--json", action="store_true", help="print the samples as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from gis.regions import load_region

    region = load_region(args.region)
    if args.points and (args.origin or args.destination):
        raise UserError("give either --points or --from/--to, not both")
    if args.points:
        from gis.profile import sample_elevation

        dem_name = region.dem_path.name if region.dem_path is not None else "none"

        lat = np.array([p[0] for p in args.points])
        lon = np.array([p[1] for p in args.points])
        z = sample_elevation(region, lat, lon, on_missing="nan" if args.allow_gaps else "error")
        rows = [
            {
                "lat_deg": float(a),
                "lon_deg": float(b),
                "elevation_m": None if np.isnan(c) else float(c),
            }
            for a, b, c in zip(lat, lon, z, strict=True)
        ]
        if args.json:
            print(
                json.dumps(
                    {"points": rows, "dem": dem_name, "attribution": region.attribution}, indent=2
                )
            )
        else:
            print(f"{'lat':>10} {'lon':>11} {'elevation m':>12}")
            for r in rows:
                e = "n/a" if r["elevation_m"] is None else f"{r['elevation_m']:.1f}"
                print(f"{r['lat_deg']:>10.5f} {r['lon_deg']:>11.5f} {e:>12}")
            print(f"DEM: {dem_name}; {region.attribution}")
        return 0
    if not (args.origin and args.destination):
        raise UserError("give --points LAT,LON ... or both --from and --to")
    from gis.profile import road_profile
    from gis.routing import route

    rt = route(region, args.origin, args.destination, cost=args.cost)
    p = road_profile(
        region, rt, spacing_m=args.spacing_m, on_missing="flag" if args.allow_gaps else "error"
    )
    if args.json:
        print(
            json.dumps(
                {
                    "length_m": p.length_m,
                    "ascent_m": p.ascent_m,
                    "descent_m": p.descent_m,
                    "grade_source": p.grade_source,
                    "distance_m": p.distance_m.tolist(),
                    "elevation_m": p.elevation_m.tolist(),
                    "grade": p.grade.tolist(),
                    "attribution": p.attribution,
                }
            )
        )
        return 0
    print(
        f"profile in {region.name}: {p.length_m / 1000:.2f} km, ascent {p.ascent_m:.0f} m, "
        f"descent {p.descent_m:.0f} m, grade source {p.grade_source}"
    )
    if p.grade_source == "none" and region.dem is not None:
        print(
            f"the route lies wholly outside the DEM {region.dem.name}: no elevation to hold, "
            "so the profile is flat (grade 0)"
        )
        print(p.attribution)
        return 0
    if p.grade_source == "none":  # a region without a DEM: no elevation to show, not 0 m
        print(
            f"region {region.name} has no DEM: the profile is flat (grade 0); a region with "
            "elevation is built by `phev-planner regions add NAME --osm FILE --dem FILE`"
        )
        print(p.attribution)
        return 0
    print(f"{'km':>7} {'elevation m':>12} {'grade %':>8}")
    from gis._arrays import unique_int  # (np.unique would import numpy.ma: 40 ms)

    marks = np.searchsorted(p.distance_m, np.arange(0, p.length_m, args.every_m))
    marks = np.append(marks, p.distance_m.shape[0] - 1)
    for i in unique_int(marks).tolist():
        print(f"{p.distance_m[i] / 1000:>7.2f} {p.elevation_m[i]:>12.1f} {100 * p.grade[i]:>8.1f}")
    print(p.attribution)
    return 0
