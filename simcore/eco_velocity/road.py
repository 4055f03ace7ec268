"""The eco DP's road: grid constants, errors, the road and result types, the road builders.

Split from the former ``simcore/eco_velocity.py`` (issue #22 item 5); the notes are the
package's, :mod:`simcore.eco_velocity`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from simcore.cycles import DriveCycle
from simcore.errors import SimcoreError

if TYPE_CHECKING:
    from simcore.velocity import DriverParams


#: Default distance step of the DP grid [m] (resolution study in docs/benchmarks.md).
DISTANCE_STEP_M = 10.0
#: Default step of the specific kinetic energy v^2/2 [J/kg]: 0.125 m/s^2 per 10 m step.
KINETIC_STEP_J_PER_KG = 1.25
#: Steps of the cost surface H(v, P).
SURFACE_SPEED_STEP_MPS = 0.5
SURFACE_POWER_STEP_W = 1000.0
#: Half-width of the tube [J/kg] around the twice-coarser grid's profile within which the
#: default grid is solved (module Notes; tube against whole grid in docs/benchmarks.md).
TUBE_J_PER_KG = 20.0
#: Below this many transition cells the whole grid is solved (as fast as the tube, and exact).
TUBE_MIN_CELLS = 3_000_000
#: Times the tube may double when the profile touches its edge (or misses the budget inside it).
TUBE_WIDENINGS = 2
#: The price search may leave this fraction of the budget unused, at most
#: ``time_tolerance_s`` (0.5 s): on a 105 s road 0.5 s unused was 1 % of CO2 unsaved.
TIME_TOLERANCE_FRACTION = 2e-4
#: Roads whose default grid has at most this many transition cells / k^2 are solved on a grid
#: k times finer in both steps (k <= SHORT_ROAD_MAX_REFINE; :func:`short_road_refinement`).
SHORT_ROAD_CELLS = 6_000_000
SHORT_ROAD_MAX_REFINE = 4
#: The coarse solve only centres the tube: its price search stops earlier.
COARSE_PRICE_TOLERANCE = 1e-2
COARSE_TIME_TOLERANCE_S = 5.0
COARSE_COST_TOLERANCE = 5e-3
#: A time price so high that the solve is the minimum-time profile [g/s].
MIN_TIME_PRICE_G_PER_S = 1e7


class EcoVelocityError(ValueError):
    """An eco-velocity problem that cannot be set up (the message says what to change)."""


class TimeBudgetError(SimcoreError, EcoVelocityError):
    """The time budget is shorter than the fastest profile within the limits.

    A user's error: a larger ``time_slack`` fixes it (:class:`EcoVelocityError` itself is a
    caller's bug).
    """

    problem_type = "eco-time-budget"
    title = "Time budget too short"


@dataclass(frozen=True)
class EcoRoad:
    r"""The road on the DP's distance grid.

    Attributes
    ----------
    distance_m : (N,) [m] node positions, strictly increasing, from 0.
    speed_cap_mps : (N-1,) [m/s] the lowest limit anywhere on each segment, its ends included.
    node_cap_mps : (N,) [m/s] the limit at each node (inf at stops, where speed is 0).
    inner_segment, inner_fraction, inner_cap_mps : (K,) the limits inside the segments: at
        fraction ``inner_fraction`` of segment ``inner_segment`` (sorted) the speed may not
        exceed ``inner_cap_mps``. With constant acceleration :math:`v^2` is linear in distance,
        so each is the exact linear constraint
        :math:`(1-f)\,v_i^2 + f\,v_{i+1}^2 \le v_{cap}^2` on the two node speeds.
    grade : (N-1,) [-] mean grade of each segment.
    stop : (N,) bool, speed 0 at this node (the ends and every mandatory stop).
    dwell_s : (N,) [s] standing time at each node (0 where not a stop).
    profile_distance_m, profile_grade : the input profile's grade, for the 1 Hz cycle.
    """

    distance_m: np.ndarray
    speed_cap_mps: np.ndarray
    node_cap_mps: np.ndarray
    inner_segment: np.ndarray
    inner_fraction: np.ndarray
    inner_cap_mps: np.ndarray
    grade: np.ndarray
    stop: np.ndarray
    dwell_s: np.ndarray
    profile_distance_m: np.ndarray
    profile_grade: np.ndarray

    @property
    def length_m(self) -> float:
        """Length of the road [m]."""
        return float(self.distance_m[-1] - self.distance_m[0])

    @property
    def dwell_total_s(self) -> float:
        """Total dwell at the stops [s]."""
        return float(np.sum(self.dwell_s))

    def round_trip(self) -> EcoRoad:
        """Out and back on the same road (as :meth:`simcore.cycles.DriveCycle.round_trip`).

        The return leg mirrors the nodes, caps, stops and dwells, with the grade's sign flipped; the
        turnaround is a stop (no dwell).
        """
        length = self.length_m
        d = self.distance_m
        pd = self.profile_distance_m
        n_seg = d.size - 1
        return EcoRoad(
            distance_m=np.concatenate((d, 2 * length - d[-2::-1])),
            speed_cap_mps=np.concatenate((self.speed_cap_mps, self.speed_cap_mps[::-1])),
            node_cap_mps=np.concatenate((self.node_cap_mps, self.node_cap_mps[-2::-1])),
            inner_segment=np.concatenate(
                (self.inner_segment, 2 * n_seg - 1 - self.inner_segment[::-1])
            ),
            inner_fraction=np.concatenate((self.inner_fraction, 1.0 - self.inner_fraction[::-1])),
            inner_cap_mps=np.concatenate((self.inner_cap_mps, self.inner_cap_mps[::-1])),
            grade=np.concatenate((self.grade, -self.grade[::-1])),
            stop=np.concatenate((self.stop, self.stop[-2::-1])),
            dwell_s=np.concatenate((self.dwell_s, self.dwell_s[-2::-1])),
            profile_distance_m=np.concatenate((pd, 2 * length - pd[-2::-1])),
            profile_grade=np.concatenate((self.profile_grade, -self.profile_grade[-2::-1])),
        )

    def repeat(self, n: int) -> EcoRoad:
        """Return the road driven ``n`` times in a row (each end a stop without dwell)."""
        if n < 1:
            raise EcoVelocityError(f"repeat needs n >= 1, got {n}")
        length = self.length_m
        d, pd = self.distance_m, self.profile_distance_m
        n_seg = d.size - 1
        return EcoRoad(
            distance_m=np.concatenate([d] + [k * length + d[1:] for k in range(1, n)]),
            speed_cap_mps=np.tile(self.speed_cap_mps, n),
            node_cap_mps=np.concatenate([self.node_cap_mps] + [self.node_cap_mps[1:]] * (n - 1)),
            inner_segment=np.concatenate([self.inner_segment + k * n_seg for k in range(n)]),
            inner_fraction=np.tile(self.inner_fraction, n),
            inner_cap_mps=np.tile(self.inner_cap_mps, n),
            grade=np.tile(self.grade, n),
            stop=np.concatenate([self.stop] + [self.stop[1:]] * (n - 1)),
            dwell_s=np.concatenate([self.dwell_s] + [self.dwell_s[1:]] * (n - 1)),
            profile_distance_m=np.concatenate([pd] + [k * length + pd[1:] for k in range(1, n)]),
            profile_grade=np.concatenate([self.profile_grade] + [self.profile_grade[1:]] * (n - 1)),
        )

    def then(self, other: EcoRoad) -> EcoRoad:
        """Join ``other`` after this road (its start joins this road's end; both must be stops)."""
        if not (self.stop[-1] and other.stop[0]):
            raise EcoVelocityError(
                "roads join only at a stop (the end of one, the start of the next)"
            )
        off = self.length_m
        n_seg = self.distance_m.size - 1
        dwell_join = self.dwell_s.copy()
        dwell_join[-1] = max(dwell_join[-1], float(other.dwell_s[0]))
        return EcoRoad(
            distance_m=np.concatenate((self.distance_m, off + other.distance_m[1:])),
            speed_cap_mps=np.concatenate((self.speed_cap_mps, other.speed_cap_mps)),
            node_cap_mps=np.concatenate((self.node_cap_mps, other.node_cap_mps[1:])),
            inner_segment=np.concatenate((self.inner_segment, other.inner_segment + n_seg)),
            inner_fraction=np.concatenate((self.inner_fraction, other.inner_fraction)),
            inner_cap_mps=np.concatenate((self.inner_cap_mps, other.inner_cap_mps)),
            grade=np.concatenate((self.grade, other.grade)),
            stop=np.concatenate((self.stop, other.stop[1:])),
            dwell_s=np.concatenate((dwell_join, other.dwell_s[1:])),
            profile_distance_m=np.concatenate(
                (self.profile_distance_m, off + other.profile_distance_m[1:])
            ),
            profile_grade=np.concatenate((self.profile_grade, other.profile_grade[1:])),
        )

    def head(self, to_m: float) -> EcoRoad:
        """Return the road up to the node nearest ``to_m`` (a horizon; its end may be no stop)."""
        d = self.distance_m
        k = int(np.clip(np.argmin(np.abs(d - to_m)), 1, d.size - 1))
        sel = self.inner_segment < k
        pmask = self.profile_distance_m <= d[k]
        pd = np.concatenate((self.profile_distance_m[pmask], [d[k]]))
        pg = np.concatenate(
            (
                self.profile_grade[pmask],
                [np.interp(d[k], self.profile_distance_m, self.profile_grade)],
            )
        )
        keep = np.concatenate((np.diff(pd) > 0, [True]))
        return EcoRoad(
            distance_m=d[: k + 1].copy(),
            speed_cap_mps=self.speed_cap_mps[:k].copy(),
            node_cap_mps=self.node_cap_mps[: k + 1].copy(),
            inner_segment=self.inner_segment[sel],
            inner_fraction=self.inner_fraction[sel],
            inner_cap_mps=self.inner_cap_mps[sel],
            grade=self.grade[:k].copy(),
            stop=self.stop[: k + 1].copy(),
            dwell_s=self.dwell_s[: k + 1].copy(),
            profile_distance_m=pd[keep],
            profile_grade=pg[keep],
        )

    def coarsened(self) -> EcoRoad:
        """Return the road on a grid twice as coarse: every other node between stops dropped.

        Stops, the ends, the only node between two stops and every other node counted from
        the last stop stay; two segments
        join into one. A dropped node's limit becomes a limit inside the joined segment (an
        exact constraint, see the class docstring), the limits inside keep their positions,
        and the grade is the length-weighted mean (the exact integral). The coarse grid's
        constant-acceleration motions are those of the fine grid that keep one acceleration
        over both halves (exactly where the halves are equal and the coarse kinetic-energy step
        is twice the fine one: the middle node's energy is then on the fine grid), so a coarse
        profile is, to within that rounding, one of the fine grid's (the first solve of the
        tube search in :func:`eco_velocity`).
        """
        d = self.distance_m
        n = d.size
        idx = np.arange(n)
        last_stop = np.maximum.accumulate(np.where(self.stop, idx, 0))
        keep = self.stop | ((idx - last_stop) % 2 == 0)
        keep[1:-1] |= self.stop[:-2] & self.stop[2:]  # the only node between two stops stays
        keep[0] = keep[-1] = True
        kept = np.flatnonzero(keep)
        seg_of = np.searchsorted(kept, np.arange(n - 1), side="right") - 1
        length = np.diff(d[kept])
        grade = (
            np.bincount(seg_of, weights=self.grade * np.diff(d), minlength=kept.size - 1) / length
        )
        fine_len = np.diff(d)
        s_in = d[self.inner_segment] + self.inner_fraction * fine_len[self.inner_segment]
        drop = np.flatnonzero(~keep)
        pos = np.concatenate((s_in, d[drop]))
        cap = np.concatenate((self.inner_cap_mps, self.node_cap_mps[drop]))
        seg = np.concatenate((seg_of[self.inner_segment], seg_of[drop]))
        fin = np.isfinite(cap)
        pos, cap, seg = pos[fin], cap[fin], seg[fin]
        frac = (pos - d[kept][seg]) / length[seg]
        order = np.lexsort((frac, seg))
        node_cap = self.node_cap_mps[kept]
        seg_cap = np.minimum(node_cap[:-1], node_cap[1:])
        if seg.size:
            np.minimum.at(seg_cap, seg, cap)
        return EcoRoad(
            distance_m=d[kept].copy(),
            speed_cap_mps=seg_cap,
            node_cap_mps=node_cap.copy(),
            inner_segment=seg[order].astype(np.int64),
            inner_fraction=frac[order],
            inner_cap_mps=cap[order],
            grade=grade,
            stop=self.stop[kept].copy(),
            dwell_s=self.dwell_s[kept].copy(),
            profile_distance_m=self.profile_distance_m,
            profile_grade=self.profile_grade,
        )

    def tail(self, from_m: float, speed_mps: float = 0.0) -> tuple[EcoRoad, float]:
        """Return the road from ``from_m`` on, re-based to 0 (for re-planning), and the exact cut.

        The cut moves to the nearest node (so segment caps and stops stay as they were);
        ``speed_mps`` is not used here but documents that a re-plan starts moving: the first
        node of the tail is not a stop unless it was one.
        """
        d = self.distance_m
        k = int(np.clip(np.argmin(np.abs(d - from_m)), 0, d.size - 2))
        cut = float(d[k])
        pmask = self.profile_distance_m >= cut
        pd = np.concatenate(([cut], self.profile_distance_m[pmask])) - cut
        pg = np.concatenate(
            (
                [np.interp(cut, self.profile_distance_m, self.profile_grade)],
                self.profile_grade[pmask],
            )
        )
        keep = np.concatenate(([True], np.diff(pd) > 0))
        stop = self.stop[k:].copy()
        dwell = self.dwell_s[k:].copy()
        dwell[0] = 0.0
        sel = self.inner_segment >= k
        return EcoRoad(
            distance_m=d[k:] - cut,
            speed_cap_mps=self.speed_cap_mps[k:].copy(),
            node_cap_mps=self.node_cap_mps[k:].copy(),
            inner_segment=self.inner_segment[sel] - k,
            inner_fraction=self.inner_fraction[sel],
            inner_cap_mps=self.inner_cap_mps[sel],
            grade=self.grade[k:].copy(),
            stop=stop,
            dwell_s=dwell,
            profile_distance_m=pd[keep],
            profile_grade=pg[keep],
        ), cut


@dataclass(frozen=True)
class EcoVelocity:
    r"""An eco-velocity profile and how it was found.

    ``distance_m``/``speed_mps`` are the DP nodes (speed varies with constant acceleration
    between them); ``cycle`` is the same motion sampled at 1 Hz, ``sample_distance_m`` the
    exact position of each sample. ``trip_time_s`` is the exact
    time (moving + dwell), ``time_budget_s`` the limit it was held to (None: no limit),
    ``min_time_s`` the fastest profile on the grid. ``time_price_g_per_s`` is the Lagrange
    weight :math:`\mu`, ``co2_model_g`` the DP's own estimate (the strategies' 1 Hz replay is
    the number to report).
    """

    cycle: DriveCycle
    sample_distance_m: np.ndarray
    distance_m: np.ndarray
    speed_mps: np.ndarray
    trip_time_s: float
    time_budget_s: float | None
    min_time_s: float
    time_budget_met: bool
    time_price_g_per_s: float
    equivalence_factor: float
    co2_model_g: float
    solves: int
    compute_time_s: float
    options: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """Return the JSON-friendly headline of the solve (times [s], CO2 [g], prices, counts)."""
        return {
            "trip_time_s": self.trip_time_s,
            "time_budget_s": self.time_budget_s,
            "min_time_s": self.min_time_s,
            "time_budget_met": self.time_budget_met,
            "time_price_g_per_s": self.time_price_g_per_s,
            "equivalence_factor": self.equivalence_factor,
            "co2_model_g": self.co2_model_g,
            "solves": self.solves,
            "compute_time_s": self.compute_time_s,
            **self.options,
        }


# ---- the road ----------------------------------------------------------------------------------
def eco_road_from_constraints(
    fine_distance_m: Any,
    fine_cap_mps: Any,
    stop_distance_m: Any,
    stop_dwell_s: Any,
    profile_distance_m: Any,
    profile_grade: Any,
    distance_step_m: float = DISTANCE_STEP_M,
) -> EcoRoad:
    """Put speed caps, stops and grade on the DP grid.

    Parameters
    ----------
    fine_distance_m, fine_cap_mps : (n,) [m], [m/s]
        Caps at fine points (e.g. the predictor's 2 m grid), the speed bound at each point;
        values at stops are ignored (``inf`` means no cap). The route runs from
        ``fine_distance_m[0]`` to ``fine_distance_m[-1]``.
    stop_distance_m, stop_dwell_s : (m,) [m], [s]
        Mandatory stops and their standing time, the ends included or not (they are added).
    profile_distance_m, profile_grade : (p,) [m], [-]
        The road grade (mean grade per segment is its exact integral over the segment).
    distance_step_m : float [m]
        Node spacing. Nodes within half a step of a stop are dropped, so segments are
        0.5-1.5 steps long; two stops with no node between get a node half-way.

    Notes
    -----
    Nodes are fine points (uniform nodes snap to the nearest), so each node keeps its own cap
    and every fine point inside a segment becomes one exact linear constraint on the squared
    node speeds (see :class:`EcoRoad`): the DP's constant-acceleration motion respects every
    fine cap, with no cap smeared over a segment.
    """
    fs = np.asarray(fine_distance_m, dtype=float)
    fc = np.asarray(fine_cap_mps, dtype=float)
    if fs.ndim != 1 or fs.size < 2 or fc.shape != fs.shape:
        raise EcoVelocityError(
            "fine_distance_m and fine_cap_mps must be 1-D arrays of equal length >= 2"
        )
    if not distance_step_m > 0 or not math.isfinite(distance_step_m):
        raise EcoVelocityError(f"distance_step_m must be > 0, got {distance_step_m}")
    s0, s1 = float(fs[0]), float(fs[-1])
    if not s1 > s0:
        raise EcoVelocityError("the route has zero length")
    zs = np.concatenate(([s0], np.asarray(stop_distance_m, dtype=float).ravel(), [s1]))
    zd = np.concatenate(([0.0], np.asarray(stop_dwell_s, dtype=float).ravel(), [0.0]))
    if zs.size != zd.size:
        raise EcoVelocityError("stop_distance_m and stop_dwell_s must have the same length")
    zs = np.clip(zs, s0, s1)
    all_stops = zs.copy()
    order = np.argsort(zs, kind="stable")
    zs, zd = zs[order], zd[order]
    # merge stops closer than a quarter step (the DP cannot stop, launch and stop again there)
    keep = np.concatenate(([True], np.diff(zs) > 0.25 * distance_step_m))
    gid = np.cumsum(keep) - 1
    merged_d = np.zeros(int(keep.sum()))
    np.maximum.at(merged_d, gid, zd)
    zs = zs[keep]
    zs[0], zs[-1] = s0, s1
    if zs.size < 2:
        zs = np.array([s0, s1])
        merged_d = np.array([merged_d[0], 0.0])
    zd = merged_d
    # stops must be fine points: insert any that are not (cap: the lower neighbour's)
    fcap = fc.copy()
    missing = zs[~np.isin(zs, fs)]
    if missing.size:
        k = np.searchsorted(fs, missing)
        neigh = np.minimum(fcap[np.clip(k - 1, 0, fs.size - 1)], fcap[np.clip(k, 0, fs.size - 1)])
        fs = np.insert(fs, k, missing)
        fcap = np.insert(fcap, k, neigh)
    at_stop = np.isin(fs, all_stops)  # merged stops included: no cap of their own
    fcap[at_stop] = np.inf
    n_uni = max(int(math.ceil((s1 - s0) / distance_step_m)), 1)
    uni = np.linspace(s0, s1, n_uni + 1)[1:-1]
    if uni.size:  # snapped to fine points, so that every node has its own cap
        j = np.clip(np.searchsorted(fs, uni), 1, fs.size - 1)
        uni = np.where(uni - fs[j - 1] <= fs[j] - uni, fs[j - 1], fs[j])
    near = (
        np.abs(uni[:, None] - zs[None, :]).min(axis=1) < 0.5 * distance_step_m
        if uni.size
        else np.zeros(0, bool)
    )
    uni = uni[~near]
    nodes = np.unique(np.concatenate((zs, uni)))
    # a node between any two adjacent stops (the fine point nearest the middle)
    pos = np.searchsorted(nodes, zs)
    gap = np.flatnonzero(np.diff(pos) == 1)
    if gap.size:
        mids = 0.5 * (zs[gap] + zs[gap + 1])
        j = np.clip(np.searchsorted(fs, mids), 1, fs.size - 1)
        mids = np.where(mids - fs[j - 1] <= fs[j] - mids, fs[j - 1], fs[j])
        nodes = np.unique(np.concatenate((nodes, mids[~np.isin(mids, zs)])))
    stop = np.isin(nodes, zs)
    dwell = np.zeros(nodes.size)
    dwell[np.searchsorted(nodes, zs)] = zd
    node_idx = np.searchsorted(fs, nodes)
    node_cap = fcap[node_idx]
    node_cap[stop] = np.inf
    fine_seg = np.searchsorted(nodes, fs, side="right") - 1
    inner = (
        ~np.isin(np.arange(fs.size), node_idx)
        & np.isfinite(fcap)
        & (fine_seg >= 0)
        & (fine_seg < nodes.size - 1)
    )
    inner_seg = fine_seg[inner]
    inner_frac = (fs[inner] - nodes[inner_seg]) / (nodes[inner_seg + 1] - nodes[inner_seg])
    inner_cap = fcap[inner]
    if np.any(inner_cap <= 0) or np.any(node_cap <= 0):
        bad = nodes[inner_seg[inner_cap <= 0]] if np.any(inner_cap <= 0) else nodes[node_cap <= 0]
        raise EcoVelocityError(f"speed cap <= 0 away from a stop near {bad[0] - s0:.0f} m")
    seg_cap = np.minimum(node_cap[:-1], node_cap[1:])
    if inner_seg.size:
        np.minimum.at(seg_cap, inner_seg, inner_cap)
    pd = np.asarray(profile_distance_m, dtype=float)
    pg = np.asarray(profile_grade, dtype=float)
    grade = _segment_mean(pd, pg, nodes)
    return EcoRoad(
        distance_m=nodes - s0,
        speed_cap_mps=seg_cap,
        node_cap_mps=node_cap,
        inner_segment=inner_seg.astype(np.int64),
        inner_fraction=inner_frac,
        inner_cap_mps=inner_cap,
        grade=grade,
        stop=stop,
        dwell_s=dwell,
        profile_distance_m=pd - s0,
        profile_grade=pg,
    )


def _range_min(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min(x[lo[i]:hi[i]+1]) for each i (lo <= hi), by a sparse table."""
    n = x.size
    table = [x]
    k = 1
    while 2 * k <= n:
        prev = table[-1]
        table.append(np.minimum(prev[:-k], prev[k:]))
        k *= 2
    length = hi - lo + 1
    lev = np.floor(np.log2(np.maximum(length, 1))).astype(int)
    out = np.empty(lo.size)
    for lv in np.unique(lev):
        sel = lev == lv
        t = table[lv]
        out[sel] = np.minimum(t[lo[sel]], t[hi[sel] - (1 << lv) + 1])
    return out


def _segment_mean(pd: np.ndarray, pg: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Mean of the piecewise-linear grade over each node segment (exact integral)."""
    if pd.size < 2:
        return np.full(nodes.size - 1, float(pg[0]) if pg.size else 0.0)
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (pg[1:] + pg[:-1]) * np.diff(pd))))

    def integral(x: np.ndarray) -> np.ndarray:
        x = np.clip(x, pd[0], pd[-1])
        i = np.clip(np.searchsorted(pd, x, side="right") - 1, 0, pd.size - 2)
        gx = np.interp(x, pd, pg)
        return cum[i] + 0.5 * (pg[i] + gx) * (x - pd[i])

    return np.diff(integral(nodes)) / np.diff(nodes)


