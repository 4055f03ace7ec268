"""``phev-planner regions``: register your own city (an OSM extract and DEM tiles), list,
show and remove regions.

Regions live in the regions folder (``PHEV_REGIONS_DIR``, default ``<data dir>/regions``);
a registered region works in ``route``, ``elevation``, ``plan``, ``sweep`` and the API, and
after a restart.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

from app.commands._output import print_listing, print_rows, print_summary

if TYPE_CHECKING:
    from collections.abc import Sequence


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "regions",
        help="add your own region (OSM extract + DEM), list, show, remove",
        description="Regions are road graphs with an optional DEM. Bundled: columbus, portland, "
        "andorra. Add your own from any OpenStreetMap extract (e.g. a Geofabrik .osm.pbf) and DEM "
        "tiles (SRTM .hgt/.hgt.zip, USGS NED GeoTIFF): phev-planner regions add mycity --osm "
        "mycity.osm.pbf --dem N42E001.hgt.zip --attribution 'elevation: NASA/USGS SRTM'. The folder "
        "is PHEV_REGIONS_DIR (default <data dir>/regions).",
    )
    sub = p.add_subparsers(dest="regions_command", metavar="ACTION")
    sub.required = True

    add = sub.add_parser(
        "add",
        help="register a region from an OSM file and DEM tiles",
        description="Build and cache the road graph, check the DEM's CRS and its coverage "
        "of the roads, merge several tiles into one mosaic, copy the files into the regions "
        "folder and register the region.",
    )
    add.add_argument("name", metavar="NAME", help="lowercase letters, digits, '_' and '-'")
    add.add_argument(
        "--osm",
        required=True,
        metavar="FILE",
        help="OpenStreetMap extract (.osm.pbf, .osm, .osm.gz)",
    )
    add.add_argument(
        "--dem",
        nargs="+",
        default=[],
        metavar="FILE",
        help="DEM tile(s): GeoTIFF, .hgt or .hgt.zip (several tiles become one mosaic)",
    )
    add.add_argument(
        "--attribution",
        default="",
        metavar="TEXT",
        help="attribution of the data (the OpenStreetMap notice is always added)",
    )
    add.add_argument(
        "--country",
        default=None,
        metavar="ISO",
        help="ISO country code for default speed limits (US: mph table)",
    )
    add.add_argument(
        "--description",
        default="",
        metavar="TEXT",
        help="one line shown by regions list (default: user region from OSM_FILE)",
    )
    add.add_argument(
        "--licence",
        default="",
        metavar="TEXT",
        help="licence of the data (default: ODbL-1.0 for the OpenStreetMap data; DEM: see its "
        "source)",
    )
    add.add_argument(
        "--min-dem-coverage",
        type=float,
        default=0.0,
        metavar="SHARE",
        help="refuse a DEM covering fewer road nodes than this share (0-1; default 0)",
    )
    add.add_argument(
        "--replace", action="store_true", help="replace a user region of the same name"
    )
    add.add_argument("--json", action="store_true", help="print the report as JSON")
    add.set_defaults(func=run_add)

    ls = sub.add_parser("list", help="bundled and user regions")
    ls.add_argument("--json", action="store_true", help="print the list as JSON")
    ls.set_defaults(func=run_list)

    show = sub.add_parser("show", help="one region: road and DEM coverage, attribution")
    show.add_argument("name", metavar="NAME", help="region name (phev-planner regions list)")
    show.add_argument("--json", action="store_true", help="print the summary as JSON")
    show.set_defaults(func=run_show)

    rm = sub.add_parser("remove", help="remove a user region (its folder)")
    rm.add_argument("name", metavar="NAME", help="user region name")
    rm.set_defaults(func=run_remove)


def _bounds(b: Sequence[float]) -> str:
    return f"lon {b[0]:.4f}..{b[2]:.4f}, lat {b[1]:.4f}..{b[3]:.4f}"


def _describe(s: dict[str, Any]) -> list[tuple[str, str]]:
    rows = [
        ("name", f"{s['name']} ({s['source']})"),
        ("description", s["description"] or "-"),
        ("roads", f"{s['n_nodes']} nodes, {s['n_edges']} edges; {_bounds(s['bounds_deg'])}"),
        ("country", s["country"] or "-"),
    ]
    dem = s.get("dem")
    if dem is None:
        rows.append(("DEM", "none: profiles are flat (grade_source none)"))
    else:
        rows.append(("DEM", f"{s['dem_file']}; {_bounds(dem['bounds_deg'])}"))
        rows.append(
            (
                "DEM coverage",
                f"{100 * dem['node_share']:.1f} % of road nodes ({dem['nodes_outside']} outside, "
                f"{dem['nodes_void']} in voids)",
            )
        )
    rows += [("attribution", s["attribution"]), ("licence", s["licence"] or "-")]
    return rows


def run_add(args: argparse.Namespace) -> int:
    from gis.regions import add_region

    def progress(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    region, report = add_region(
        args.name,
        args.osm,
        args.dem,
        attribution=args.attribution or "",
        country=args.country,
        description=args.description,
        licence=args.licence,
        replace=args.replace,
        min_dem_share=args.min_dem_coverage,
        progress=progress,
    )
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"registered region {region.name!r} in {report['folder']} ({report['seconds']:.1f} s)")
    print_rows(_describe(region.summary()))
    print(f"\ntry it: phev-planner plan --region {region.name} --from LAT,LON --to LAT,LON")
    return 0


def run_list(args: argparse.Namespace) -> int:
    from gis.regions import list_regions, load_region

    print_listing(
        [load_region(n).summary() for n in list_regions()],
        args.json,
        f"{'name':<16}{'source':<9}{'nodes':>8}  {'DEM':<28}{'DEM covers':>11}  road bounds",
        _list_line,
    )
    return 0


def _list_line(s: dict[str, Any]) -> str:
    dem = s.get("dem")
    cover = f"{100 * dem['node_share']:.1f} %" if dem else "-"
    return (
        f"{s['name']:<16}{s['source']:<9}{s['n_nodes']:>8}  {(s['dem_file'] or 'none')[:27]:<28}{cover:>11}  "
        f"{_bounds(s['bounds_deg'])}"
    )


def run_show(args: argparse.Namespace) -> int:
    from gis.regions import load_region

    print_summary(load_region(args.name).summary(), args.json, _describe)
    return 0


def run_remove(args: argparse.Namespace) -> int:
    from gis.regions import remove_region

    folder = remove_region(args.name)
    print(f"removed region {args.name!r} ({folder})")
    return 0
