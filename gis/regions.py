"""Regions: a road graph + an optional DEM + attribution, described by a ``region.toml``.

Two sources, one lookup (:func:`load_region`, :func:`list_regions`):

* **bundled** regions live in ``gis/data/regions/<name>/region.toml``;
* **user** regions live in a regions folder (:func:`set_user_regions_dir`; the app sets it
  from ``PHEV_REGIONS_DIR``, default ``<data dir>/regions``), one sub-folder per region, made
  by :func:`add_region` (``phev-planner regions add``) and removed by :func:`remove_region`.
  :func:`add_region` copies the road file and the DEM into the folder (several DEM tiles are
  merged into one GeoTIFF mosaic cropped to the roads), builds and caches the graph, checks
  the DEM's CRS and coverage, and writes the ``region.toml``; the region then survives a
  restart and the originals may be deleted.

A ``region.toml``::

    name = "portland"
    road_file = "portland-central-filtered.osm.pbf"   # .osm.pbf, .osm or .osm.gz
    dem_file = "portland-ned.tif"                      # optional (GeoTIFF, .hgt, .hgt.zip)
    country = "US"                                     # ISO code for default speed limits
    attribution = "© OpenStreetMap contributors; ..."
    licence = "ODbL-1.0 ..."
    bounds_deg = [min_lon, min_lat, max_lon, max_lat]  # optional; default: the road graph's

``bounds_deg`` is always the road network's coverage; the DEM's coverage is reported
separately (:func:`dem_coverage`: its bounds and the share of road nodes it covers).

Graphs are built once per source file and cached on disk (:mod:`gis.cache`); loaded regions
are also kept in-process (keyed by the ``region.toml``'s path and modification time), so
:func:`load_region` is cheap after the first call.
"""

from __future__ import annotations

import os
import re
import time
import tomllib
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gis.cache import cache_dir, file_sha256, load_or_build_graph
from gis.dem import Dem, check_dem_file, mosaic_dems, node_coverage
from gis.errors import RegionDataError, UnknownRegionError
from gis.graph import RoadGraph

__all__ = [
    "COVERAGE_GRID",
    "DEM_SUFFIXES",
    "ENV_REGIONS_DIR",
    "NAME_PATTERN",
    "OSM_ATTRIBUTION",
    "REGIONS_DIR",
    "ROAD_SUFFIXES",
    "Region",
    "add_region",
    "dem_coverage",
    "list_bundled_regions",
    "list_regions",
    "list_user_regions",
    "load_region",
    "region_for_points",
    "region_from_paths",
    "regions_containing",
    "other_region_hint",
    "region_from_toml",
    "remove_region",
    "road_coverage",
    "set_user_regions_dir",
    "user_regions_dir",
]

REGIONS_DIR = Path(__file__).resolve().parent / "data" / "regions"
OSM_ATTRIBUTION = "© OpenStreetMap contributors"
#: Region names: lowercase letters, digits, ``_`` and ``-``, 1-64 characters.
NAME_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,63}$"
_NAME = re.compile(NAME_PATTERN)
ROAD_SUFFIXES = (".osm.pbf", ".osm", ".osm.gz", ".pbf")
DEM_SUFFIXES = (".tif", ".tiff", ".hgt", ".hgt.zip", ".vrt", ".img")

_LOADED: dict[tuple[str, int], Region] = {}
_USER_DIR: list[Path | None] = [None]


