"""Regions: a road graph + an optional DEM + attribution, described by a ``region.toml``.

Bundled regions live in ``gis/data/regions/<name>/region.toml``::

    name = "portland"
    road_file = "portland-central-filtered.osm.pbf"   # .osm.pbf, .osm or .osm.gz
    dem_file = "portland-ned.tif"                      # optional (GeoTIFF, .hgt, .hgt.zip)
    country = "US"                                     # ISO code for default speed limits
    attribution = "© OpenStreetMap contributors; ..."
    licence = "ODbL-1.0 ..."
    bounds_deg = [min_lon, min_lat, max_lon, max_lat]  # optional; default: the road graph's

Graphs are built once per source file and cached on disk (:mod:`gis.cache`); loaded regions
are also kept in-process, so :func:`load_region` is cheap after the first call.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gis.cache import load_or_build_graph
from gis.dem import Dem
from gis.errors import RegionDataError, UnknownRegionError
from gis.graph import RoadGraph

REGIONS_DIR = Path(__file__).resolve().parent / "data" / "regions"
OSM_ATTRIBUTION = "© OpenStreetMap contributors"

_LOADED: dict[str, Region] = {}


@dataclass(frozen=True, eq=False)
class Region:
    """A routable area.

    Attributes
    ----------
    name : str
    bounds_deg : tuple  ``(min_lon, min_lat, max_lon, max_lat)`` [deg]
    attribution : str  must travel with every result ("© OpenStreetMap contributors" ...)
    has_dem : bool
    dem_path : Path or None
    country : str or None  ISO code used for default speed limits
    graph : RoadGraph
    licence : str
    road_path : Path
    dem : Dem or None
    description : str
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
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __repr__(self) -> str:
        return (f"Region({self.name!r}, nodes={self.graph.n_nodes}, edges={self.graph.n_edges}, "
                f"dem={self.dem_path.name if self.dem_path else None})")

    def edge_cost(self, key: Hashable, compute: Callable[[], np.ndarray]) -> np.ndarray:
        """A caller's cost per directed edge, computed once per region and ``key``.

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
                raise ValueError(f"edge cost {key!r}: shape {cost.shape}, need ({self.graph.n_edges},) "
                                 f"(one per directed edge of region {self.name!r})")
            if not np.all(np.isfinite(cost)) or np.any(cost < 0):
                raise ValueError(f"edge cost {key!r}: every entry must be finite and >= 0")
            cost.flags.writeable = False
            self._cache[slot] = cost
        return self._cache[slot]

    def contains(self, lat_deg: float, lon_deg: float) -> bool:
        lo0, la0, lo1, la1 = self.bounds_deg
        return lo0 <= lon_deg <= lo1 and la0 <= lat_deg <= la1

    def summary(self) -> dict:
        """Plain-data description (for listings and API responses)."""
        return {"name": self.name, "description": self.description,
                "bounds_deg": list(self.bounds_deg), "attribution": self.attribution,
                "licence": self.licence, "has_dem": self.has_dem,
                "dem_file": self.dem_path.name if self.dem_path else None,
                "country": self.country, "n_nodes": self.graph.n_nodes,
                "n_edges": self.graph.n_edges, "nodes_dropped": self.graph.nodes_dropped}


def list_regions() -> list[str]:
    """Names of the bundled regions, sorted."""
    return sorted(p.parent.name for p in REGIONS_DIR.glob("*/region.toml"))


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise RegionDataError(f"malformed {path}: {exc}") from exc


_KEYS = {"name", "description", "road_file", "dem_file", "country", "attribution", "licence",
         "bounds_deg", "source"}


def region_from_toml(path: str | Path, use_cache: bool = True) -> Region:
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
    return region_from_paths(
        base / spec["road_file"], dem_path=dem, name=spec.get("name", base.name),
        attribution=spec.get("attribution", OSM_ATTRIBUTION), country=spec.get("country"),
        licence=spec.get("licence", ""), description=spec.get("description", ""),
        bounds_deg=tuple(spec["bounds_deg"]) if "bounds_deg" in spec else None,
        use_cache=use_cache)


def load_region(name: str) -> Region:
    """A bundled region by name (built or loaded from the disk cache once per process).

    Raises
    ------
    UnknownRegionError
        If ``name`` is not bundled; the message lists the known names.
    """
    if name in _LOADED:
        return _LOADED[name]
    toml_path = REGIONS_DIR / name / "region.toml"
    if "/" in name or not toml_path.is_file():
        raise UnknownRegionError(
            f"unknown region {name!r}; bundled regions: {', '.join(list_regions())}")
    region = region_from_toml(toml_path)
    _LOADED[name] = region
    return region


def region_from_paths(osm_path, dem_path=None, name: str = "custom",
                      attribution: str = OSM_ATTRIBUTION, country: str | None = None,
                      licence: str = "ODbL-1.0 (OpenStreetMap data)", description: str = "",
                      bounds_deg: tuple | None = None, use_cache: bool = True) -> Region:
    """A region from a user's OSM file and optional DEM.

    Parameters
    ----------
    osm_path : str or Path  ``.osm.pbf``, ``.osm`` or ``.osm.gz``.
    dem_path : str or Path, optional  GeoTIFF / ``.hgt`` / ``.hgt.zip`` in any CRS.
    name, attribution, licence, description : str
    country : str, optional  ISO code for default speed limits (``"US"``: mph table).
    bounds_deg : tuple, optional  defaults to the road graph's extent.
    use_cache : bool, default True  use the on-disk graph cache.
    """
    osm_path = Path(osm_path)
    if not osm_path.is_file():
        raise RegionDataError(f"road file not found: {osm_path}")
    graph = load_or_build_graph(osm_path, country=country, use_cache=use_cache)
    dem = Dem(dem_path) if dem_path is not None else None
    bounds = (tuple(float(b) for b in bounds_deg) if bounds_deg else graph.bounds_deg())
    assert len(bounds) == 4
    bounds4 = (bounds[0], bounds[1], bounds[2], bounds[3])
    if OSM_ATTRIBUTION not in attribution:
        attribution = f"{OSM_ATTRIBUTION}; {attribution}"
    return Region(name=name, bounds_deg=bounds4, attribution=attribution,
                  has_dem=dem is not None, dem_path=Path(dem_path) if dem_path else None,
                  country=country, graph=graph, licence=licence, road_path=osm_path, dem=dem,
                  description=description)
