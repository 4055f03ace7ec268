"""Vector tiles of a region's basemap: Mapbox Vector Tiles 2.1 cut from its own OpenStreetMap data.

What the plan page's MapLibre map draws (issue #26): the roads by class, their names along
them, water, parks and the region's outline, as tiles ``{z}/{x}/{y}`` of the Web Mercator
grid (EPSG:3857, the XYZ scheme: y counted from the north), zooms :data:`MIN_ZOOM` to
:data:`MAX_ZOOM` (a map shows deeper zooms by scaling the deepest tiles).

Layers, each feature with the properties shown:

=========  ======================================  ==================================
layer      what                                    properties
=========  ======================================  ==================================
roads      each road class's lines in the tile     ``class`` (major … service)
names      a named road's lines (for its label)    ``class``, ``name``
water      water areas                             ``name``
waterway   named rivers and canals (lines)         ``name``
park       parks, woods, grass                     ``name``
outline    the rectangle a plan's points lie in    (none)
=========  ======================================  ==================================

The sources are :func:`gis.roadmap.road_lines` (5 m Douglas-Peucker) and the basemap's
features (:func:`gis.basemap.build_basemap`). Each zoom projects them to its pixel grid
(:data:`EXTENT` units a tile), simplifies them by half a unit, and clips them per tile with
a :data:`BUFFER` margin, so lines and areas run on across tile edges without seams.

Encoding, by the MVT 2.1 specification (github.com/mapbox/vector-tile-spec): a Tile holds
Layers (version 2, name, features, keys, string values, extent); a feature's geometry is
MoveTo / LineTo / ClosePath commands with zigzag-encoded deltas; an exterior ring has a
positive surveyor's-formula area in tile coordinates (y down), holes a negative one.

Built once per region (:func:`region_tiles`) and cached beside the graph
(:func:`gis.cache.save_arrays`, key ``tiles-v{TILES_VERSION}``): the tiles' ``z, x, y``
sorted, their offsets into one byte blob; a lookup is a binary search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from gis.pbf import field_bytes, field_varint, packed_uint32, zigzag

if TYPE_CHECKING:
    from gis.regions import Region

__all__ = [
    "EXTENT",
    "LAYERS",
    "MAX_ZOOM",
    "MIN_ZOOM",
    "TILES_VERSION",
    "Tileset",
    "build_tiles",
    "region_tiles",
    "tile_range",
]

TILES_VERSION = 1
EXTENT = 4096
#: Margin around a tile inside which features are kept [tile units].
BUFFER = 64
MIN_ZOOM = 9
MAX_ZOOM = 14
#: The lowest zoom at which a road class (and its names) is put into the tiles.
CLASS_MIN_ZOOM = {"major": MIN_ZOOM, "secondary": 11, "minor": 13, "service": 14}
#: The layers and their properties (TileJSON's ``vector_layers``).
LAYERS = {
    "roads": {"class": "String"},
    "names": {"class": "String", "name": "String"},
    "water": {"name": "String"},
    "waterway": {"name": "String"},
    "park": {"name": "String"},
    "outline": {},
}
#: Mercator's latitude limit [deg].
MAX_LAT_DEG = 85.0511287798


def mercator_unit(lon_deg: np.ndarray, lat_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Web Mercator in units of the world's width, x east from 180 W, y south from the top.

    x = (lon + 180) / 360, y = (1 - ln(tan(lat) + sec(lat)) / pi) / 2 (EPSG:3857 scaled
    to the unit square; Snyder 1987, Map Projections: A Working Manual, eq. 7-2).
    """
    lat = np.radians(np.clip(lat_deg, -MAX_LAT_DEG, MAX_LAT_DEG))
    x = (np.asarray(lon_deg, dtype=np.float64) + 180.0) / 360.0
    y = (1.0 - np.log(np.tan(lat) + 1.0 / np.cos(lat)) / math.pi) / 2.0
    return x, y


def tile_range(bounds_deg: tuple[float, float, float, float], z: int) -> tuple[int, int, int, int]:
    """Return ``(x0, y0, x1, y1)``, the inclusive tile columns and rows that cover the bounds."""
    lon0, lat0, lon1, lat1 = bounds_deg
    n = 1 << z
    (xa, xb), (ya, yb) = mercator_unit(np.array([lon0, lon1]), np.array([lat1, lat0]))
    clamp = lambda v: min(max(int(math.floor(v * n)), 0), n - 1)  # noqa: E731
    return clamp(xa), clamp(ya), clamp(xb), clamp(yb)


# ---- encoding ------------------------------------------------------------------------------

_MOVE_TO, _LINE_TO, _CLOSE = 1, 2, 7
_LINE, _POLYGON = 2, 3