@dataclass(frozen=True, eq=False)
class Region:
    """A routable area.

    Attributes
    ----------
    name : str
    bounds_deg : tuple  ``(min_lon, min_lat, max_lon, max_lat)`` [deg] of the road network
    attribution : str  must travel with every result ("© OpenStreetMap contributors" ...)
    has_dem : bool
    dem_path : Path or None
    country : str or None  ISO code used for default speed limits
    graph : RoadGraph
    licence : str
    road_path : Path
    dem : Dem or None
    description : str
    source : str  ``"bundled"``, ``"user"`` (a regions folder) or ``"paths"``
    dem_sources : tuple of str  the DEM files the region's DEM was made from
    """

    name: str
    bounds_deg: tuple[float, float, float, float]
    attribution: str
    has_dem: bool
    dem_path: Path | None
    country: str | None
    graph: RoadGraph
    licence: str = ""
    road_path: Path | None = None
    dem: Dem | None = None
    description: str = ""
    source: str = "paths"
    dem_sources: tuple[str, ...] = ()
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __repr__(self) -> str:
        """Show the name, the graph size and the DEM file of the region."""
        return (
            f"Region({self.name!r}, nodes={self.graph.n_nodes}, edges={self.graph.n_edges}, "
            f"dem={self.dem_path.name if self.dem_path else None})"
        )

    def edge_cost(self, key: Hashable, compute: Callable[[], np.ndarray]) -> np.ndarray:
        """Return a caller's cost per directed edge, computed once per region and ``key``.

        For :func:`gis.routing.route`'s ``edge_cost`` (e.g. the planner's eco-routing CO2
        per edge, keyed by vehicle and grid): ``compute()`` runs on the first call for a key
        and must return a finite, non-negative array of shape ``(graph.n_edges,)``; later
        calls return the same (read-only) array.

        Raises
        ------
        ValueError
            The computed array has the wrong shape or a negative or non-finite entry.
        """
        slot = ("edge_cost", key)
        if slot not in self._cache:
            cost = np.array(compute(), dtype=float)
            if cost.shape != (self.graph.n_edges,):
                raise ValueError(
                    f"edge cost {key!r}: shape {cost.shape}, need ({self.graph.n_edges},) "
                    f"(one per directed edge of region {self.name!r})"
                )
            if not np.all(np.isfinite(cost)) or np.any(cost < 0):
                raise ValueError(f"edge cost {key!r}: every entry must be finite and >= 0")
            cost.flags.writeable = False
            self._cache[slot] = cost
        return self._cache[slot]

    def contains(self, lat_deg: float, lon_deg: float) -> bool:
        """Return True if the point is within the region's bounds (inclusive)."""
        lo0, la0, lo1, la1 = self.bounds_deg
        return lo0 <= lon_deg <= lo1 and la0 <= lat_deg <= la1

    def summary(self) -> dict:
        """Plain-data description (for listings and API responses).

        ``bounds_deg`` is the road network's extent; ``dem`` (None without a DEM) gives the
        DEM's own bounds and the share of road nodes with a valid elevation.
        """
        return {
            "name": self.name,
            "description": self.description,
            "bounds_deg": list(self.bounds_deg),
            "attribution": self.attribution,
            "licence": self.licence,
            "has_dem": self.has_dem,
            "dem_file": self.dem_path.name if self.dem_path else None,
            "dem": dem_coverage(self),
            "road_coverage": road_coverage(self),
            "source": self.source,
            "country": self.country,
            "n_nodes": self.graph.n_nodes,
            "n_edges": self.graph.n_edges,
            "nodes_dropped": self.graph.nodes_dropped,
        }


def dem_coverage(region: Region) -> dict | None:
    """Return the DEM's coverage of the road network (cached per region), or None without a DEM.

    Returns ``{"bounds_deg": [min_lon, min_lat, max_lon, max_lat], "node_share": float,
    "nodes_covered": int, "nodes_outside": int, "nodes_void": int}``; ``node_share`` is the
    share of the graph's nodes with a valid (inside, non-void) bilinear elevation.
    """
    if region.dem is None:
        return None
    if "dem_coverage" not in region._cache:
        g = region.graph
        cov = node_coverage(region.dem, g.node_lon_deg, g.node_lat_deg)
        region._cache["dem_coverage"] = {
            "bounds_deg": [round(float(b), 6) for b in region.dem.bounds_lonlat()],
            "node_share": round(cov["share"], 5),
            "nodes_covered": cov["n_covered"],
            "nodes_outside": cov["n_outside"],
            "nodes_void": cov["n_void"],
        }
    return dict(region._cache["dem_coverage"])


