"""The labelled basemap (gis.basemap) against the graph it is drawn from: every named road
labelled, each label on its road, the outline the region's box, water and parks where the
extract has them."""

from __future__ import annotations

import math

import numpy as np

from gis.basemap import TOLERANCE_M, build_basemap, busiest_point, label_features


def _labels(graph) -> dict[str, list]:
    out: dict[str, list] = {}
    for f in label_features(graph):
        g = f["geometry"]
        parts = [g["coordinates"]] if g["type"] == "LineString" else g["coordinates"]
        out.setdefault(f["properties"]["name"], []).extend(parts)
    return out


def test_every_named_road_is_labelled(columbus):
    g = columbus.graph
    counts = np.diff(g.geom_offsets)
    expected = set()
    for e in range(g.n_edges):
        if counts[e] >= 2:
            name = g.name_of(e) or str(g.strings[g.edge_ref[e]])
            if name:
                expected.add(name)
    assert set(_labels(g)) == expected


def test_a_label_follows_its_road(columbus):
    g = columbus.graph
    edges = [e for e in range(g.n_edges) if g.name_of(e) == "Kinnear Road"]
    idx = np.concatenate([np.arange(g.geom_offsets[e], g.geom_offsets[e + 1]) for e in edges])
    lat, lon = g.geom_lat_deg[idx], g.geom_lon_deg[idx]
    kx = 111_195.0 * math.cos(math.radians(40.0))
    parts = _labels(g)["Kinnear Road"]
    assert sum(len(p) for p in parts) >= 2
    for part in parts:
        for x, y in part:  # Douglas-Peucker keeps original vertices (rounded to 1e-5 deg)
            d = np.min(np.hypot((lon - x) * kx, (lat - y) * 111_195.0))
            assert d < 1.0, (x, y, d)
    # simplified, not thinned away: the label spans the road's extent
    xs = [x for p in parts for x, _ in p]
    assert max(xs) - min(xs) > 0.9 * (lon.max() - lon.min()) - TOLERANCE_M / kx


def test_outline_water_and_parks(andorra, portland):
    gj = build_basemap(andorra.graph, andorra.bounds_deg, andorra.attribution, andorra.road_path)
    layers = gj["properties"]["layers"]
    assert layers["water"] > 0 and layers["park"] > 0 and layers["outline"] == 1
    outline = next(f for f in gj["features"] if f["properties"]["layer"] == "outline")
    ring = np.array(outline["geometry"]["coordinates"][0])
    lo0, la0, lo1, la1 = andorra.bounds_deg
    assert ring[:, 0].min() == lo0 and ring[:, 0].max() == lo1
    assert ring[:, 1].min() == la0 and ring[:, 1].max() == la1
    # every area lies at least partly inside the box
    for f in gj["features"]:
        if f["properties"]["layer"] in ("water", "park"):
            coords = (
                np.array([c for poly in f["geometry"]["coordinates"] for c in poly[0]])
                if f["geometry"]["type"] == "MultiPolygon"
                else np.array(f["geometry"]["coordinates"]).reshape(-1, 2)
            )
            assert coords[:, 0].max() >= lo0 and coords[:, 0].min() <= lo1
    # Portland's extract holds roads only: no areas, still labels and the outline
    gp = build_basemap(
        portland.graph, portland.bounds_deg, portland.attribution, portland.road_path
    )
    assert set(gp["properties"]["layers"]) == {"label", "outline"}


def test_busiest_point_is_where_named_roads_are(andorra):
    g = andorra.graph
    lon, lat = busiest_point(g)
    lo0, la0, lo1, la1 = g.bounds_deg()
    assert lo0 <= lon <= lo1 and la0 <= lat <= la1
    # brute force: named road nodes within 400 m of it outnumber those around the box's centre
    named = np.unique(np.concatenate([g.edge_u[g.edge_name > 0], g.edge_v[g.edge_name > 0]]))
    kx = 111_195.0 * math.cos(math.radians(lat))

    def near(x, y):
        d = np.hypot((g.node_lon_deg[named] - x) * kx, (g.node_lat_deg[named] - y) * 111_195.0)
        return int(np.count_nonzero(d < 400))

    assert near(lon, lat) > near(0.5 * (lo0 + lo1), 0.5 * (la0 + la1))


