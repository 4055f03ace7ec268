"""Snap points to the road graph and find least-cost routes a driver can follow.

Defaults, stated once:

* :data:`MAX_SNAP_M` = 500 m: a point farther than this from every connected road is an
  error that says how far the nearest one is;
* :data:`SNAP_PREVENTION` = ("motorway", "motorway_link"): a point snaps to the nearest road of
  another class if one lies within the snap distance, and to a motorway only otherwise (a
  trip rarely starts or ends on a freeway; GraphHopper's ``snap_preventions`` [3] does the
  same). Pass ``snap_prevention=()`` to snap to the nearest road of any class;
* snapping is to the nearest point on an edge of the routable network (the largest strongly
  connected part of the turn-expanded graph, :mod:`gis.osm`), see :mod:`gis.snapping`. If a
  road the reader left out (a *fragment*: gated, clipped by the extract, reachable only
  through a forbidden turn) lies within :data:`FRAGMENT_SNAP_M` = 100 m of the point and more
  than :data:`FRAGMENT_MARGIN_M` = 50 m nearer than the nearest connected road, the point is
  at that fragment, and snapping elsewhere would silently route from somewhere else:
  :class:`~gis.errors.DisconnectedRoadError` says so, with both distances. A fragment
  farther away is only mentioned when no connected road lies within the snap distance;
* an endpoint within :data:`NODE_SNAP_M` = 1 mm of a node starts or ends *at the node*: every
  edge out of (into) it may be used, at no cost; elsewhere on an edge, both directions of a
  two-way edge are tried;
* the search runs over the turn-expanded graph (:mod:`gis.turns`): turn restrictions, no
  U-turns except at dead ends, driveways, parking aisles and destination-only roads only at
  the ends of a route; A* with landmarks (:mod:`gis.search`);
* ``cost="time"`` and every route's ``time_s``: the travel-time model of
  :mod:`gis.traveltime` (cruise at the typical driver's share of the limit, turn, signal and
  stop delays, the same parameters as the velocity predictor);
* a partly used first or last edge costs the used fraction of its cost.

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

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from gis.errors import (
    BadCostError,
    DisconnectedRoadError,
    NoRouteError,
    OutsideRegionError,
    SameEndpointsError,
    SnapDistanceError,
)
from gis.geodesy import distance_m
from gis.graph import RoadGraph
from gis.route_assembly import (
    _FAST_ASSEMBLE,  # noqa: F401 - tests switch it here
    Route,
    arc_delay_of,
    assemble,
    cruise_s_of,
    warm_up_assemble,
)
from gis.snapping import Snap, Snapper

if TYPE_CHECKING:
    from gis.regions import Region
    from gis.search import Landmarks, Metric, Searcher

__all__ = [
    "COSTS",
    "MAX_SNAP_M",
    "SNAP_PREVENTION",
    "Route",
    "Snap",
    "edge_time_s",
    "prepare",
    "register_edge_cost",
    "route",
    "shortest_path",
    "snap_point",
    "snapper",
]

MAX_SNAP_M = 500.0
SNAP_PREVENTION: tuple[str, ...] = ("motorway", "motorway_link")
FRAGMENT_MARGIN_M = 50.0
FRAGMENT_SNAP_M = 100.0
NODE_SNAP_M = 1e-3
SAME_PLACE_M = 1.0  # snapped origin and destination closer than this [m]: no trip to plan
COSTS = ("distance", "time")
#: Largest ``max_snap_m`` accepted [m].
MAX_SNAP_LIMIT_M = 5000.0

#: ``hint(lat_deg, lon_deg, region_name) -> str`` appended to an outside-region message (the
#: region the point lies in); :mod:`gis.regions` sets it, so routing never imports regions.
OUTSIDE_REGION_HINT: Callable[[float, float, str], str] | None = None


# --------------------------------------------------------------------------------------
# costs
def edge_time_s(graph: RoadGraph) -> np.ndarray:
    """Return the time [s] to drive each edge at cruise speed, curves included.

    See :func:`gis.traveltime.edge_time_s`; turns, signals and stops come on top.
    """
    from gis.traveltime import edge_time_s as _edge_time_s

    return _edge_time_s(graph, with_curves=True)


def _searcher(region: Region) -> Searcher:
    s = region._cache.get("searcher")
    if s is None:
        from gis.search import Searcher

        s = region._cache["searcher"] = Searcher(region.graph)
    return s


def _landmarks(region: Region, key: str, edge_cost: np.ndarray) -> Landmarks:
    from gis.cache import load_landmarks, save_landmarks
    from gis.search import compute_landmarks

    lm = load_landmarks(region.graph, key)
    if lm is None:
        lm = compute_landmarks(region.graph, edge_cost)
        save_landmarks(region.graph, key, lm)
    return lm


def _metric(region: Region, cost: str, edge_cost: ArrayLike | None) -> tuple[str, Metric]:
    """Return the :class:`gis.search.Metric` of a cost name or a caller's per-edge array."""
    from gis.search import Metric

    g = region.graph
    if edge_cost is not None:
        c = _check_edge_cost(region, edge_cost)
        return ("custom" if cost in COSTS else cost), Metric(
            "custom", c, c[g.state_edge[g.turn_to]]
        )
    key = f"metric:{cost}"
    m = region._cache.get(key)
    if m is not None:
        return cost, m
    if cost == "distance":
        c = g.edge_length_m
        m = Metric(cost, c, c[g.state_edge[g.turn_to]], _landmarks(region, "distance", c))
    elif cost == "time":
        from gis.traveltime import MODEL_VERSION

        c = cruise_s_of(region)
        arc = c[g.state_edge[g.turn_to]] + arc_delay_of(region)
        m = Metric(cost, c, arc, _landmarks(region, f"time-{MODEL_VERSION}", c))
    else:
        known = sorted(set(COSTS) | {k[7:] for k in region._cache if str(k).startswith("metric:")})
        raise BadCostError(
            f"unknown cost {cost!r}; use one of {', '.join(known)} or pass edge_cost"
        )
    region._cache[key] = m
    return cost, m