#: Grid of the road-coverage estimate (points per side of ``bounds_deg``).
COVERAGE_GRID = 80


def road_coverage(region: Region, max_snap_m: float | None = None) -> dict:
    """How much of ``bounds_deg`` a point can be planned from.

    The share of a regular 80 x 80 grid over the road bounds lying within the snap distance of a
    road (cached).

    ``bounds_deg`` is a rectangle around the roads; in a valley region (Andorra) most of it
    is mountainside. Distances are exact distances to the nearest connected road
    (:meth:`gis.snapping.Snapper.query`).
    """
    from gis.routing import MAX_SNAP_M, snapper

    snap_m = MAX_SNAP_M if max_snap_m is None else float(max_snap_m)
    key = ("road_coverage", snap_m)
    if key not in region._cache:
        import numpy as np

        lo0, la0, lo1, la1 = region.bounds_deg
        lon, lat = np.meshgrid(
            np.linspace(lo0, lo1, COVERAGE_GRID), np.linspace(la0, la1, COVERAGE_GRID)
        )
        sn = snapper(region)
        near = [
            sn.query(float(la), float(lo), max_m=snap_m).any_class
            for lo, la in zip(lon.ravel(), lat.ravel(), strict=True)
        ]
        d = np.array([np.inf if c is None else c.distance_m for c in near])
        region._cache[key] = {
            "max_snap_m": snap_m,
            "bbox_share": round(float(np.mean(d <= snap_m)), 4),
        }
    return dict(region._cache[key])


# --------------------------------------------------------------------------------------------
# The catalogue: bundled + user
# --------------------------------------------------------------------------------------------


ENV_REGIONS_DIR = "PHEV_REGIONS_DIR"


def set_user_regions_dir(path: str | Path | None) -> None:
    """Where user regions live (``None``: bundled regions only).

    The app calls this once per process from its settings.
    """
    _USER_DIR[0] = Path(path) if path is not None else None


def user_regions_dir() -> Path | None:
    """Return the user regions folder, or None.

    The folder set by :func:`set_user_regions_dir`, else ``$PHEV_REGIONS_DIR`` (so that worker
    processes a command starts, e.g. Dask's, find the same folder), else None.
    """
    if _USER_DIR[0] is not None:
        return _USER_DIR[0]
    env = os.environ.get(ENV_REGIONS_DIR)
    return Path(env).expanduser() if env else None


def list_bundled_regions() -> list[str]:
    """Names of the bundled regions, sorted."""
    return sorted(p.parent.name for p in REGIONS_DIR.glob("*/region.toml"))


def list_user_regions(regions_dir: str | Path | None = None) -> list[str]:
    """Names of the regions registered in the regions folder, sorted."""
    base = Path(regions_dir) if regions_dir is not None else user_regions_dir()
    if base is None or not base.is_dir():
        return []
    bundled = set(list_bundled_regions())
    return sorted(
        p.parent.name
        for p in base.glob("*/region.toml")
        if _NAME.fullmatch(p.parent.name) and p.parent.name not in bundled
    )


def list_regions() -> list[str]:
    """Every region a name may select: the bundled ones, then the user's."""
    return list_bundled_regions() + list_user_regions()


def _toml_path(name: str) -> tuple[Path, str] | None:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        return None
    bundled = REGIONS_DIR / name / "region.toml"
    if bundled.is_file():
        return bundled, "bundled"
    base = user_regions_dir()
    if base is not None and (base / name / "region.toml").is_file():
        return base / name / "region.toml", "user"
    return None


