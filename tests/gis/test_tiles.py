"""The region's vector tiles (gis.tiles) read back by a decoder written here from the MVT 2.1
specification (not gis.tiles' own code): Kinnear Road's tile holds Kinnear Road where the
graph has it, rings wind as the specification says, tiles overlap by their buffer only, and
Columbus's water and parks are in its tiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gis.tiles import BUFFER, EXTENT, MAX_ZOOM, MIN_ZOOM, region_tiles, tile_range


# ---- a small decoder, from the specification --------------------------------------------------
def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def _fields(buf: bytes):
    i = 0
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(buf, i)
            yield number, value
        elif wire == 2:
            n, i = _varint(buf, i)
            yield number, buf[i : i + n]
            i += n
        else:
            raise AssertionError(f"unexpected wire type {wire}")


def _packed(buf: bytes) -> list[int]:
    out, i = [], 0
    while i < len(buf):
        v, i = _varint(buf, i)
        out.append(v)
    return out


def _unzig(v: int) -> int:
    return (v >> 1) ^ -(v & 1)


def _geometry(cmds: list[int]) -> list[list[tuple[int, int]]]:
    parts: list[list[tuple[int, int]]] = []
    k = x = y = 0
    while k < len(cmds):
        cid, count = cmds[k] & 7, cmds[k] >> 3
        k += 1
        if cid == 7:  # ClosePath
            continue
        for _ in range(count):
            x += _unzig(cmds[k])
            y += _unzig(cmds[k + 1])
            k += 2
            if cid == 1:  # MoveTo starts a part
                parts.append([])
            parts[-1].append((x, y))
    return parts


def _feature(buf: bytes, keys: list[str], values: list[str]) -> dict:
    out: dict = {"props": {}, "type": None, "parts": []}
    for n, v in _fields(buf):
        if n == 2:
            t = _packed(v)
            out["props"] = {keys[t[k]]: values[t[k + 1]] for k in range(0, len(t), 2)}
        elif n == 3:
            out["type"] = v
        elif n == 4:
            out["parts"] = _geometry(_packed(v))
    return out


def decode(tile: bytes) -> dict[str, list[dict]]:
    """{layer: [{"props", "type", "parts": [[(x, y), ...], ...]}]} in tile units."""
    layers: dict[str, list[dict]] = {}
    for number, layer_buf in _fields(tile):
        assert number == 3
        fields = list(_fields(layer_buf))
        one = {n: v for n, v in fields if n in (1, 5, 15)}
        assert one[15] == 2 and one[5] == EXTENT
        keys = [v.decode() for n, v in fields if n == 3]
        values = [next(x for k, x in _fields(v) if k == 1).decode() for n, v in fields if n == 4]
        layers[one[1].decode()] = [_feature(v, keys, values) for n, v in fields if n == 2]
    return layers


def _to_lonlat(z: int, tx: int, ty: int, x: float, y: float) -> tuple[float, float]:
    """Tile units -> lon, lat [deg] (inverse Web Mercator, Snyder 1987 eq. 7-4)."""
    n = 1 << z
    gx, gy = (tx + x / EXTENT) / n, (ty + y / EXTENT) / n
    lon = gx * 360.0 - 180.0
    lat = math.degrees(math.atan(math.sinh(math.pi * (1.0 - 2.0 * gy))))
    return lon, lat


def _tile_of(lon: float, lat: float, z: int) -> tuple[int, int]:
    n = 1 << z
    x = (lon + 180.0) / 360.0 * n
    y = (1.0 - math.asinh(math.tan(math.radians(lat))) / math.pi) / 2.0 * n
    return int(x), int(y)


@pytest.fixture(scope="module")
def columbus_tiles(columbus):
    return region_tiles(columbus)


def test_kinnear_road_is_in_its_tile_where_the_graph_has_it(columbus, columbus_tiles):
    g = columbus.graph
    edges = [e for e in range(g.n_edges) if g.name_of(e) == "Kinnear Road"]
    idx = np.concatenate([np.arange(g.geom_offsets[e], g.geom_offsets[e + 1]) for e in edges])
    lat, lon = g.geom_lat_deg[idx], g.geom_lon_deg[idx]
    mid = len(idx) // 2
    z = MAX_ZOOM
    tx, ty = _tile_of(float(lon[mid]), float(lat[mid]), z)
    layers = decode(columbus_tiles.get(z, tx, ty))
    assert {"roads", "names"} <= set(layers)
    kinnear = [f for f in layers["names"] if f["props"].get("name") == "Kinnear Road"]
    assert len(kinnear) == 1 and kinnear[0]["type"] == 2
    assert kinnear[0]["props"]["class"] in ("secondary", "minor", "major")
    kx = 111_195.0 * math.cos(math.radians(40.0))
    # the decoded line lies on the road inside the tile: points every 1/20 of each decoded
    # segment are within the 5 m simplification and the rounding to a tile unit (0.46 m at
    # z14 here) of one of the graph's Kinnear Road segments (6 m allowed)
    pts = []
    for part in kinnear[0]["parts"]:
        for (xa, ya), (xb, yb) in zip(part[:-1], part[1:], strict=True):
            for t in np.linspace(0.0, 1.0, 21):
                x, y = xa + t * (xb - xa), ya + t * (yb - ya)
                if 0 <= x <= EXTENT and 0 <= y <= EXTENT:
                    pts.append(_to_lonlat(z, tx, ty, x, y))
    assert len(pts) >= 10
    xy = np.column_stack([lon * kx, lat * 111_195.0])
    starts = np.concatenate(
        [[0], np.cumsum([g.geom_offsets[e + 1] - g.geom_offsets[e] for e in edges])]
    )
    within = np.ones(len(xy) - 1, dtype=bool)  # segments inside an edge, not across two
    within[starts[1:-1] - 1] = False
    seg_a, seg_b = xy[:-1][within], xy[1:][within]
    for plon, plat in pts:
        p = np.array([plon * kx, plat * 111_195.0])
        ab = seg_b - seg_a
        t = np.clip(
            np.sum((p - seg_a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-9), 0, 1
        )
        d = np.min(np.hypot(*(seg_a + t[:, None] * ab - p).T))
        assert d < 6.0, (plon, plat, d)
    # a road class line passes there too
    assert any(f["props"]["class"] == kinnear[0]["props"]["class"] for f in layers["roads"])


def test_rings_wind_as_the_specification_says_and_water_and_parks_exist(columbus_tiles):
    ts = columbus_tiles
    seen = {"water": 0, "park": 0}
    for i in range(0, ts.keys.size, max(1, ts.keys.size // 200)):
        k = int(ts.keys[i])
        z, x, y = k >> 48, (k >> 24) & 0xFFFFFF, k & 0xFFFFFF
        for name, feats in decode(ts.get(z, x, y)).items():
            for f in feats:
                coords = [np.array(p, dtype=float) for p in f["parts"]]
                for c in coords:  # inside the tile and its buffer
                    assert c.min() >= -BUFFER - 1 and c.max() <= EXTENT + BUFFER + 1
                if name in seen:
                    assert f["type"] == 3
                    seen[name] += 1
                    # the first ring is exterior: positive surveyor's-formula area (y down)
                    c = coords[0]
                    area2 = np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])
                    assert area2 > 0
    assert seen["water"] > 0 and seen["park"] > 0, seen


def test_tiles_cover_the_region_at_every_zoom(columbus, columbus_tiles):
    ts = columbus_tiles
    zs = ts.keys >> 48
    assert zs.min() == MIN_ZOOM and zs.max() == MAX_ZOOM
    for z in range(MIN_ZOOM, MAX_ZOOM + 1):
        x0, y0, x1, y1 = tile_range(columbus.bounds_deg, z)
        xs = (ts.keys[zs == z] >> 24) & 0xFFFFFF
        ys = ts.keys[zs == z] & 0xFFFFFF
        assert xs.min() >= x0 and xs.max() <= x1 and ys.min() >= y0 and ys.max() <= y1
    # a tile far from the region is empty
    assert ts.get(MAX_ZOOM, 0, 0) == b""
