"""``phev-planner places``: search a region's streets, intersections, places and addresses."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "places",
        help="search a region's street, intersection, place and address names",
        description="Fuzzy search over the region's own OpenStreetMap names: streets, "
        "intersections ('Kinnear Road & Kenny Road'), named places and addresses where the "
        "extract has them. Prints name, kind and LAT,LON (ready for --from/--to).",
    )
    p.add_argument(
        "region", help="region (bundled: columbus, portland, andorra; yours: regions list)"
    )
    p.add_argument("text", nargs="+", help="what to look for; typos are fine")
    p.add_argument("--limit", type=int, default=10, help="most results (1-50, default 10)")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from app.errors import UserError
    from gis.places import place_index
    from gis.regions import load_region

    text = " ".join(args.text)
    region = load_region(args.region)
    try:
        found = place_index(region).search(text, args.limit)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.json:
        print(json.dumps([p.__dict__ for p in found], indent=2, ensure_ascii=False))
        return 0
    if not found:
        print(f"no place in region {region.name!r} matches {text!r}")
        return 1
    width = max(len(p.name) for p in found)
    for p in found:
        print(f"{p.name.ljust(width)}  {p.kind:<12}  {p.lat_deg:.6f},{p.lon_deg:.6f}")
    print(region.attribution)
    return 0