def load_region(name: str) -> Region:
    """Return a bundled or user region by name.

    It is built or loaded from the disk cache once per process.

    Raises
    ------
    UnknownRegionError
        If ``name`` is neither bundled nor registered; the message lists the known names.
    """
    found = _toml_path(name)
    if found is None:
        user = list_user_regions()
        raise UnknownRegionError(
            f"unknown region {name!r}; bundled regions: {', '.join(list_bundled_regions())}"
            + (f"; user regions: {', '.join(user)}" if user else "")
            + " (add your own with `phev-planner regions add`)"
        )
    path, source = found
    key = (str(path), path.stat().st_mtime_ns)
    if key in _LOADED:
        return _LOADED[key]
    region = region_from_toml(path, source=source)
    _LOADED[key] = region
    return region


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise RegionDataError(f"malformed {path}: {exc}") from exc


_KEYS = {
    "name",
    "description",
    "road_file",
    "dem_file",
    "country",
    "attribution",
    "licence",
    "bounds_deg",
    "source",
    "dem_sources",
    "created_at",
}


def region_from_toml(path: str | Path, use_cache: bool = True, source: str = "paths") -> Region:
    """Load the region described by a ``region.toml`` (paths relative to its folder)."""
    path = Path(path)
    spec = _read_toml(path)
    unknown = set(spec) - _KEYS
    if unknown:
        raise RegionDataError(f"{path}: unknown keys {sorted(unknown)}")
    if "road_file" not in spec:
        raise RegionDataError(f"{path}: 'road_file' is required")
    base = path.parent
    dem = base / spec["dem_file"] if spec.get("dem_file") else None
    region = region_from_paths(
        base / spec["road_file"],
        dem_path=dem,
        name=spec.get("name", base.name),
        attribution=spec.get("attribution", OSM_ATTRIBUTION),
        country=spec.get("country"),
        licence=spec.get("licence", ""),
        description=spec.get("description", ""),
        bounds_deg=tuple(spec["bounds_deg"]) if "bounds_deg" in spec else None,
        use_cache=use_cache,
    )
    object.__setattr__(region, "source", source)
    object.__setattr__(
        region, "dem_sources", tuple(spec.get("dem_sources", [dem.name] if dem else []))
    )
    return region


def _mosaic_cache_path(paths: list[Path]) -> Path:
    key = "-".join(file_sha256(p)[:16] for p in paths)
    return cache_dir() / "dem" / f"mosaic-{key}.tif"


def region_from_paths(
    osm_path: str | Path,
    dem_path: str | Path | list[str | Path] | tuple[str | Path, ...] | None = None,
    name: str = "custom",
    attribution: str = OSM_ATTRIBUTION,
    country: str | None = None,
    licence: str = "ODbL-1.0 (OpenStreetMap data)",
    description: str = "",
    bounds_deg: tuple | None = None,
    use_cache: bool = True,
) -> Region:
    """Return a region from a user's OSM file and optional DEM (one file or several tiles).

    Parameters
    ----------
    osm_path : str or Path  ``.osm.pbf``, ``.osm`` or ``.osm.gz``.
    dem_path : str, Path or sequence of them, optional
        GeoTIFF / ``.hgt`` / ``.hgt.zip`` in any CRS; several tiles (one CRS) are merged into
        one mosaic (:func:`gis.dem.mosaic_dems`, cached under the cache dir).
    name, attribution, licence, description : str
    country : str, optional  ISO code for default speed limits (``"US"``: mph table).
    bounds_deg : tuple, optional  defaults to the road graph's extent.
    use_cache : bool, default True  use the on-disk graph cache.
    """
    osm_path = Path(osm_path)
    if not osm_path.is_file():
        raise RegionDataError(f"road file not found: {osm_path}")
    graph = load_or_build_graph(osm_path, country=country, use_cache=use_cache)
    dem_sources: tuple[str, ...] = ()
    dem_file: str | Path | None
    if isinstance(dem_path, (list, tuple)):
        tiles = [Path(p) for p in dem_path]
        dem_sources = tuple(p.name for p in tiles)
        if len(tiles) == 1:
            dem_file = tiles[0]
        elif tiles:
            target = _mosaic_cache_path(tiles)
            if not target.is_file():
                mosaic_dems(tiles, target, bounds_deg=graph.bounds_deg())
            dem_file = target
        else:
            dem_file = None
    else:
        dem_file = dem_path
    dem = Dem(dem_file) if dem_file is not None else None
    if dem is not None and not dem_sources:
        dem_sources = (dem.name,)
    bounds = tuple(float(b) for b in bounds_deg) if bounds_deg else graph.bounds_deg()
    assert len(bounds) == 4
    bounds4 = (bounds[0], bounds[1], bounds[2], bounds[3])
    if OSM_ATTRIBUTION not in attribution:
        attribution = f"{OSM_ATTRIBUTION}; {attribution}"
    return Region(
        name=name,
        bounds_deg=bounds4,
        attribution=attribution,
        has_dem=dem is not None,
        dem_path=Path(dem_file) if dem_file else None,
        country=country,
        graph=graph,
        licence=licence,
        road_path=osm_path,
        dem=dem,
        description=description,
        dem_sources=dem_sources,
    )


