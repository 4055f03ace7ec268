"""The labelled basemap of a region, from its own OpenStreetMap data: road names, water, parks, outline.

:mod:`gis.roadmap` draws the roads by class; this module adds what a person needs to tell
where they are (issue #26):

* ``label`` features: the named roads of the graph, one MultiLineString per road group and
  name (edges of one name merged end to end, simplified like the road map), for a map page to
  write the name along the road;
* ``water`` and ``park`` features: areas (closed ways and multipolygon relations) tagged
  ``natural=water``, ``waterway=riverbank``, ``landuse=reservoir|basin`` and
  ``leisure=park|nature_reserve|garden``, ``landuse=recreation_ground|grass|forest``,
  ``natural=wood``, ``boundary=national_park``, and named ``waterway=river|canal`` lines, where
  the extract has them (a roads-only extract has none);
* one ``outline`` feature: the rectangle ``bounds_deg`` in which a plan's points may lie.

Built once per road file and cached on disk beside the graph (:func:`gis.cache.save_arrays`,
key ``basemap-v3``, the gzip-compressed GeoJSON as bytes), so it is ready when a region is
added and after a restart.

The same features are cut into vector tiles by :mod:`gis.tiles` for the page's MapLibre
map; this GeoJSON document (Columbus: about 0.4 MB gzip) is what the page draws with Leaflet,
labels on a canvas, where the browser has no WebGL.
"""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gis.roadmap import COORD_DIGITS, M_PER_DEG, ROAD_GROUPS, _group_codes

if TYPE_CHECKING:
    from gis.graph import RoadGraph
    from gis.regions import Region

BASEMAP_VERSION = 3  # 3: unsorted files sorted before the area assembly
#: Douglas-Peucker tolerance of label lines and areas [m].
TOLERANCE_M = 5.0
#: Areas smaller than this [m^2] are left out (a pond in a back yard).
MIN_AREA_M2 = 2000.0
_WATER = {
    ("natural", "water"),
    ("waterway", "riverbank"),
    ("landuse", "reservoir"),
    ("landuse", "basin"),
}
_PARK = {
    ("leisure", "park"),
    ("leisure", "nature_reserve"),
    ("leisure", "garden"),
    ("leisure", "golf_course"),
    ("landuse", "recreation_ground"),
    ("landuse", "grass"),
    ("landuse", "forest"),
    ("natural", "wood"),
    ("boundary", "national_park"),
}
_RIVER = {("waterway", "river"), ("waterway", "canal")}


def _frame(graph: RoadGraph) -> tuple[float, float, float]:
    lon0, lat0, lon1, lat1 = graph.bounds_deg()
    clon, clat = 0.5 * (lon0 + lon1), 0.5 * (lat0 + lat1)
    return clon, clat, math.cos(math.radians(clat)) * M_PER_DEG


def _to_lonlat(xy: np.ndarray, frame: tuple[float, float, float]) -> np.ndarray:
    clon, clat, kx = frame
    return np.column_stack(
        [
            np.round(xy[:, 0] / kx + clon, COORD_DIGITS),
            np.round(xy[:, 1] / M_PER_DEG + clat, COORD_DIGITS),
        ]
    )


def _geojson(geom: Any, frame: tuple[float, float, float]) -> dict:
    """Shapely geometry in the local frame [m] -> GeoJSON geometry in lon/lat [deg]."""
    import shapely

    def ring(coords: Any) -> list:
        return _to_lonlat(np.asarray(coords), frame).tolist()

    kind = geom.geom_type
    if kind == "LineString":
        return {"type": "LineString", "coordinates": ring(geom.coords)}
    if kind == "MultiLineString":
        return {"type": "MultiLineString", "coordinates": [ring(g.coords) for g in geom.geoms]}
    polys = [geom] if kind == "Polygon" else list(shapely.get_parts(geom))
    return {
        "type": "MultiPolygon",
        "coordinates": [
            [ring(p.exterior.coords)] + [ring(i.coords) for i in p.interiors] for p in polys
        ],
    }


