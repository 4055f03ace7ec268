"""The :class:`Route` a search ends in, and its assembly: polyline, itinerary and ETA.

Split out of :mod:`gis.routing` (issue #22 item 5: no file over 800 lines); the names are
re-exported there. :func:`assemble` builds a :class:`Route` along a searched path of edges,
with the arrays from one compiled pass (:func:`gis._route_kernel.assemble_arrays`) once the
process searches compiled, else with NumPy calls (:func:`_assemble_numpy`, the reference);
both give the same route (``tests/gis/test_routing.py``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from gis.geodesy import polyline_cumulative_m
from gis.graph import HIGHWAY_CLASSES, RoadGraph
from gis.snapping import Snap

if TYPE_CHECKING:
    from gis.regions import Region

__all__ = ["Route", "assemble", "arc_delay_of", "cruise_s_of", "warm_up_assemble"]


@dataclass(frozen=True, eq=False)
class Route:
    """A route on a region's road graph.

    Attributes
    ----------
    node_ids : int64 (k+1,)  graph nodes at the ends of the k edges, in order. The origin
        lies on the first edge at ``start_fraction``, the destination on the last edge at
        ``end_fraction`` (both 0/1 when they fall on nodes).
    edge_ids : int64 (k,)  directed edges, in order.
    lon_deg, lat_deg : float64  [deg] the polyline from snapped origin to snapped destination.
    length_m : float  [m]
    time_s : float  [s] expected travel time (ETA) by :mod:`gis.traveltime`: cruise, turns,
        signals and stops, the start from rest and the stop at the end.
    cost : str  ``"distance"``, ``"time"`` or ``"custom"``.
    itinerary : list of dict  ``{"name", "ref", "length_m"}`` per run of the same road.
    attribution : str
    total_cost : float  the minimised cost in its own unit (m, s, or the caller's).
    edge_start_m : float64 (k+1,)  [m] position along the route where each edge starts (the
        last entry is ``length_m``).
    vertex_distance_m : float64  [m] cumulative distance of each polyline vertex (computed on
        first access: a route whose profile is never taken does not pay for it).
    start_fraction, end_fraction : float
    origin_snap_m, destination_snap_m : float  [m] snap distances.
    region_name : str
    free_flow_time_s : float  [s] length over the posted limits, with no delay at all.
    """

    node_ids: np.ndarray
    edge_ids: np.ndarray
    lon_deg: np.ndarray
    lat_deg: np.ndarray
    length_m: float
    time_s: float
    cost: str
    itinerary: list
    attribution: str
    total_cost: float = 0.0
    edge_start_m: np.ndarray = field(default_factory=lambda: np.zeros(1))
    start_fraction: float = 0.0
    end_fraction: float = 1.0
    origin_snap_m: float = 0.0
    destination_snap_m: float = 0.0
    region_name: str = ""
    free_flow_time_s: float = 0.0

    @functools.cached_property
    def vertex_distance_m(self) -> np.ndarray:
        """Return the cumulative distance [m] of each polyline vertex (computed once)."""
        return polyline_cumulative_m(self.lon_deg, self.lat_deg)

    def to_geojson(self) -> dict:
        """Return an RFC 7946 Feature: a WGS84 lon/lat LineString with the route's properties."""
        coords = [
            [round(x, 7), round(y, 7)]
            for x, y in zip(self.lon_deg.tolist(), self.lat_deg.tolist(), strict=True)
        ]
        return {
            "type": "Feature",
            "bbox": [
                min(c[0] for c in coords),
                min(c[1] for c in coords),
                max(c[0] for c in coords),
                max(c[1] for c in coords),
            ],
            "geometry": {"type": "LineString", "coordinates": coords},
            "properties": {
                "region": self.region_name,
                "cost": self.cost,
                "length_m": self.length_m,
                "time_s": self.time_s,
                "free_flow_time_s": self.free_flow_time_s,
                "total_cost": self.total_cost,
                "origin_snap_m": self.origin_snap_m,
                "destination_snap_m": self.destination_snap_m,
                "itinerary": self.itinerary,
                "attribution": self.attribution,
            },
        }

    def summary(self) -> dict:
        """JSON-ready dict (no polyline)."""
        return {
            "region": self.region_name,
            "cost": self.cost,
            "length_m": self.length_m,
            "time_s": self.time_s,
            "total_cost": self.total_cost,
            "free_flow_time_s": self.free_flow_time_s,
            "n_edges": int(self.edge_ids.shape[0]),
            "itinerary": self.itinerary,
            "origin_snap_m": self.origin_snap_m,
            "destination_snap_m": self.destination_snap_m,
            "attribution": self.attribution,
        }


def cruise_s_of(region: Region) -> np.ndarray:
    """Per-edge time [s] at cruise speed with curve losses (cached per region)."""
    c = region._cache.get("cruise_s")
    if c is None:
        from gis.traveltime import edge_time_s as _edge_time_s

        c = region._cache["cruise_s"] = _edge_time_s(region.graph, with_curves=True)
    return c


def arc_delay_of(region: Region) -> np.ndarray:
    """Per-turn delay [s] of the turn-expanded graph (cached per region)."""
    d = region._cache.get("arc_delay")
    if d is None:
        from gis.traveltime import arc_delay_s

        d = region._cache["arc_delay"] = arc_delay_s(region.graph)
    return d


def _edge_piece(graph: RoadGraph, e: int, f0: float, f1: float) -> tuple[np.ndarray, np.ndarray]:
    """Polyline of edge ``e`` from fraction ``f0`` to ``f1`` of its length."""
    lon, lat = graph.edge_geometry(e)
    if f0 <= 0.0 and f1 >= 1.0:
        return lon, lat
    cum = polyline_cumulative_m(lon, lat)
    a, b = f0 * cum[-1], f1 * cum[-1]
    inner = (cum > a) & (cum < b)
    s = np.concatenate([[a], cum[inner], [b]])
    return np.interp(s, cum, lon), np.interp(s, cum, lat)


def assemble(
    region: Region,
    edges: np.ndarray,
    f_first: float,
    f_last: float,
    arcs: np.ndarray | None,
    cost_name: str,
    total_cost: float,
    o: Snap,
    d: Snap,
) -> Route:
    """Assemble the :class:`Route` along ``edges``.

    From fraction ``f_first`` of the first edge to fraction ``f_last`` of the last (one edge:
    from ``f_first`` to ``f_last`` of it), joined by the turns ``arcs`` (``None`` for a route
    on one edge). Once the process searches compiled (:func:`gis.search.compiled_now`), the
    arrays come from one compiled pass (:func:`gis._route_kernel.assemble_arrays`) over the
    region's per-edge cruise times and per-turn delays, computed once per region; otherwise
    (a one-off command-line query: no numba) from :func:`_assemble_numpy`, which prices only
    this route's edges and turns. Both give the same route (``tests/gis/test_routing.py``).
    """
    from gis.search import compiled_now

    if _FAST_ASSEMBLE[0] and compiled_now():
        return _assemble_compiled(region, edges, f_first, f_last, arcs, cost_name, total_cost, o, d)
    return _assemble_numpy(region, edges, f_first, f_last, arcs, cost_name, total_cost, o, d)


#: ``[False]`` makes :func:`assemble` use :func:`_assemble_numpy` always (tests, benchmark).
_FAST_ASSEMBLE = [True]


def _strings(region: Region) -> list[str]:
    strings = region._cache.get("strings")
    if strings is None:  # Python strings once per region (a NumPy str_ per item is slow)
        strings = region._cache["strings"] = [str(x) for x in region.graph.strings.tolist()]
    return strings


def _assemble_compiled(
    region: Region,
    edges: np.ndarray,
    f_first: float,
    f_last: float,
    arcs: np.ndarray | None,
    cost_name: str,
    total_cost: float,
    o: Snap,
    d: Snap,
) -> Route:
    """:func:`_assemble_numpy` with the arrays from one compiled pass (see :func:`assemble`)."""
    from gis.traveltime import ends_s

    g = region.graph
    kernel: tuple | None = region._cache.get("assemble_kernel")
    if kernel is None:  # the kernel and the region's arrays it reads, gathered once
        from gis._route_kernel import assemble_arrays

        kernel = region._cache["assemble_kernel"] = (
            assemble_arrays,
            (g.edge_length_m, cruise_s_of(region), g.edge_speed_limit_mps, arc_delay_of(region)),
            (g.geom_offsets, g.geom_lon_deg, g.geom_lat_deg, g.edge_name, g.edge_ref),
            (g.edge_u, g.edge_v),
        )
    fn, per_edge, geometry, ends = kernel
    n = edges.shape[0]
    e0, e1 = int(edges[0]), int(edges[-1])
    if n == 1:
        first = _edge_piece(g, e0, f_first, f_last)
        last = first
    else:
        first = _edge_piece(g, e0, f_first, 1.0)
        last = _edge_piece(g, e1, 0.0, f_last)
    (lon, lat, edge_start, node_ids, starts, run_len, cruise_s, turns_s, free_s) = fn(
        edges,
        float(f_first),
        float(f_last),
        _NO_ARCS if arcs is None else arcs,
        *per_edge,
        *geometry,
        *ends,
        *first,
        *last,
    )
    time_s = cruise_s + ends_s(g, e0, e1)
    time_s += turns_s
    if cost_name == "time":
        total_cost = time_s
    return _finish_route(
        region,
        edges,
        starts,
        run_len,
        edge_start,
        node_ids,
        lon,
        lat,
        time_s,
        free_s,
        cost_name,
        total_cost,
        f_first,
        f_last,
        o,
        d,
    )


def _finish_route(
    region: Region,
    edges: np.ndarray,
    starts: np.ndarray,
    run_len: np.ndarray,
    edge_start: np.ndarray,
    node_ids: np.ndarray,
    lon: np.ndarray,
    lat: np.ndarray,
    time_s: float,
    free_s: float,
    cost_name: str,
    total_cost: float,
    f_first: float,
    f_last: float,
    o: Snap,
    d: Snap,
) -> Route:
    """Build the :class:`Route` of an assembled path (both assemblies end here).

    The itinerary's runs of one (name, ref) start at edge positions ``starts`` and are
    ``run_len`` [m] long.
    """
    g = region.graph
    strings = _strings(region)
    run_edges = edges[starts]
    itinerary = [
        {"name": strings[a], "ref": strings[b], "highway": HIGHWAY_CLASSES[h], "length_m": ln}
        for a, b, h, ln in zip(
            g.edge_name[run_edges].tolist(),
            g.edge_ref[run_edges].tolist(),
            g.edge_highway[run_edges].tolist(),
            run_len.tolist(),
            strict=True,
        )
    ]
    return Route(
        node_ids=node_ids,
        edge_ids=edges,
        lon_deg=lon,
        lat_deg=lat,
        length_m=float(edge_start[-1]),
        time_s=time_s,
        cost=cost_name,
        itinerary=itinerary,
        attribution=region.attribution,
        total_cost=total_cost,
        edge_start_m=edge_start,
        start_fraction=float(f_first),
        end_fraction=float(f_last),
        origin_snap_m=o.distance_m,
        destination_snap_m=d.distance_m,
        region_name=region.name,
        free_flow_time_s=free_s,
    )


_NO_ARCS = np.zeros(0, dtype=np.int64)


def warm_up_assemble(region: Region) -> None:
    """Compile (or load) :func:`gis._route_kernel.assemble_arrays` for this region's arrays."""
    g = region.graph
    if g.n_edges:
        e = np.zeros(1, dtype=np.int64)
        _assemble_compiled(region, e, 0.0, 1.0, None, "distance", 0.0, _WARM_SNAP, _WARM_SNAP)
        _assemble_compiled(region, e, 0.25, 0.75, None, "distance", 0.0, _WARM_SNAP, _WARM_SNAP)


_WARM_SNAP = Snap(0, 0.0, 0.0, 0.0, 0.0)


def _assemble_numpy(
    region: Region,
    edges: np.ndarray,
    f_first: float,
    f_last: float,
    arcs: np.ndarray | None,
    cost_name: str,
    total_cost: float,
    o: Snap,
    d: Snap,
) -> Route:
    """Assemble the route with NumPy calls: the reference (see :func:`assemble`)."""
    from gis.traveltime import TRAFFIC_FACTOR, ends_s

    g = region.graph
    n = edges.shape[0]
    frac = np.ones(n)
    if n == 1:
        frac[0] = f_last - f_first
        pieces = [(int(edges[0]), f_first, f_last)]
    else:
        frac[0] = 1.0 - f_first
        frac[-1] = f_last
        pieces = [(int(edges[0]), f_first, 1.0), (int(edges[-1]), 0.0, f_last)]
    lens = frac * g.edge_length_m[edges]
    edge_start = np.concatenate([[0.0], np.cumsum(lens)])
    t_cruise = region._cache.get("cruise_s")
    if t_cruise is None:  # a one-off query prices only its own edges' curves
        from gis.traveltime import edge_curve_loss_s

        t_edges = g.edge_length_m[edges] / (
            TRAFFIC_FACTOR * g.edge_speed_limit_mps[edges]
        ) + edge_curve_loss_s(g, edges)
    else:
        t_edges = t_cruise[edges]
    time_s = float((frac * t_edges).sum()) + ends_s(g, int(edges[0]), int(edges[-1]))
    if arcs is not None and arcs.shape[0] > 0:
        delay = region._cache.get("arc_delay")
        if delay is not None:
            time_s += float(delay[arcs].sum())
        else:  # only this route's turns (a one-off query need not price every turn)
            from gis.traveltime import arc_delay_s

            time_s += float(arc_delay_s(g, arcs).sum())
    if cost_name == "time":
        total_cost = time_s

    # polyline: partial first/last pieces interpolated, full middle edges gathered at once
    first_lon, first_lat = _edge_piece(g, *pieces[0])
    parts_lon, parts_lat = [first_lon], [first_lat]
    if n > 2:
        mid = edges[1:-1]
        off = g.geom_offsets
        start = off[mid] + 1  # each edge's first point is the previous edge's last
        count = off[mid + 1] - start
        idx = np.repeat(start - np.cumsum(count) + count, count) + np.arange(count.sum())
        parts_lon.append(g.geom_lon_deg[idx])
        parts_lat.append(g.geom_lat_deg[idx])
    if n > 1:
        last_lon, last_lat = _edge_piece(g, *pieces[-1])
        parts_lon.append(last_lon[1:])
        parts_lat.append(last_lat[1:])
    lon = np.concatenate(parts_lon)
    lat = np.concatenate(parts_lat)

    # itinerary: runs of the same (name, ref)
    nm, rf = g.edge_name[edges], g.edge_ref[edges]
    brk = np.flatnonzero((nm[1:] != nm[:-1]) | (rf[1:] != rf[:-1])) + 1
    starts = np.concatenate([[0], brk])
    run_len = np.diff(edge_start[np.append(starts, n)])
    node_ids = np.concatenate([[g.edge_u[edges[0]]], g.edge_v[edges]]).astype(np.int64)
    free_s = float((lens / g.edge_speed_limit_mps[edges]).sum())
    return _finish_route(
        region,
        edges,
        starts,
        run_len,
        edge_start,
        node_ids,
        lon,
        lat,
        time_s,
        free_s,
        cost_name,
        total_cost,
        f_first,
        f_last,
        o,
        d,
    )