def _command(cid: int, count: int) -> int:
    return (cid & 0x7) | (count << 3)


def _dedupe(pts: np.ndarray) -> np.ndarray:
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
    return pts[keep]


def _signed_area2(pts: np.ndarray) -> int:
    """Twice the surveyor's-formula area of a ring (not closed), in tile units."""
    x, y = pts[:, 0], pts[:, 1]
    return int(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _encode_geometry(parts: list[tuple[np.ndarray, int]], kind: int) -> list[int] | None:
    """Commands of a feature: ``parts`` are integer point arrays with their ring role.

    For lines the role is ignored; for polygons it is +1 for an exterior ring, -1 for a hole,
    and the ring is turned to have that sign of area (rounding may have flipped a tiny one).
    """
    out: list[int] = []
    cursor = np.zeros(2, dtype=np.int64)
    for pts, role in parts:
        if kind == _POLYGON:
            if len(pts) > 1 and np.all(pts[0] == pts[-1]):
                pts = pts[:-1]
            if len(pts) < 3:
                continue
            area = _signed_area2(pts)
            if area == 0:
                continue
            if (area > 0) != (role > 0):
                pts = pts[::-1]
        elif len(pts) < 2:
            continue
        deltas = np.diff(np.vstack([cursor, pts]), axis=0)
        cursor = pts[-1]
        zz = zigzag(deltas.ravel()).astype(np.int64).tolist()
        out.append(_command(_MOVE_TO, 1))
        out += zz[:2]
        out.append(_command(_LINE_TO, len(pts) - 1))
        out += zz[2:]
        if kind == _POLYGON:
            out.append(_command(_CLOSE, 1))
    return out or None


def _line_commands(geoms: np.ndarray, origin: tuple[int, int]) -> list[int] | None:
    """Commands of one line feature made of all the lines in ``geoms`` (vectorised).

    Each part is ``MoveTo(1) dx dy LineTo(n-1) dx dy ...``; the deltas run on from the last
    point of the previous part (the specification's cursor); points rounded to tile units,
    repeated points and parts shorter than two points dropped.
    """
    import shapely

    lines = shapely.get_parts(geoms[~shapely.is_empty(geoms)])
    lines = lines[shapely.get_type_id(lines) == 1]  # LineStrings (clipping may leave points)
    if lines.size == 0:
        return None
    xy, part = shapely.get_coordinates(lines, return_index=True)
    pts = np.rint(xy - origin).astype(np.int64)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = (part[1:] != part[:-1]) | np.any(pts[1:] != pts[:-1], axis=1)
    pts, part = pts[keep], part[keep]
    counts = np.bincount(part, minlength=lines.size)
    long_enough = counts >= 2
    sel = long_enough[part]
    pts, part = pts[sel], part[sel]
    if pts.size == 0:
        return None
    n = counts[long_enough]
    first = np.concatenate([[0], np.cumsum(n)[:-1]])
    k = np.arange(len(pts)) - np.repeat(first, n)  # index of each point in its part
    deltas = np.diff(np.vstack([[0, 0], pts]), axis=0)
    zz = zigzag(deltas)
    size = 2 * n + 2
    start = np.concatenate([[0], np.cumsum(size)[:-1]])
    out = np.empty(int(size.sum()), dtype=np.uint64)
    out[start] = _command(_MOVE_TO, 1)
    out[start + 3] = (_LINE_TO & 0x7) | ((n - 1) << 3)
    pos = np.repeat(start, n) + 2 + 2 * k - (k == 0)
    out[pos] = zz[:, 0]
    out[pos + 1] = zz[:, 1]
    return out.tolist()


class _Layer:
    """One layer of one tile being written: its keys, values and features."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.keys: dict[str, int] = {}
        self.values: dict[str, int] = {}
        self.features: list[bytes] = []

    def add(self, props: dict[str, str], kind: int, geometry: list[int]) -> None:
        tags: list[int] = []
        for k, v in props.items():
            tags += [
                self.keys.setdefault(k, len(self.keys)),
                self.values.setdefault(v, len(self.values)),
            ]
        body = b""
        if tags:
            body += packed_uint32(2, np.array(tags))
        body += field_varint(3, kind) + packed_uint32(4, np.array(geometry, dtype=np.uint64))
        self.features.append(body)

    def encode(self) -> bytes:
        body = field_varint(15, 2) + field_bytes(1, self.name.encode())
        for f in self.features:
            body += field_bytes(2, f)
        for k in self.keys:
            body += field_bytes(3, k.encode())
        for v in self.values:
            body += field_bytes(4, field_bytes(1, v.encode()))  # Value.string_value
        body += field_varint(5, EXTENT)
        return field_bytes(3, body)


# ---- cutting --------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Source:
    """Features of one layer: shapely geometries in Web Mercator unit coordinates."""

    layer: str
    props: list[dict[str, str]]
    geoms: np.ndarray  # of shapely geometries
    kind: int
    min_zoom: np.ndarray  # per feature


def _parts(geom: Any, kind: int) -> list[tuple[np.ndarray, int]]:
    import shapely

    out: list[tuple[np.ndarray, int]] = []
    for g in shapely.get_parts(geom):
        gt = g.geom_type
        if kind == _LINE and gt == "LineString":
            out.append((np.asarray(g.coords), 1))
        elif kind == _POLYGON and gt == "Polygon":
            out.append((np.asarray(g.exterior.coords), 1))
            out += [(np.asarray(r.coords), -1) for r in g.interiors]
        elif gt == "GeometryCollection":
            out += _parts(g, kind)
    return out


def build_tiles(
    sources: list[_Source],
    bounds_deg: tuple[float, float, float, float],
    min_zoom: int = MIN_ZOOM,
    max_zoom: int = MAX_ZOOM,
) -> dict[tuple[int, int, int], bytes]:
    """Cut the sources into tiles ``(z, x, y) -> MVT bytes`` over the bounds (empty tiles left out)."""
    import shapely

    tiles: dict[tuple[int, int, int], bytes] = {}
    for z in range(min_zoom, max_zoom + 1):
        scale = float(EXTENT * (1 << z))
        x0, y0, x1, y1 = tile_range(bounds_deg, z)
        prepared = []
        for src in sources:
            sel = src.min_zoom <= z
            if not sel.any():
                continue
            geoms = shapely.transform(src.geoms[sel], lambda c: c * scale)  # noqa: B023
            geoms = shapely.simplify(geoms, 0.5, preserve_topology=src.kind == _POLYGON)
            props = [p for p, s in zip(src.props, sel, strict=True) if s]
            prepared.append((src, geoms, props, shapely.STRtree(geoms)))
        for tx in range(x0, x1 + 1):
            for ty in range(y0, y1 + 1):
                data = _cut_tile(prepared, tx, ty)
                if data:
                    tiles[(z, tx, ty)] = data
    return tiles


def _cut_tile(prepared: list, tx: int, ty: int) -> bytes:
    """Return the MVT bytes of tile ``tx, ty`` of the prepared sources' zoom (``b""``: empty)."""
    import shapely

    rect = (
        tx * EXTENT - BUFFER,
        ty * EXTENT - BUFFER,
        (tx + 1) * EXTENT + BUFFER,
        (ty + 1) * EXTENT + BUFFER,
    )
    layers: list[bytes] = []
    for src, geoms, props, tree in prepared:
        idx = tree.query(shapely.box(*rect))
        if idx.size == 0:
            continue
        idx = np.sort(idx)
        clipped = shapely.clip_by_rect(geoms[idx], *rect)
        layer = _Layer(src.layer)
        # features with the same properties (one road class) become one feature
        groups: dict[tuple, list[int]] = {}
        for j, i in enumerate(idx):
            groups.setdefault(tuple(props[i].items()), []).append(j)
        for key, sel in groups.items():
            if src.kind == _LINE:
                cmds = _line_commands(clipped[sel], (tx * EXTENT, ty * EXTENT))
            else:
                parts = [
                    (
                        _dedupe(np.rint(p - (tx * EXTENT, ty * EXTENT)).astype(np.int64)),
                        r,
                    )
                    for g in clipped[sel]
                    if g is not None and not g.is_empty
                    for p, r in _parts(g, src.kind)
                ]
                cmds = _encode_geometry(parts, src.kind)
            if cmds is not None:
                layer.add(dict(key), src.kind, cmds)
        if layer.features:
            layers.append(layer.encode())
    return b"".join(layers)


def _mercator_geom(geom: Any) -> Any:
    import shapely

    return shapely.transform(geom, lambda c: np.column_stack(mercator_unit(c[:, 0], c[:, 1])))


def region_sources(region: Region) -> list[_Source]:
    """Return the tiles' layers from a region's road lines and basemap (module docstring)."""
    import gzip
    import json

    import shapely

    from gis.basemap import basemap_gzip
    from gis.roadmap import road_lines

    out: list[_Source] = []
    lines = road_lines(region.graph, tuple(CLASS_MIN_ZOOM), 5.0, None)
    geoms, props, mz = [], [], []
    for group, parts in lines.items():
        if not parts:
            continue
        coords = np.concatenate([np.asarray(p, dtype=np.float64) for p in parts])
        owner = np.repeat(np.arange(len(parts)), [len(p) for p in parts])
        geoms += list(shapely.linestrings(coords, indices=owner))
        props += [{"class": group}] * len(parts)
        mz += [CLASS_MIN_ZOOM[group]] * len(parts)
    out.append(_source("roads", geoms, props, _LINE, mz))
    gj = json.loads(gzip.decompress(basemap_gzip(region)))
    by_layer: dict[str, tuple[list, list, list]] = {}
    for f in gj["features"]:
        p = f["properties"]
        layer = {"label": "names"}.get(p["layer"], p["layer"])
        geom = shapely.geometry.shape(f["geometry"])
        if layer == "water" and "Line" in geom.geom_type:
            layer = "waterway"
        g, pr, z = by_layer.setdefault(layer, ([], [], []))
        g.append(geom)
        if layer == "names":
            pr.append({"class": p["group"], "name": p["name"]})
            z.append(CLASS_MIN_ZOOM[p["group"]])
        elif layer == "outline":
            pr.append({})
            z.append(MIN_ZOOM)
        else:
            pr.append({"name": p["name"]} if p.get("name") else {})
            z.append(MIN_ZOOM)
    for layer in ("park", "water", "waterway", "outline", "names"):
        if layer in by_layer:
            g, pr, z = by_layer[layer]
            kind = _POLYGON if layer in ("park", "water") else _LINE
            if layer == "outline":
                g = [shapely.boundary(x) for x in g]
            out.append(_source(layer, g, pr, kind, z))
    return out


def _source(layer: str, geoms: list, props: list, kind: int, min_zoom: list) -> _Source:
    arr = np.empty(len(geoms), dtype=object)
    arr[:] = geoms
    return _Source(layer, props, _mercator_geom(arr), kind, np.asarray(min_zoom, dtype=np.int64))


# ---- the cached tile set ----------------------------------------------------------------------


@dataclass(frozen=True)
class Tileset:
    """A region's tiles: ``key = (z << 48) | (x << 24) | y`` sorted, offsets into ``blob``."""

    keys: np.ndarray  # int64, sorted
    offsets: np.ndarray  # int64, len(keys) + 1
    blob: np.ndarray  # uint8
    bounds_deg: tuple[float, float, float, float]
    min_zoom: int = MIN_ZOOM
    max_zoom: int = MAX_ZOOM

    @staticmethod
    def key(z: int, x: int, y: int) -> int:
        """Return the sort key of tile ``z/x/y``."""
        return (z << 48) | (x << 24) | y

    def get(self, z: int, x: int, y: int) -> bytes:
        """Return the tile's MVT bytes; ``b""`` for a tile with nothing in it."""
        k = self.key(z, x, y)
        i = int(np.searchsorted(self.keys, k))
        if i >= self.keys.size or int(self.keys[i]) != k:
            return b""
        return bytes(self.blob[int(self.offsets[i]) : int(self.offsets[i + 1])])

    @property
    def n_bytes(self) -> int:
        """Bytes of all the tiles."""
        return int(self.blob.size)

    @classmethod
    def from_tiles(
        cls, tiles: dict[tuple[int, int, int], bytes], bounds_deg: tuple[float, float, float, float]
    ) -> Tileset:
        """Return the tile set of ``(z, x, y) -> bytes``."""
        items = sorted((cls.key(*zxy), data) for zxy, data in tiles.items())
        keys = np.array([k for k, _ in items], dtype=np.int64)
        sizes = np.array([len(d) for _, d in items], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        blob = np.frombuffer(b"".join(d for _, d in items), dtype=np.uint8)
        return cls(keys, offsets, blob, bounds_deg)


def region_tiles(region: Region) -> Tileset:
    """Return the region's tiles: in-process, from the disk cache, or cut now (and cached)."""
    from gis.cache import load_arrays, save_arrays

    slot = ("tiles", TILES_VERSION)
    cached = region._cache.get(slot)
    if cached is not None:
        return cached
    key = f"tiles-v{TILES_VERSION}-z{MIN_ZOOM}-{MAX_ZOOM}"
    data = load_arrays(region.graph, key)
    bounds = tuple(float(b) for b in region.bounds_deg)
    if data is not None and {"keys", "offsets", "blob"} <= set(data):
        ts = Tileset(data["keys"], data["offsets"], data["blob"], bounds)  # type: ignore[arg-type]
    else:
        tiles = build_tiles(region_sources(region), bounds)  # type: ignore[arg-type]
        ts = Tileset.from_tiles(tiles, bounds)  # type: ignore[arg-type]
        save_arrays(region.graph, key, {"keys": ts.keys, "offsets": ts.offsets, "blob": ts.blob})
    region._cache[slot] = ts
    return ts