def label_features(graph: RoadGraph, tolerance_m: float = TOLERANCE_M) -> list[dict]:
    """Named roads, one feature per road group and name (properties ``layer``, ``group``, ``name``).

    A road without a name but with a ``ref`` ("I 70") is labelled with the ref.
    """
    import shapely

    frame = _frame(graph)
    clon, clat, kx = frame
    m = graph.n_edges
    edge = np.arange(m)
    counts = np.diff(graph.geom_offsets)
    label = np.where(graph.edge_name > 0, graph.edge_name, graph.edge_ref)
    keep = ((graph.edge_twin < 0) | (edge < graph.edge_twin)) & (label > 0) & (counts >= 2)
    owner = np.repeat(edge, counts)
    out: list[dict] = []
    for group in ROAD_GROUPS:
        sel = keep & np.isin(graph.edge_highway, _group_codes([group]))
        if not sel.any():
            continue
        vert = sel[owner]
        x = (graph.geom_lon_deg[vert] - clon) * kx
        y = (graph.geom_lat_deg[vert] - clat) * M_PER_DEG
        edges_kept, dense = np.unique(owner[vert], return_inverse=True)
        lines = shapely.linestrings(np.column_stack([x, y]), indices=dense)
        codes, by_name = np.unique(label[edges_kept], return_inverse=True)
        order = np.argsort(by_name, kind="stable")  # shapely wants the indices sorted
        multis = shapely.multilinestrings(lines[order], indices=by_name[order])
        merged = shapely.line_merge(multis)
        if tolerance_m > 0:
            merged = shapely.simplify(merged, tolerance_m, preserve_topology=False)
        for code, geom in zip(codes, merged, strict=True):
            if geom is None or geom.is_empty:
                continue
            out.append(
                {
                    "type": "Feature",
                    "properties": {
                        "layer": "label",
                        "group": group,
                        "name": str(graph.strings[code]),
                    },
                    "geometry": _geojson(geom, frame),
                }
            )
    return out


def read_areas(path: str | Path) -> list[tuple[str, str, bytes]]:
    """Water and park areas and named river lines of an OSM file: ``(layer, name, wkb)``.

    Geometries are WKB in lon/lat [deg], from pyosmium's area assembly (closed ways and
    multipolygon relations). The assembly needs the file sorted by type and id (libosmium
    stops with "Way IDs out of order" otherwise, as on the bundled Columbus extract): an
    unsorted file is sorted first (:func:`sort_osm`, into a temporary file) and assembled
    again. Only a file that still cannot be assembled is read for its closed ways alone.
    """
    import tempfile

    try:
        return _read(path, areas=True)
    except RuntimeError as exc:
        if "out of order" not in str(exc):
            raise
    with tempfile.TemporaryDirectory(prefix="phev-osm-sort-") as tmp:
        ordered = sort_osm(path, Path(tmp) / "sorted.osm.pbf")
        try:
            return _read(ordered, areas=True)
        except RuntimeError:
            return _read(path, areas=False)


def sort_osm(path: str | Path, out: str | Path) -> Path:
    """Write the OSM file ``path`` sorted (nodes, ways, relations, each by id) to ``out``.

    pyosmium's :class:`osmium.MergeInputReader` reads the file into memory and hands its
    objects on in order (as ``osmium sort`` does); duplicates are dropped (``simplify``).
    Columbus (110,560 nodes, 15,503 ways): about 5 s on a loaded machine.
    """
    import osmium

    reader = osmium.MergeInputReader()
    reader.add_file(str(path))
    writer = osmium.WriteHandler(str(out))
    try:
        reader.apply(writer, simplify=True)
    finally:
        writer.close()
    return Path(out)


def _layer(tags: Any) -> str:
    for layer, kinds in (("water", _WATER), ("park", _PARK), ("river", _RIVER)):
        if any(tags.get(k) == v for k, v in kinds):
            return layer
    return ""


def _read(path: str | Path, areas: bool) -> list[tuple[str, str, bytes]]:
    import osmium
    import shapely

    wkb = osmium.geom.WKBFactory()
    out: list[tuple[str, str, bytes]] = []
    fp = osmium.FileProcessor(str(path))
    fp = fp.with_areas() if areas else fp.with_locations()
    objects: Any = fp  # pyosmium yields nodes, ways, areas: read as such by their is_*()
    for obj in objects:
        if not (obj.is_area() or obj.is_way()):
            continue
        layer = _layer(obj.tags)
        name = obj.tags.get("name") or ""
        if not layer or (obj.is_area() and layer == "river"):
            continue
        try:
            if obj.is_area():
                geom = wkb.create_multipolygon(obj)
            elif layer == "river":
                geom = wkb.create_linestring(obj)
            elif not areas and obj.is_closed() and len(obj.nodes) >= 4:
                ring = [(n.location.lon, n.location.lat) for n in obj.nodes]
                geom = shapely.to_wkb(shapely.Polygon(ring))
            else:
                continue
        except (RuntimeError, osmium.InvalidLocationError, ValueError):
            continue  # a broken ring or a node outside the extract: leave it out
        out.append((layer, name, bytes.fromhex(geom) if isinstance(geom, str) else geom))
    return out