def _check_edge_cost(region: Region, edge_cost: ArrayLike) -> np.ndarray:
    g = region.graph
    c = np.asarray(edge_cost, dtype=float)
    if c.shape != (g.n_edges,):
        raise BadCostError(
            f"edge_cost must have shape ({g.n_edges},) (one per directed "
            f"edge of region {region.name!r}), got {c.shape}"
        )
    if not np.all(np.isfinite(c)) or np.any(c < 0):
        raise BadCostError("edge_cost must be finite and non-negative on every edge")
    return c


def register_edge_cost(region: Region, name: str, edge_cost: ArrayLike) -> None:
    """Attach a per-edge cost (e.g. CO2 [g]) to a region under ``name``.

    ``route(region, a, b, cost=name)`` then minimises it with A* and its own landmarks, so
    repeated queries are as fast as by distance. The landmark bound is valid for any
    non-negative per-edge cost: landmark distances are taken on the plain road graph with
    the same edge costs, and a turn-aware route is one of its paths (restrictions only remove
    paths; a registered cost has no turn term), so :math:`d(L, t) - d(L, v)` and
    :math:`d(v, L) - d(t, L)` never exceed the turn-aware cost from ``v`` to ``t``
    (:mod:`gis.search`). The landmarks are computed here (about 0.2 s on a city, compiled)
    and cached on disk keyed by the array's SHA-256, so registering the same cost in a later
    process only loads them. The array is copied; registering the same name again replaces
    it; registering the same array under the same name again is free.
    """
    import hashlib

    from gis.search import Metric

    if name in COSTS:
        raise BadCostError(f"{name!r} is a built-in cost; register under another name")
    g = region.graph
    c = _check_edge_cost(region, edge_cost).copy()
    old = region._cache.get(f"metric:{name}")
    if old is not None and np.array_equal(old.edge_cost, c):
        return
    c.setflags(write=False)
    digest = hashlib.sha256(c.tobytes()).hexdigest()[:24]
    region._cache[f"metric:{name}"] = Metric(
        name, c, c[g.state_edge[g.turn_to]], _landmarks(region, f"edge-cost-{digest}", c)
    )


def registered_cost(region: Region, name: str) -> bool:
    """Return True if ``name`` was registered on ``region`` with :func:`register_edge_cost`."""
    return f"metric:{name}" in region._cache


def prepare(region: Region, costs: tuple[str, ...] = COSTS) -> None:
    """Build now what the first queries would: snapping index, metrics, compiled search."""
    from gis.search import prepare as compile_search

    _searcher(region)
    for c in costs:
        _metric(region, c, None)
    compile_search()
    warm_up_assemble(region)
    snapper(region).prepare()


