"""gis.geodesy against pyproj's Geod (Karney's exact geodesic on WGS84): the error its
docstring claims, on random pairs and on every segment of the bundled road graphs."""

from __future__ import annotations

import numpy as np
import pytest
from pyproj import Geod

from gis.geodesy import LocalProjection, distance_m

GEOD = Geod(ellps="WGS84")


@pytest.mark.parametrize("max_m, rel", [(1_000.0, 1e-8), (10_000.0, 1e-6)])
def test_distance_against_geod(max_m, rel):
    rng = np.random.default_rng(3)
    n = 20_000
    lat = rng.uniform(-70, 70, n)
    lon = rng.uniform(-180, 180, n)  # some pairs cross the ±180° meridian
    d = rng.uniform(1.0, max_m, n)
    lon2, lat2, _ = GEOD.fwd(lon, lat, rng.uniform(0, 360, n), d)
    ours = distance_m(lon, lat, lon2, lat2)
    assert np.max(np.abs(ours - d) / d) < rel


def test_road_segments_against_geod(columbus, andorra):
    for region in (columbus, andorra):
        g = region.graph
        lon, lat = g.geom_lon_deg, g.geom_lat_deg
        inner = np.ones(lon.shape[0] - 1, dtype=bool)
        inner[g.geom_offsets[1:-1] - 1] = False
        a, b = np.flatnonzero(inner), np.flatnonzero(inner) + 1
        ref = GEOD.inv(lon[a], lat[a], lon[b], lat[b])[2]
        ours = distance_m(lon[a], lat[a], lon[b], lat[b])
        ok = ref > 0
        assert np.max(np.abs(ours[ok] - ref[ok]) / ref[ok]) < 1e-6
        # edge lengths are sums of such segments
        seg = np.zeros(lon.shape[0] - 1)
        seg[a] = ref
        csum = np.concatenate([[0.0], np.cumsum(seg)])
        geod_len = csum[g.geom_offsets[1:] - 1] - csum[g.geom_offsets[:-1]]
        assert np.allclose(g.edge_length_m, geod_len, rtol=1e-6, atol=1e-6)


def test_local_projection_round_trip_and_scale():
    p = LocalProjection(-83.0, 40.0)
    lon = np.array([-83.1, -82.9, -83.0])
    lat = np.array([39.95, 40.05, 40.0])
    x, y = p.forward(lon, lat)
    lo, la = p.inverse(x, y)
    assert np.allclose(lo, lon, atol=1e-12) and np.allclose(la, lat, atol=1e-12)
    # within a city, planar distances are within 0.1 % of the geodesic (class docstring)
    d_plane = np.hypot(x[1] - x[0], y[1] - y[0])
    d_geod = GEOD.inv(lon[0], lat[0], lon[1], lat[1])[2]
    assert d_plane == pytest.approx(d_geod, rel=1e-3)