def _unsorted_lake_osm(path) -> None:
    """A lake with an island as a multipolygon relation, its ways and nodes out of id order
    (as in the bundled Columbus extract), in OSM XML."""
    outer = [(1, 0.0, 0.0), (2, 0.0, 0.01), (3, 0.01, 0.01), (4, 0.01, 0.0)]
    inner = [(5, 0.004, 0.004), (6, 0.004, 0.006), (7, 0.006, 0.006), (8, 0.006, 0.004)]
    nodes = "".join(
        f'<node id="{i}" version="1" lat="{40 + la}" lon="{-83 + lo}"/>'
        for i, lo, la in reversed(outer + inner)
    )
    ways = (
        '<way id="30" version="1"><nd ref="5"/><nd ref="6"/><nd ref="7"/><nd ref="8"/>'
        '<nd ref="5"/></way>'
        '<way id="20" version="1"><nd ref="3"/><nd ref="4"/><nd ref="1"/></way>'
        '<way id="10" version="1"><nd ref="1"/><nd ref="2"/><nd ref="3"/></way>'
    )
    rel = (
        '<relation id="7" version="1"><member type="way" ref="20" role="outer"/>'
        '<member type="way" ref="10" role="outer"/><member type="way" ref="30" role="inner"/>'
        '<tag k="type" v="multipolygon"/><tag k="natural" v="water"/>'
        '<tag k="name" v="Test Lake"/></relation>'
    )
    path.write_text(
        f'<?xml version="1.0" encoding="UTF-8"?><osm version="0.6">{nodes}{ways}{rel}</osm>'
    )


def test_multipolygons_of_an_unsorted_file_are_assembled(tmp_path):
    import pytest
    import shapely

    from gis.basemap import _read, read_areas

    path = tmp_path / "lake.osm"
    _unsorted_lake_osm(path)
    with pytest.raises(RuntimeError, match="out of order"):
        _read(path, areas=True)  # what the region build met on Columbus
    areas = read_areas(path)
    lakes = [shapely.from_wkb(w) for layer, name, w in areas if name == "Test Lake"]
    assert [layer for layer, name, _ in areas] == ["water"] and len(lakes) == 1
    poly = lakes[0].geoms[0]
    assert len(poly.interiors) == 1  # the island is a hole
    # area in deg^2: the 0.01 x 0.01 square less the 0.002 x 0.002 island
    assert abs(lakes[0].area - (0.01**2 - 0.002**2)) < 1e-12


def test_columbus_has_its_lakes_and_parks(columbus):
    """Named water and parks of the Columbus extract (OSM closed ways: Mirror Lake on the Ohio
    State campus, Schiller Park in German Village, the Scioto River's banks). Its 25
    multipolygon relations are strays whose member ways are not in the extract, so sorting
    the file lets the assembly run but adds no area there."""
    gj = build_basemap(
        columbus.graph, columbus.bounds_deg, columbus.attribution, columbus.road_path
    )
    named = {(f["properties"]["layer"], f["properties"]["name"]) for f in gj["features"]}
    assert ("water", "Mirror Lake") in named
    assert ("park", "Schiller Park") in named
    assert ("water", "Scioto River") in named
    mirror = next(f for f in gj["features"] if f["properties"]["name"] == "Mirror Lake")
    lon, lat = np.array(mirror["geometry"]["coordinates"][0][0]).mean(axis=0)
    # Mirror Lake lies on the Ohio State campus, at 39 deg 59' 55" N, 83 deg 0' 52" W
    assert abs(lat - 39.9986) < 0.002 and abs(lon + 83.0144) < 0.002, (lat, lon)