def eco_road(
    distance_m: Any,
    speed_limit_mps: Any,
    *,
    stop_distance_m: Any = (),
    stop_kind: Any = (),
    curvature_1_m: Any = None,
    grade: Any = None,
    turn_angle_deg: Any = None,
    driver: Any = "typical",
    seed: int | None = None,
    distance_step_m: float = DISTANCE_STEP_M,
) -> EcoRoad:
    """Return the eco DP's road from a road profile, with the predictor's own stops and caps.

    Same arguments as :func:`simcore.velocity.predict_velocity`. The caps are the predictor's
    target speeds with traffic factor 1 (posted limit, curve, turn and yield speeds of the
    driver's lateral acceleration); the stops are the full stops it makes (stop signs, every
    other signal by its deterministic rule, or the seeded draw) with their dwell.
    """
    from simcore.velocity import road_constraints

    c = road_constraints(
        distance_m,
        speed_limit_mps,
        stop_distance_m=stop_distance_m,
        stop_kind=stop_kind,
        curvature_1_m=curvature_1_m,
        grade=grade,
        turn_angle_deg=turn_angle_deg,
        driver=_full_limit_driver(driver),
        seed=seed,
    )
    return eco_road_from_constraints(
        c.distance_m,
        c.cap_mps,
        c.stop_distance_m,
        c.stop_dwell_s,
        c.profile_distance_m,
        c.profile_grade,
        distance_step_m,
    )


def _full_limit_driver(driver: Any) -> DriverParams:
    from simcore.velocity import DRIVER_PRESETS, DriverParams

    p = (
        driver
        if isinstance(driver, DriverParams)
        else DRIVER_PRESETS.get(str(driver).strip().lower())
    )
    if p is None:
        raise EcoVelocityError(
            f"unknown driver preset {driver!r}; valid presets: {', '.join(DRIVER_PRESETS)}"
        )
    return replace(p, traffic_factor=1.0)