# --------------------------------------------------------------------------------------
# snapping
def snapper(region: Region, exclude_highways: tuple[str, ...] = ()) -> Snapper:
    """Return the region's :class:`~gis.snapping.Snapper`, built once.

    ``exclude_highways`` is accepted for compatibility; classes are excluded per query.
    """
    s = region._cache.get("snapper")
    if s is None:
        s = region._cache["snapper"] = Snapper.for_graph(region.graph)
    return s


def _road_label(graph: RoadGraph, name_idx: int, highway: str) -> str:
    name = str(graph.strings[name_idx])
    if name:
        return f"{name!r}"
    kind = highway.replace("_", " ").strip()  # fragments have no class: "road"
    return "an unnamed road" if kind in ("", "road") else f"an unnamed {kind} road"


def snap_point(
    region: Region,
    lat_deg: float,
    lon_deg: float,
    max_snap_m: float = MAX_SNAP_M,
    label: str = "point",
    snap_prevention: tuple[str, ...] = SNAP_PREVENTION,
) -> Snap:
    """Snap a point to the routable network (rules in the module docstring).

    Raises
    ------
    OutsideRegionError
        Not a valid coordinate, or outside the region's bounds.
    SnapDistanceError
        No connected road within ``max_snap_m``; the message gives the measured distance.
    DisconnectedRoadError
        The point lies on a road that is not connected to the network (a subclass of
        :class:`SnapDistanceError`); the message gives both distances.
    """
    lat_deg, lon_deg = float(lat_deg), float(lon_deg)
    if not (abs(lat_deg) <= 90 and abs(lon_deg) <= 180):  # also False for NaN and inf
        raise OutsideRegionError(f"{label} ({lat_deg}, {lon_deg}) is not a valid lat, lon")
    if not region.contains(lat_deg, lon_deg):
        lo0, la0, lo1, la1 = region.bounds_deg
        raise OutsideRegionError(
            f"{label} ({lat_deg:.6f}, {lon_deg:.6f}) (lat, lon) is outside region "
            f"{region.name!r} (lat {la0:.4f}..{la1:.4f}, lon {lo0:.4f}..{lo1:.4f})"
            + (OUTSIDE_REGION_HINT(lat_deg, lon_deg, region.name) if OUTSIDE_REGION_HINT else "")
        )
    if not (0 < max_snap_m <= MAX_SNAP_LIMIT_M):
        raise SnapDistanceError(
            f"max_snap_m must lie in (0, {MAX_SNAP_LIMIT_M:.0f}] m, got {max_snap_m}"
        )
    from gis.search import compiled_now

    g = region.graph
    c = snapper(region).query(
        lat_deg, lon_deg, max_snap_m, tuple(snap_prevention), compiled=compiled_now()
    )
    s = c.preferred if c.preferred is not None and c.preferred.distance_m <= max_snap_m else None
    if s is None and c.any_class is not None and c.any_class.distance_m <= max_snap_m:
        s = c.any_class
    where = f"{label} ({lat_deg:.6f}, {lon_deg:.6f}) (lat, lon)"
    frag = ""
    near_frag = c.fragment_m <= FRAGMENT_SNAP_M or s is None
    # the fragment is compared with the nearest connected road of *any* class: a point on a
    # connected motorway beside a disconnected piece is on the network, even though snap
    # prevention then snaps it to another class (issue #26 item 10)
    connected = [x for x in (s, c.any_class) if x is not None and x.distance_m <= max_snap_m]
    nearest_connected = min(connected, key=lambda x: x.distance_m) if connected else None
    if (
        near_frag
        and c.fragment >= 0
        and c.fragment_m + FRAGMENT_MARGIN_M
        < (nearest_connected.distance_m if nearest_connected else np.inf)
    ):
        f = c.fragment
        frag = (
            f"{where} is {c.fragment_m:.0f} m from "
            f"{_road_label(g, int(g.frag_name[f]), 'road')} (OSM way {int(g.frag_way_id[f])}), "
            f"which is not connected to the road network of region {region.name!r} (a "
            f"separate piece of {int(g.frag_piece_size[f])} road segment(s): gated, cut "
            "off by the map's edge, or reachable only through forbidden turns)"
        )
    if s is None:
        near = c.any_class
        if near is None or near.distance_m > c.radius_m:  # measure beyond the limit
            far = snapper(region).query(lat_deg, lon_deg, 1e6, ())
            near = far.any_class
        nearest = (
            f"is {near.distance_m:.0f} m from the nearest connected road, "
            f"{_road_label(g, int(g.edge_name[near.edge]), g.highway_of(near.edge))}, "
            f"of region {region.name!r}"
            if near is not None
            else f"has no connected road of region {region.name!r} near it"
        )
        msg = f"{where} {nearest} (max snap distance {max_snap_m:.0f} m)"
        if frag:
            msg = f"{msg}; it {frag[len(where) + 1 :]}"
        raise (DisconnectedRoadError if frag else SnapDistanceError)(
            msg + "; move the point nearer to a road or raise max_snap_m"
        )
    if frag:
        assert nearest_connected is not None  # s is, at least
        n = nearest_connected
        raise DisconnectedRoadError(
            f"{frag}; the nearest connected road, "
            f"{_road_label(g, int(g.edge_name[n.edge]), g.highway_of(n.edge))}, is "
            f"{n.distance_m:.0f} m away. Move the point onto a connected road (or within "
            f"{FRAGMENT_MARGIN_M:.0f} m of the fragment's distance to one)"
        )
    return s


