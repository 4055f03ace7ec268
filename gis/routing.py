"""Snap points to the road graph and find least-cost routes (uniform-cost search).

Defaults, stated once:

* :data:`MAX_SNAP_M` = 500 m: a point farther than this from every drivable road is an error;
* :data:`SNAP_PREVENTION` = ("motorway", "motorway_link"): a point snaps to the nearest road of
  another class if one lies within the snap distance, and to a motorway only otherwise (a
  trip rarely starts or ends on a freeway; GraphHopper's ``snap_preventions`` [3] does the
  same). Pass ``snap_prevention=()`` to snap to the nearest road of any class;
* snapping is to the nearest point on an edge (not just a node): a KD-tree
  (:class:`scipy.spatial.cKDTree`) over points every :data:`SNAP_SAMPLE_SPACING_M` = 20 m
  along the edges in a local tangent-plane projection, then an exact point-to-segment
  projection over every candidate segment the search radius can hold;
* ``cost="time"``: free-flow time ``length_m / speed_limit_mps`` plus a penalty on arriving at
  a node with a traffic signal (:data:`SIGNAL_PENALTY_S` = 10 s), a stop sign
  (:data:`STOP_PENALTY_S` = 5 s) or a give-way sign (:data:`GIVE_WAY_PENALTY_S` = 2 s).
  These are assumed mean delays, not calibrated ones;
* a partly used first or last edge costs the used fraction of its length-proportional cost
  (node penalties count only when the node is reached).

Search: Dijkstra's uniform-cost search (thesis §2.2.1) with a binary heap, compiled with numba,
over the CSR arrays of :class:`~gis.graph.RoadGraph`; it stops as soon as the destination is
settled. Costs must be finite and non-negative.

References
----------
.. [1] Dijkstra, E. W., "A note on two problems in connexion with graphs", Numerische
       Mathematik 1, 269-271, 1959.
.. [2] Russell, S., Norvig, P., "Artificial Intelligence: A Modern Approach", uniform-cost
       search (the thesis's reference [21]).
.. [3] GraphHopper Routing API, parameter ``snap_preventions``,
       https://docs.graphhopper.com/
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gis.errors import (
    BadCostError,
    NoRouteError,
    OutsideRegionError,
    SameOriginDestinationError,
    SnapDistanceError,
)
from gis.geodesy import LocalProjection, distance_m, polyline_cumulative_m
from gis.graph import NODE_GIVE_WAY, NODE_SIGNAL, NODE_STOP, RoadGraph

MAX_SNAP_M = 500.0
SNAP_PREVENTION: tuple[str, ...] = ("motorway", "motorway_link")
SNAP_SAMPLE_SPACING_M = 20.0
SIGNAL_PENALTY_S = 10.0
STOP_PENALTY_S = 5.0
GIVE_WAY_PENALTY_S = 2.0
SAME_PLACE_M = 1.0  # snapped origin and destination closer than this: no trip to plan
COSTS = ("distance", "time")


# --------------------------------------------------------------------------------------
# costs
def node_penalty_s(graph: RoadGraph) -> np.ndarray:
    """Delay [s] on arriving at each node (signal 10 s, stop 5 s, give-way 2 s; the largest)."""
    f = graph.node_flags
    pen = np.zeros(graph.n_nodes)
    pen = np.where(f & NODE_GIVE_WAY, GIVE_WAY_PENALTY_S, pen)
    pen = np.where(f & NODE_STOP, STOP_PENALTY_S, pen)
    pen = np.where(f & NODE_SIGNAL, SIGNAL_PENALTY_S, pen)
    return pen


def edge_time_s(graph: RoadGraph, with_penalties: bool = True) -> np.ndarray:
    """Free-flow time [s] per edge: ``length_m / speed_limit_mps`` (+ the end node's penalty)."""
    t = graph.edge_length_m / graph.edge_speed_limit_mps
    if with_penalties:
        t = t + node_penalty_s(graph)[graph.edge_v]
    return t


def _cost_parts(region, cost: str, edge_cost) -> tuple[str, np.ndarray, np.ndarray]:
    """``(name, variable part, fixed part at the end node)`` per edge."""
    g = region.graph
    if edge_cost is not None:
        c = np.asarray(edge_cost, dtype=float)
        if c.shape != (g.n_edges,):
            raise BadCostError(f"edge_cost must have shape ({g.n_edges},) (one per directed "
                               f"edge of region {region.name!r}), got {c.shape}")
        if not np.all(np.isfinite(c)) or np.any(c < 0):
            raise BadCostError("edge_cost must be finite and non-negative on every edge")
        return ("custom" if cost in COSTS else cost), c, np.zeros_like(c)
    key = f"cost:{cost}"
    if key not in region._cache:
        if cost == "distance":
            parts = (g.edge_length_m, np.zeros(g.n_edges))
        elif cost == "time":
            parts = (edge_time_s(g, with_penalties=False), node_penalty_s(g)[g.edge_v])
        else:
            raise BadCostError(f"unknown cost {cost!r}; use one of {', '.join(COSTS)} "
                               "or pass edge_cost")
        region._cache[key] = parts
    var, fixed = region._cache[key]
    return cost, var, fixed


# --------------------------------------------------------------------------------------
# snapping
@dataclass(frozen=True)
class Snap:
    """A point snapped onto an edge: ``fraction`` of the edge's length from its start."""

    edge: int
    fraction: float
    distance_m: float
    lon_deg: float
    lat_deg: float


class Snapper:
    """Nearest point on the road graph (see module docstring for the method)."""

    def __init__(self, graph: RoadGraph, spacing_m: float = SNAP_SAMPLE_SPACING_M,
                 exclude_highways: tuple[str, ...] = ()):
        from scipy.spatial import cKDTree

        from gis.graph import HIGHWAY_CLASSES

        self.graph = graph
        lo0, la0, lo1, la1 = graph.bounds_deg()
        self.proj = LocalProjection(0.5 * (lo0 + lo1), 0.5 * (la0 + la1))
        x, y = self.proj.forward(graph.geom_lon_deg, graph.geom_lat_deg)
        off = graph.geom_offsets
        keep = (graph.edge_twin < 0) | (np.arange(graph.n_edges) < graph.edge_twin)
        for h in exclude_highways:
            keep &= graph.edge_highway != HIGHWAY_CLASSES.index(h)
        primary = np.flatnonzero(keep)
        self.empty = primary.shape[0] == 0
        counts = off[primary + 1] - off[primary] - 1  # segments per edge
        seg_edge = np.repeat(primary, counts)
        first = np.repeat(off[primary], counts)
        local = np.arange(seg_edge.shape[0]) - np.repeat(np.cumsum(counts) - counts, counts)
        p0 = first + local
        self.seg_edge = seg_edge
        self.x0, self.y0 = x[p0], y[p0]
        self.x1, self.y1 = x[p0 + 1], y[p0 + 1]
        # position of each segment's start along its edge [m] (geodesic, as edge_length_m)
        cum = polyline_cumulative_m(graph.geom_lon_deg, graph.geom_lat_deg)
        self.seg_start_m = cum[p0] - cum[first]
        self.seg_len_m = cum[p0 + 1] - cum[p0]
        seg_len_xy = np.hypot(self.x1 - self.x0, self.y1 - self.y0)
        k = np.maximum(1, np.ceil(seg_len_xy / spacing_m).astype(np.int64))
        sid = np.repeat(np.arange(seg_edge.shape[0]), k)
        j = np.arange(sid.shape[0]) - np.repeat(np.cumsum(k) - k, k)
        t = (j + 0.5) / k[sid]
        sx = self.x0[sid] + t * (self.x1[sid] - self.x0[sid])
        sy = self.y0[sid] + t * (self.y1[sid] - self.y0[sid])
        self.sample_seg = sid
        self.half_spacing = 0.5 * float((seg_len_xy / k).max()) if k.size else 0.0
        self.tree = cKDTree(np.column_stack([sx, sy]))

    def snap(self, lat_deg: float, lon_deg: float) -> Snap:
        px, py = self.proj.forward(lon_deg, lat_deg)
        px, py = float(px), float(py)
        d0, _ = self.tree.query([px, py])
        cand = self.sample_seg[self.tree.query_ball_point([px, py], d0 + self.half_spacing + 1e-6)]
        cand = np.unique(cand)
        x0, y0 = self.x0[cand], self.y0[cand]
        dx, dy = self.x1[cand] - x0, self.y1[cand] - y0
        l2 = dx * dx + dy * dy
        t = np.clip(np.divide((px - x0) * dx + (py - y0) * dy, l2, out=np.zeros_like(l2),
                              where=l2 > 0), 0.0, 1.0)
        fx, fy = x0 + t * dx, y0 + t * dy
        dist = np.hypot(fx - px, fy - py)
        b = int(np.argmin(dist))
        s = int(cand[b])
        e = int(self.seg_edge[s])
        length = float(self.graph.edge_length_m[e])
        pos = self.seg_start_m[s] + t[b] * self.seg_len_m[s]
        frac = min(max(pos / length, 0.0), 1.0) if length > 0 else 0.0
        lon, lat = self.proj.inverse(fx[b], fy[b])
        return Snap(e, frac, float(dist[b]), float(lon), float(lat))


def snapper(region, exclude_highways: tuple[str, ...] = ()) -> Snapper:
    """The region's :class:`Snapper` (over roads not in ``exclude_highways``), built once."""
    key = ("snapper", tuple(exclude_highways))
    if key not in region._cache:
        region._cache[key] = Snapper(region.graph, exclude_highways=tuple(exclude_highways))
    return region._cache[key]


def snap_point(region, lat_deg: float, lon_deg: float, max_snap_m: float = MAX_SNAP_M,
               label: str = "point", snap_prevention: tuple[str, ...] = SNAP_PREVENTION) -> Snap:
    """Snap a point, raising :class:`OutsideRegionError` / :class:`SnapDistanceError`.

    Roads of the classes in ``snap_prevention`` are used only when no other road lies within
    ``max_snap_m``.
    """
    lat_deg, lon_deg = float(lat_deg), float(lon_deg)
    if not (np.isfinite(lat_deg) and np.isfinite(lon_deg)) or abs(lat_deg) > 90 or abs(lon_deg) > 180:
        raise OutsideRegionError(f"{label} ({lat_deg}, {lon_deg}) is not a valid lat, lon")
    if not region.contains(lat_deg, lon_deg):
        lo0, la0, lo1, la1 = region.bounds_deg
        raise OutsideRegionError(
            f"{label} ({lat_deg:.6f}, {lon_deg:.6f}) (lat, lon) is outside region "
            f"{region.name!r} (lat {la0:.4f}..{la1:.4f}, lon {lo0:.4f}..{lo1:.4f})")
    s = None
    if snap_prevention:
        sn = snapper(region, tuple(snap_prevention))
        if not sn.empty:
            s = sn.snap(lat_deg, lon_deg)
    if s is None or s.distance_m > max_snap_m:
        s = snapper(region).snap(lat_deg, lon_deg)
    if s.distance_m > max_snap_m:
        raise SnapDistanceError(
            f"{label} ({lat_deg:.6f}, {lon_deg:.6f}) (lat, lon) is {s.distance_m:.0f} m from "
            f"the nearest drivable road of region {region.name!r} (max snap distance "
            f"{max_snap_m:.0f} m)")
    return s


# --------------------------------------------------------------------------------------
# search
def shortest_path(graph: RoadGraph, source: int, target: int, edge_cost: np.ndarray):
    """Node-to-node uniform-cost search: ``(total cost, edge ids)``; NoRouteError if none."""
    from gis._dijkstra import dijkstra_to_targets

    best, k, pred = dijkstra_to_targets(
        graph.indptr, graph.edge_v, np.asarray(edge_cost, float),
        np.array([source], dtype=np.int64), np.zeros(1),
        np.array([target], dtype=np.int64), np.zeros(1))
    if k < 0:
        raise NoRouteError(f"no path from node {source} to node {target}")
    edges = []
    node = target
    while pred[node] >= 0 and node != source:
        e = int(pred[node])
        edges.append(e)
        node = int(graph.edge_u[e])
    return float(best), np.array(edges[::-1], dtype=np.int64)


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
    time_s : float  [s] free-flow time (speed limits + node penalties, see module docstring).
    cost : str  ``"distance"``, ``"time"`` or ``"custom"``.
    itinerary : list of dict  ``{"name", "ref", "length_m"}`` per run of the same road.
    attribution : str
    total_cost : float  the minimised cost in its own unit (m, s, or the caller's).
    edge_start_m : float64 (k+1,)  [m] position along the route where each edge starts (the
        last entry is ``length_m``).
    vertex_distance_m : float64  [m] cumulative distance of each polyline vertex.
    start_fraction, end_fraction : float
    origin_snap_m, destination_snap_m : float  [m] snap distances.
    region_name : str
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
    vertex_distance_m: np.ndarray = field(default_factory=lambda: np.zeros(1))
    start_fraction: float = 0.0
    end_fraction: float = 1.0
    origin_snap_m: float = 0.0
    destination_snap_m: float = 0.0
    region_name: str = ""

    def to_geojson(self) -> dict:
        """An RFC 7946 Feature: a LineString in WGS84 lon/lat, with the route's properties."""
        coords = [[round(x, 7), round(y, 7)]
                  for x, y in zip(self.lon_deg.tolist(), self.lat_deg.tolist(), strict=True)]
        return {
            "type": "Feature",
            "bbox": [min(c[0] for c in coords), min(c[1] for c in coords),
                     max(c[0] for c in coords), max(c[1] for c in coords)],
            "geometry": {"type": "LineString", "coordinates": coords},
            "properties": {
                "region": self.region_name, "cost": self.cost, "length_m": self.length_m,
                "time_s": self.time_s, "total_cost": self.total_cost,
                "itinerary": self.itinerary, "attribution": self.attribution,
            },
        }

    def summary(self) -> dict:
        """JSON-ready dict (no polyline)."""
        return {"region": self.region_name, "cost": self.cost, "length_m": self.length_m,
                "time_s": self.time_s, "total_cost": self.total_cost,
                "n_edges": int(self.edge_ids.shape[0]), "itinerary": self.itinerary,
                "origin_snap_m": self.origin_snap_m,
                "destination_snap_m": self.destination_snap_m,
                "attribution": self.attribution}


def _edge_piece(graph: RoadGraph, e: int, f0: float, f1: float):
    """Polyline of edge ``e`` from fraction ``f0`` to ``f1`` of its length."""
    lon, lat = graph.edge_geometry(e)
    cum = polyline_cumulative_m(lon, lat)
    total = cum[-1]
    if f0 <= 0.0 and f1 >= 1.0:
        return lon, lat
    a, b = f0 * total, f1 * total
    inner = (cum > a) & (cum < b)
    s = np.concatenate([[a], cum[inner], [b]])
    return np.interp(s, cum, lon), np.interp(s, cum, lat)


def route(region, origin_latlon, dest_latlon, cost: str = "distance",
          edge_cost: np.ndarray | None = None, max_snap_m: float = MAX_SNAP_M,
          snap_prevention: tuple[str, ...] = SNAP_PREVENTION) -> Route:
    """Least-cost route between two points of a region.

    Parameters
    ----------
    region : Region
    origin_latlon, dest_latlon : (float, float)
        [deg] ``(lat, lon)`` WGS84.
    cost : {"distance", "time"}, default "distance"
        Minimise length [m] or free-flow time [s] (see module docstring for penalties).
    edge_cost : ndarray, optional
        Per directed edge cost (shape ``(region.graph.n_edges,)``, finite, >= 0) to minimise
        instead, e.g. CO2 [g]; ``cost`` then only names it in the result.
    max_snap_m : float, default 500 m
        Maximum distance from each point to the nearest drivable road.
    snap_prevention : tuple of str, default ("motorway", "motorway_link")
        Road classes a point snaps to only if no other road is within ``max_snap_m``.

    Returns
    -------
    Route

    Raises
    ------
    OutsideRegionError, SnapDistanceError, SameOriginDestinationError, NoRouteError, BadCostError
    """
    from gis._dijkstra import dijkstra_to_targets

    g = region.graph
    cost_name, var, fixed = _cost_parts(region, cost, edge_cost)
    o = snap_point(region, origin_latlon[0], origin_latlon[1], max_snap_m=max_snap_m, label="origin",
                   snap_prevention=snap_prevention)
    d = snap_point(region, dest_latlon[0], dest_latlon[1], max_snap_m=max_snap_m, label="destination",
                   snap_prevention=snap_prevention)
    apart_m = float(distance_m(o.lon_deg, o.lat_deg, d.lon_deg, d.lat_deg))
    if apart_m < SAME_PLACE_M:
        raise SameOriginDestinationError(
            f"the origin ({origin_latlon[0]}, {origin_latlon[1]}) and the destination ({dest_latlon[0]}, "
            f"{dest_latlon[1]}) are the same place on the road ({apart_m:.1f} m apart once on the road), "
            "so there is no trip to plan: choose a destination somewhere else")

    # origin candidates: (edge, fraction where the route enters it)
    src = [(o.edge, o.fraction)]
    if g.edge_twin[o.edge] >= 0:
        src.append((int(g.edge_twin[o.edge]), 1.0 - o.fraction))
    dst = [(d.edge, d.fraction)]
    if g.edge_twin[d.edge] >= 0:
        dst.append((int(g.edge_twin[d.edge]), 1.0 - d.fraction))

    best_cost, best_pieces = np.inf, None
    for es, fs in src:  # same-edge direct routes
        for ed, fd in dst:
            if es == ed and fd >= fs:
                c = (fd - fs) * var[es]
                if c < best_cost:
                    best_cost, best_pieces = c, [(es, fs, fd)]
    src_node = np.array([g.edge_v[e] for e, _ in src], dtype=np.int64)
    src_cost = np.array([(1.0 - f) * var[e] + fixed[e] for e, f in src])
    tgt_node = np.array([g.edge_u[e] for e, _ in dst], dtype=np.int64)
    tgt_cost = np.array([f * var[e] for e, f in dst])
    total, k, pred = dijkstra_to_targets(g.indptr, g.edge_v, var + fixed, src_node, src_cost,
                                         tgt_node, tgt_cost)
    if k >= 0 and total < best_cost:
        ed, fd = dst[k]
        middle = []
        node = int(tgt_node[k])
        while pred[node] >= 0:
            e = int(pred[node])
            middle.append(e)
            node = int(g.edge_u[e])
        middle.reverse()
        # which origin candidate ends at the root node (cheapest if both do)
        cands = [(src_cost[i], i) for i in range(len(src)) if src_node[i] == node]
        i = min(cands)[1]
        es, fs = src[i]
        best_cost = total
        best_pieces = [(es, fs, 1.0)] + [(e, 0.0, 1.0) for e in middle] + [(ed, 0.0, fd)]
    if best_pieces is None:
        raise NoRouteError(
            f"no route in region {region.name!r} from ({origin_latlon[0]}, {origin_latlon[1]}) "
            f"to ({dest_latlon[0]}, {dest_latlon[1]})")
    return _assemble(region, best_pieces, cost_name, float(best_cost), o, d)


def _assemble(region, pieces, cost_name: str, total_cost: float, o: Snap, d: Snap) -> Route:
    g = region.graph
    # drop zero-length partial pieces at the ends (origin/destination exactly on a node)
    if len(pieces) > 1 and pieces[0][2] - pieces[0][1] <= 0.0:
        pieces = pieces[1:]
    if len(pieces) > 1 and pieces[-1][2] - pieces[-1][1] <= 0.0:
        pieces = pieces[:-1]
    edges = np.array([p[0] for p in pieces], dtype=np.int64)
    frac = np.array([p[2] - p[1] for p in pieces])
    lens = frac * g.edge_length_m[edges]
    edge_start = np.concatenate([[0.0], np.cumsum(lens)])
    pen = node_penalty_s(g)[g.edge_v[edges[:-1]]].sum() if edges.shape[0] > 1 else 0.0
    time_s = float((lens / g.edge_speed_limit_mps[edges]).sum() + pen)

    # polyline: partial first/last pieces interpolated, full middle edges gathered at once
    first_lon, first_lat = _edge_piece(g, *pieces[0])
    parts_lon, parts_lat = [first_lon], [first_lat]
    if len(pieces) > 2:
        mid = edges[1:-1]
        off = g.geom_offsets
        start = off[mid] + 1  # each edge's first point is the previous edge's last
        count = off[mid + 1] - start
        idx = np.repeat(start - np.cumsum(count) + count, count) + np.arange(count.sum())
        parts_lon.append(g.geom_lon_deg[idx])
        parts_lat.append(g.geom_lat_deg[idx])
    if len(pieces) > 1:
        last_lon, last_lat = _edge_piece(g, *pieces[-1])
        parts_lon.append(last_lon[1:])
        parts_lat.append(last_lat[1:])
    lon = np.concatenate(parts_lon)
    lat = np.concatenate(parts_lat)

    # itinerary: runs of the same (name, ref)
    nm, rf = g.edge_name[edges], g.edge_ref[edges]
    brk = np.flatnonzero((nm[1:] != nm[:-1]) | (rf[1:] != rf[:-1])) + 1
    starts = np.concatenate([[0], brk])
    run_len = np.add.reduceat(lens, starts)
    itinerary = [{"name": str(g.strings[nm[k]]), "ref": str(g.strings[rf[k]]),
                  "highway": g.highway_of(int(edges[k])), "length_m": float(ln)}
                 for k, ln in zip(starts.tolist(), run_len.tolist(), strict=True)]
    node_ids = np.concatenate([[g.edge_u[edges[0]]], g.edge_v[edges]]).astype(np.int64)
    return Route(
        node_ids=node_ids, edge_ids=edges, lon_deg=lon, lat_deg=lat,
        length_m=float(edge_start[-1]), time_s=time_s, cost=cost_name, itinerary=itinerary,
        attribution=region.attribution, total_cost=total_cost, edge_start_m=edge_start,
        vertex_distance_m=polyline_cumulative_m(lon, lat), start_fraction=float(pieces[0][1]),
        end_fraction=float(pieces[-1][2]), origin_snap_m=o.distance_m,
        destination_snap_m=d.distance_m, region_name=region.name)