def area_features(
    graph: RoadGraph, road_path: str | Path, tolerance_m: float = TOLERANCE_M
) -> list[dict]:
    """Water, park and river features of the OSM file within the graph's bounds."""
    import shapely

    frame = _frame(graph)
    clon, clat, kx = frame
    box = shapely.box(*graph.bounds_deg())
    out: list[dict] = []
    for layer, name, raw in read_areas(road_path):
        geom = shapely.from_wkb(raw)
        if not geom.intersects(box):
            continue
        geom = shapely.transform(
            geom, lambda c: np.column_stack([(c[:, 0] - clon) * kx, (c[:, 1] - clat) * M_PER_DEG])
        )
        if layer != "river" and geom.area < MIN_AREA_M2:
            continue
        geom = shapely.simplify(geom, tolerance_m, preserve_topology=True)
        if geom.is_empty:
            continue
        out.append(
            {
                "type": "Feature",
                "properties": {"layer": "water" if layer == "river" else layer, "name": name},
                "geometry": _geojson(geom, frame),
            }
        )
    # parks first, water on top, as a map draws them
    out.sort(key=lambda f: f["properties"]["layer"] != "park")
    return out


def outline_feature(bounds_deg: tuple[float, float, float, float]) -> dict:
    """Return the rectangle a plan's points must lie in, as a GeoJSON Polygon feature."""
    lo0, la0, lo1, la1 = (float(b) for b in bounds_deg)
    ring = [[lo0, la0], [lo1, la0], [lo1, la1], [lo0, la1], [lo0, la0]]
    return {
        "type": "Feature",
        "properties": {"layer": "outline", "name": ""},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


#: Cell size of :func:`busiest_point` [m].
BUSY_CELL_M = 800.0


def busiest_point(graph: RoadGraph) -> list[float]:
    """Return ``[lon, lat]`` [deg] of the centre of the square with the most named road ends.

    Where a first view zoomed in on the region should look (a town, not the mountainside):
    the nodes of named edges binned into :data:`BUSY_CELL_M` squares of the local frame.
    """
    clon, clat, kx = _frame(graph)
    named = graph.edge_name > 0
    nodes = np.unique(np.concatenate([graph.edge_u[named], graph.edge_v[named]]))
    if nodes.size == 0:
        nodes = np.arange(graph.n_nodes)
    if nodes.size == 0:
        return [clon, clat]
    ix = np.floor((graph.node_lon_deg[nodes] - clon) * kx / BUSY_CELL_M).astype(np.int64)
    iy = np.floor((graph.node_lat_deg[nodes] - clat) * M_PER_DEG / BUSY_CELL_M).astype(np.int64)
    cells, counts = np.unique(np.column_stack([ix, iy]), axis=0, return_counts=True)
    bx, by = cells[np.argmax(counts)]
    return [
        round(float(clon + (bx + 0.5) * BUSY_CELL_M / kx), COORD_DIGITS),
        round(float(clat + (by + 0.5) * BUSY_CELL_M / M_PER_DEG), COORD_DIGITS),
    ]


def build_basemap(
    graph: RoadGraph,
    bounds_deg: tuple[float, float, float, float],
    attribution: str,
    road_path: str | Path | None = None,
) -> dict:
    """Return the basemap as an RFC 7946 FeatureCollection (layers in the module docstring)."""
    features = area_features(graph, road_path) if road_path is not None else []
    features += label_features(graph)
    features.append(outline_feature(bounds_deg))
    counts: dict[str, int] = {}
    for f in features:
        counts[f["properties"]["layer"]] = counts.get(f["properties"]["layer"], 0) + 1
    return {
        "type": "FeatureCollection",
        "bbox": list(bounds_deg),
        "features": features,
        "properties": {
            "attribution": attribution,
            "tolerance_m": TOLERANCE_M,
            "layers": counts,
            "centre_deg": busiest_point(graph),
        },
    }


def basemap_gzip(region: Region) -> bytes:
    """Return the region's basemap as gzip-compressed GeoJSON: in-process, disk cache, or built."""
    from gis.cache import load_arrays, save_arrays

    slot = ("basemap", BASEMAP_VERSION)
    cached = region._cache.get(slot)
    if cached is not None:
        return cached
    key = f"basemap-v{BASEMAP_VERSION}"
    data = load_arrays(region.graph, key)
    if data is not None and "gzip" in data:
        packed = bytes(np.asarray(data["gzip"]).tobytes())
    else:
        gj = build_basemap(region.graph, region.bounds_deg, region.attribution, region.road_path)
        packed = gzip.compress(
            json.dumps(gj, separators=(",", ":"), ensure_ascii=False).encode(), 6
        )
        save_arrays(region.graph, key, {"gzip": np.frombuffer(packed, dtype=np.uint8)})
    region._cache[slot] = packed
    return packed