# --------------------------------------------------------------------------------------
# search
def shortest_path(
    graph: RoadGraph, source: int, target: int, edge_cost: np.ndarray
) -> tuple[float, np.ndarray]:
    """Node-to-node uniform-cost search on the plain road graph, *without* turn rules.

    ``(total cost, edge ids)``; :class:`NoRouteError` if none. The baseline the benchmark
    compares :func:`route` with, and a lower bound of any turn-aware route's cost.
    """
    from gis._dijkstra import dijkstra_to_targets

    best, k, pred = dijkstra_to_targets(
        graph.indptr,
        graph.edge_v,
        np.asarray(edge_cost, float),
        np.array([source], dtype=np.int64),
        np.zeros(1),
        np.array([target], dtype=np.int64),
        np.zeros(1),
    )
    if k < 0:
        raise NoRouteError(f"no path from node {source} to node {target}")
    edges = []
    node = target
    while pred[node] >= 0 and node != source:
        e = int(pred[node])
        edges.append(e)
        node = int(graph.edge_u[e])
    return float(best), np.array(edges[::-1], dtype=np.int64)


def _index(region: Region) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-region lookups: states of each edge, states ending at each node."""
    ix = region._cache.get("route_index")
    if ix is None:
        g = region.graph
        s_edge = g.state_edge.astype(np.int64)
        by_edge = np.argsort(s_edge, kind="stable")
        se_ptr = np.zeros(g.n_edges + 1, dtype=np.int64)
        np.cumsum(np.bincount(s_edge, minlength=g.n_edges), out=se_ptr[1:])
        s_node = g.edge_v[s_edge]
        by_node = np.argsort(s_node, kind="stable")
        sn_ptr = np.zeros(g.n_nodes + 1, dtype=np.int64)
        np.cumsum(np.bincount(s_node, minlength=g.n_nodes), out=sn_ptr[1:])
        ix = region._cache["route_index"] = (se_ptr, by_edge, sn_ptr, by_node)
    return ix


def _endpoint(region: Region, snap: Snap, origin: bool) -> tuple[int, list[tuple[int, float]]]:
    """``(node or -1, [(state, fraction along its edge)])`` of a snapped endpoint."""
    g = region.graph
    se_ptr, by_edge, sn_ptr, by_node = _index(region)
    e, f = snap.edge, snap.fraction
    length = float(g.edge_length_m[e])
    node = -1
    if f * length <= NODE_SNAP_M:
        node = int(g.edge_u[e])
    elif (1.0 - f) * length <= NODE_SNAP_M:
        node = int(g.edge_v[e])
    if node >= 0:
        if origin:
            return node, [(k, 0.0) for k in range(int(g.indptr[node]), int(g.indptr[node + 1]))]
        return node, [(int(s), 1.0) for s in by_node[sn_ptr[node] : sn_ptr[node + 1]]]
    dirs = [(e, f)]
    if g.edge_twin[e] >= 0:
        dirs.append((int(g.edge_twin[e]), 1.0 - f))
    if origin:
        return -1, dirs
    return -1, [(int(s), fr) for d, fr in dirs for s in by_edge[se_ptr[d] : se_ptr[d + 1]]]


def route(
    region: Region,
    origin_latlon: tuple[float, float],
    dest_latlon: tuple[float, float],
    cost: str = "distance",
    edge_cost: np.ndarray | None = None,
    max_snap_m: float = MAX_SNAP_M,
    snap_prevention: tuple[str, ...] = SNAP_PREVENTION,
    labels: tuple[str, str] = ("origin", "destination"),
) -> Route:
    """Least-cost route between two points of a region that a car may drive.

    Parameters
    ----------
    region : Region
    origin_latlon, dest_latlon : (float, float)
        [deg] ``(lat, lon)`` WGS84.
    cost : str, default "distance"
        ``"distance"`` [m], ``"time"`` [s] (:mod:`gis.traveltime`), or a name registered
        with :func:`register_edge_cost`.
    edge_cost : ndarray, optional
        Per directed edge cost (shape ``(region.graph.n_edges,)``, finite, >= 0) to minimise
        instead, e.g. CO2 [g]; ``cost`` then only names it in the result. Searched without
        landmarks; register it for repeated queries.
    max_snap_m : float, default 500 m
        Maximum distance from each point to the nearest connected road (at most 5 km).
    snap_prevention : tuple of str, default ("motorway", "motorway_link")
        Road classes a point snaps to only if no other road is within ``max_snap_m``.
    labels : (str, str), default ("origin", "destination")
        What error messages call the two points (a leg between via points names them so).

    Returns
    -------
    Route

    Raises
    ------
    OutsideRegionError, SnapDistanceError, DisconnectedRoadError, SameEndpointsError,
    NoRouteError, BadCostError
    """
    g = region.graph
    cost_name, metric = _metric(region, cost, edge_cost)
    o = snap_point(
        region,
        origin_latlon[0],
        origin_latlon[1],
        max_snap_m=max_snap_m,
        label=labels[0],
        snap_prevention=snap_prevention,
    )
    d = snap_point(
        region,
        dest_latlon[0],
        dest_latlon[1],
        max_snap_m=max_snap_m,
        label=labels[1],
        snap_prevention=snap_prevention,
    )
    o_node, src = _endpoint(region, o, origin=True)
    d_node, dst = _endpoint(region, d, origin=False)
    # the same place: the same node, or one point of one road (an edge or its twin) within
    # SAME_PLACE_M; points close together on two different roads may still need a route
    # (a forbidden turn between them, a one-way pair)
    same_road = o.edge == d.edge or int(g.edge_twin[o.edge]) == d.edge
    same_node = o_node >= 0 and o_node == d_node
    apart_m = (
        float(distance_m(o.lon_deg, o.lat_deg, d.lon_deg, d.lat_deg))
        if same_road or same_node
        else np.inf
    )
    if same_node or (same_road and apart_m < SAME_PLACE_M):
        raise SameEndpointsError(
            f"the origin ({origin_latlon[0]}, {origin_latlon[1]}) and the destination ({dest_latlon[0]}, "
            f"{dest_latlon[1]}) are the same place on the road of region {region.name!r} ({apart_m:.1f} m "
            "apart once on the road), so there is no trip to plan: choose a destination somewhere else"
        )
    var = metric.edge_cost
    se = g.state_edge
    best_cost, best = np.inf, None  # best: (edges, first fraction, last fraction)
    src_frac = {}
    for s, fs in src:
        src_frac[s] = fs
        for t, fd in dst:
            if s == t and fd >= fs and (fd - fs) * var[se[s]] < best_cost:
                best_cost, best = (fd - fs) * var[se[s]], (np.array([se[s]], np.int64), fs, fd)
    # the same arithmetic as one expression per state, in a few array operations
    src_state = np.array([s for s, _ in src], dtype=np.int64)
    src_cost = (1.0 - np.array([fs for _, fs in src])) * var[se[src_state]]
    tgt_state = np.array([t for t, _ in dst], dtype=np.int64)
    tgt_frac = np.array([fd for _, fd in dst])
    tgt_edge = se[tgt_state]
    tgt_off = (1.0 - tgt_frac) * var[tgt_edge]
    tgt_nodes = np.where(tgt_frac >= 1.0, g.edge_v[tgt_edge], g.edge_u[tgt_edge])
    total, k, path, arcs = _searcher(region).run_arcs(
        metric, src_state, src_cost, tgt_state, tgt_off, tgt_nodes
    )
    used_arcs: np.ndarray | None = None  # the search's turns, when its route is the best
    if k >= 0 and total < best_cost:
        best_cost = total
        best = (se[path].astype(np.int64), src_frac[int(path[0])], dst[k][1])
        used_arcs = arcs
    if best is None:
        raise NoRouteError(
            f"no route in region {region.name!r} from ({origin_latlon[0]}, {origin_latlon[1]}) "
            f"to ({dest_latlon[0]}, {dest_latlon[1]})"
        )
    return assemble(region, *best, used_arcs, cost_name, float(best_cost), o, d)