# --------------------------------------------------------------------------------------------
# Registering user regions
# --------------------------------------------------------------------------------------------


def _toml_value(v: object) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def _with_osm_notice(attribution: str | None) -> str:
    """Return the attribution with the OpenStreetMap notice first (alone if none given)."""
    text = (attribution or "").strip().strip(";").strip()
    if not text or text == OSM_ATTRIBUTION:
        return OSM_ATTRIBUTION
    return text if OSM_ATTRIBUTION in text else f"{OSM_ATTRIBUTION}; {text}"


def _suffix_ok(path: Path, suffixes: tuple[str, ...]) -> bool:
    return path.name.lower().endswith(suffixes)


def _checked_inputs(
    name: str,
    base: Path,
    replace: bool,
    osm_path: str | Path,
    dem_paths: Sequence[str | Path],
) -> tuple[Path, Path, list[Path]]:
    """Check a new region's name and files: its folder, the road file and the DEM tiles."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise RegionDataError(
            f"region name {name!r}: use lowercase letters, digits, '_' and '-' "
            "(1-64 characters, starting with a letter or digit)"
        )
    if name in list_bundled_regions():
        raise RegionDataError(f"{name!r} is a bundled region; choose another name")
    final = base / name
    if final.exists() and not replace:
        raise RegionDataError(
            f"region {name!r} already exists in {base}; remove it first "
            f"(phev-planner regions remove {name}) or replace it (--replace; from Python, "
            "replace=True)"
        )
    osm = Path(osm_path)
    if not osm.is_file():
        raise RegionDataError(f"road file not found: {osm}")
    if not _suffix_ok(osm, ROAD_SUFFIXES):
        raise RegionDataError(f"road file {osm.name}: expected .osm.pbf, .osm or .osm.gz")
    tiles = [Path(p) for p in dem_paths]
    for p in tiles:
        if not p.is_file():
            raise RegionDataError(f"DEM file not found: {p}")
        if not _suffix_ok(p, DEM_SUFFIXES):
            raise RegionDataError(f"DEM file {p.name}: expected GeoTIFF, .hgt or .hgt.zip")
    return final, osm, tiles


def _install_dem(
    tiles: list[Path],
    folder: Path,
    graph: RoadGraph,
    min_dem_share: float,
    say: Callable[[str], object],
) -> str | None:
    """Copy (one tile) or merge (several) the DEM into ``folder`` and check its road coverage.

    Returns the DEM's file name in ``folder``, or None without tiles.
    """
    if not tiles:
        return None
    infos = [check_dem_file(p) for p in tiles]
    say(
        "DEM: "
        + "; ".join(
            f"{p.name} ({i['crs']}, {i['width']}x{i['height']})"
            for p, i in zip(tiles, infos, strict=True)
        )
    )
    if len(tiles) == 1:
        import shutil

        dem_file = tiles[0].name
        shutil.copyfile(tiles[0], folder / dem_file)
    else:
        say(f"merging {len(tiles)} DEM tiles into one mosaic")
        dem_file = "dem_mosaic.tif"
        mosaic_dems(tiles, folder / dem_file, bounds_deg=graph.bounds_deg())
    cov = node_coverage(Dem(folder / dem_file), graph.node_lon_deg, graph.node_lat_deg)
    say(
        f"DEM covers {cov['n_covered']} of {cov['n_nodes']} road nodes ({100 * cov['share']:.1f} %)"
    )
    if cov["n_covered"] == 0:
        raise RegionDataError(
            f"the DEM ({', '.join(p.name for p in tiles)}, lon/lat "
            f"{', '.join(f'{b:.3f}' for b in infos[0]['bounds_deg'])}) covers none of the road network "
            f"(lon/lat {', '.join(f'{b:.3f}' for b in graph.bounds_deg())}): is it the right tile?"
        )
    if cov["share"] < min_dem_share:
        raise RegionDataError(
            f"the DEM covers {100 * cov['share']:.1f} % of the road nodes, below the "
            f"required {100 * min_dem_share:.1f} %"
        )
    return dem_file


def add_region(
    name: str,
    osm_path: str | Path,
    dem_paths: Sequence[str | Path] = (),
    attribution: str = OSM_ATTRIBUTION,
    country: str | None = None,
    description: str = "",
    licence: str = "",
    regions_dir: str | Path | None = None,
    replace: bool = False,
    min_dem_share: float = 0.0,
    progress: Callable[[str], object] | None = None,
) -> tuple[Region, dict]:
    """Register a region from an OSM extract and optional DEM tiles in the regions folder.

    Parameters
    ----------
    name : str  :data:`NAME_PATTERN`, not a bundled region's name
    osm_path : str or Path  ``.osm.pbf`` / ``.osm`` / ``.osm.gz``
    dem_paths : sequence of str or Path  zero, one or several DEM tiles (one CRS)
    attribution, description, licence : str
        ``attribution`` is shown with every result (the OSM notice is always added).
    country : str, optional  ISO code for default speed limits
    regions_dir : str or Path, optional  default :func:`user_regions_dir`
    replace : bool  replace an existing user region of that name
    min_dem_share : float  refuse a DEM covering fewer road nodes than this share (0-1);
        a DEM that covers no road node is always refused.
    progress : callable(str), optional  told each step

    Returns
    -------
    (Region, report)
        ``report`` = ``{"name", "folder", "road_file", "n_nodes", "n_edges", "bounds_deg",
        "dem": dem_coverage or None, "seconds"}``.

    Raises
    ------
    RegionDataError
        A bad name, a missing or unreadable file, a DEM without a usable CRS, tiles in
        different CRSs, a DEM that misses the roads, or a region that already exists.
    """
    t0 = time.perf_counter()
    say = progress or (lambda msg: None)
    base = Path(regions_dir) if regions_dir is not None else user_regions_dir()
    if base is None:
        raise RegionDataError("no regions folder is set (PHEV_REGIONS_DIR)")
    final, osm, tiles = _checked_inputs(name, base, replace, osm_path, dem_paths)
    say(f"reading roads from {osm.name}")
    graph = load_or_build_graph(osm, country=country)
    say(
        f"road graph: {graph.n_nodes} nodes, {graph.n_edges} edges (largest strongly connected component)"
    )

    import shutil  # (shutil, tempfile: only when adding or removing a region)
    import tempfile

    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".add-{name}-", dir=base))
    try:
        road_name = osm.name
        shutil.copyfile(osm, tmp / road_name)
        dem_file = _install_dem(tiles, tmp, graph, min_dem_share, say)
        attribution = _with_osm_notice(attribution)
        lines = [
            "# Registered by phev-planner regions add (gis.regions.add_region).",
            f"name = {_toml_value(name)}",
            f"description = {_toml_value(description or f'user region from {osm.name}')}",
            f"road_file = {_toml_value(road_name)}",
        ]
        if dem_file:
            lines += [
                f"dem_file = {_toml_value(dem_file)}",
                f"dem_sources = {_toml_value([p.name for p in tiles])}",
            ]
        if country:
            lines.append(f"country = {_toml_value(country)}")
        lines += [
            f"attribution = {_toml_value(attribution)}",
            f"licence = {_toml_value(licence or 'ODbL-1.0 (OpenStreetMap data); DEM: see its source')}",
            f"source = {_toml_value(', '.join([osm.name, *[p.name for p in tiles]]))}",
            f"created_at = {_toml_value(time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()))}",
        ]
        (tmp / "region.toml").write_text("\n".join(lines) + "\n", encoding="utf-8")
        region = region_from_toml(tmp / "region.toml", source="user")  # loads as registered
        if final.exists():
            shutil.rmtree(final)
        tmp.rename(final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    region = (
        load_region(name)
        if user_regions_dir() == base
        else region_from_toml(final / "region.toml", source="user")
    )
    from gis.basemap import basemap_gzip
    from gis.places import place_index
    from gis.tiles import region_tiles

    place_index(region)  # the place search, the labelled basemap and its vector tiles,
    basemap_gzip(region)  # built now and cached
    region_tiles(region)
    report = {
        "name": name,
        "folder": str(final),
        "road_file": road_name,
        "n_nodes": graph.n_nodes,
        "n_edges": graph.n_edges,
        "bounds_deg": list(region.bounds_deg),
        "dem": dem_coverage(region),
        "seconds": round(time.perf_counter() - t0, 2),
    }
    return region, report


def remove_region(name: str, regions_dir: str | Path | None = None) -> Path:
    """Delete a user region's folder; returns the folder removed.

    Raises
    ------
    RegionDataError  for a bundled region
    UnknownRegionError  if no user region has that name
    """
    base = Path(regions_dir) if regions_dir is not None else user_regions_dir()
    if name in list_bundled_regions():
        raise RegionDataError(f"{name!r} is a bundled region; only user regions can be removed")
    if base is None or not _NAME.fullmatch(name) or not (base / name / "region.toml").is_file():
        user = list_user_regions(base)
        raise UnknownRegionError(
            f"no user region {name!r}"
            + (f"; user regions: {', '.join(user)}" if user else "; there are no user regions")
        )
    import shutil

    folder = base / name
    shutil.rmtree(folder)
    for key in [k for k in _LOADED if k[0] == str(folder / "region.toml")]:
        del _LOADED[key]
    return folder


def regions_containing(points: Sequence[tuple[float, float]]) -> list[str]:
    """Return the names of the regions (bundled, then the user's) whose bounds hold every point.

    Parameters
    ----------
    points : sequence of (lat_deg, lon_deg)
        [deg]; an empty sequence is held by no region.
    """
    if not points:
        return []
    out = []
    for name in list_regions():
        try:
            region = load_region(name)
        except (OSError, ValueError):  # a broken user folder must not hide the others
            continue
        if all(region.contains(lat, lon) for lat, lon in points):
            out.append(name)
    return out


def other_region_hint(lat_deg: float, lon_deg: float, current: str) -> str:
    """Return "; it lies in region 'x': choose that region" for a point outside ``current``, or ""."""
    try:
        names = [n for n in regions_containing([(lat_deg, lon_deg)]) if n != current]
    except Exception:  # noqa: BLE001  (a hint must never replace the error it decorates)
        return ""
    if not names:
        return ""
    listed = " or ".join(repr(n) for n in names)
    return f"; it lies in region {listed}: choose that region (or give no region)"


def region_for_points(points: Sequence[tuple[float, float]], default: str = "columbus") -> str:
    """Return the first region holding every point (:func:`regions_containing`), else ``default``.

    With ``default`` the route or plan then fails with the usual outside-region message,
    which names the region each point lies in.
    """
    names = regions_containing(points)
    return names[0] if names else default


def _register_outside_hint() -> None:
    """Let :func:`gis.routing.snap_point` name the region a point outside its own lies in.

    routing sits below regions (it never imports this module at run time), so the hint is
    handed down here instead of imported up there.
    """
    from gis import routing

    routing.OUTSIDE_REGION_HINT = other_region_hint


_register_outside_hint()
