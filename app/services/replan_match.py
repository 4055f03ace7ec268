"""Placing a progress report on the trip and checking it is plausible (matching by time,
the plan's eco clock; :mod:`app.services.replan`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.services.replan_context import (
    BACKTRACK_M,
    MAX_LATE_S,
    MAX_SPEED_FACTOR,
    OFF_ROUTE_M,
    POSITION_TOLERANCE_M,
    PlanContext,
    ProgressError,
)


def _candidates(ctx: PlanContext, lat_deg: float, lon_deg: float) -> tuple[np.ndarray, ...]:
    """Where a point could lie on the trip's polyline: (trip distance along the polyline [m],
    snapped lat, snapped lon, distance from the polyline [m]) of every local minimum of the
    distance to it within :data:`OFF_ROUTE_M` of the nearest one, in trip order.

    Out and back, every place is on the polyline once per leg (``2 x round_trips`` times),
    and near a turnaround twice close together: each is a candidate."""
    from gis.geodesy import LocalProjection

    proj = LocalProjection(lon_deg, lat_deg)
    x, y = proj.forward(ctx.lon_deg, ctx.lat_deg)
    ax, ay, bx, by = x[:-1], y[:-1], x[1:], y[1:]
    dx, dy = bx - ax, by - ay
    seg2 = dx * dx + dy * dy
    t = np.clip(
        np.where(seg2 > 0, -(ax * dx + ay * dy) / np.where(seg2 > 0, seg2, 1.0), 0.0), 0.0, 1.0
    )
    px, py = ax + t * dx, ay + t * dy
    off = np.hypot(px, py)
    along = ctx.poly_m[:-1] + t * (ctx.poly_m[1:] - ctx.poly_m[:-1])
    near = off <= float(off.min()) + OFF_ROUTE_M
    padded = np.concatenate(([np.inf], off, [np.inf]))
    local = (padded[1:-1] <= padded[:-2]) & (padded[1:-1] <= padded[2:])
    idx = np.flatnonzero(near & local)
    if idx.size > 1:  # one point per minimum (a vertex ends one segment and starts the next)
        idx = idx[np.concatenate(([True], np.diff(along[idx]) > 1.0))]
    lon_s, lat_s = proj.inverse(px[idx], py[idx])
    return along[idx], np.atleast_1d(lat_s), np.atleast_1d(lon_s), off[idx]


def _snap(
    ctx: PlanContext, lat_deg: float, lon_deg: float, last_m: float
) -> tuple[float, float, float, float]:
    """(trip distance [m], snapped lat, snapped lon, distance to the polyline [m]): the first
    candidate (:func:`_candidates`) ahead of ``last_m`` (less :data:`BACKTRACK_M`), for a
    report with no time (or along a detour, which has no laps)."""
    along, lat_s, lon_s, off = _candidates(ctx, lat_deg, lon_deg)
    ahead = np.flatnonzero(along >= last_m - BACKTRACK_M)
    k = int(ahead[0]) if ahead.size else int(np.argmin(off))
    return float(along[k]), float(lat_s[k]), float(lon_s[k]), float(off[k])


@dataclass(frozen=True)
class PreviousReport:
    """What the last stored revision of a plan says about where and when the vehicle was."""

    revision: int | None
    time_s: float
    distance_m: float | None  # along the trip [m] (road metres); None off the route
    late_s: float | None  # behind the plan's eco schedule [s]; None off the route
    lat_deg: float | None
    lon_deg: float | None
    arrived: bool = False
    equivalence_factor: float | None = None  # the factor it was given (the next one's guess)

    @classmethod
    def of(cls, rev: dict[str, Any] | None) -> PreviousReport | None:
        """From a stored revision (``Store.last_revision``), or None."""
        if not rev or rev.get("time_s") is None:
            return None
        pos = rev.get("position") or {}
        sched = rev.get("schedule") or {}
        d = pos.get("distance_m")
        return cls(
            revision=rev.get("revision"),
            time_s=float(rev["time_s"]),
            distance_m=None if d is None else float(d),
            late_s=None if sched.get("late_s") is None else float(sched["late_s"]),
            lat_deg=pos.get("lat_deg"),
            lon_deg=pos.get("lon_deg"),
            arrived=rev.get("status") == "arrived",
            equivalence_factor=rev.get("equivalence_factor"),
        )

    @property
    def label(self) -> str:
        return "the previous report" + (
            "" if self.revision is None else f" (revision {self.revision})"
        )


def _max_speed_mps(ctx: PlanContext) -> float:
    """The fastest average a vehicle can make between reports: :data:`MAX_SPEED_FACTOR` x the
    trip's highest limit [m/s]."""
    cap = np.asarray(ctx.road.speed_cap_mps, dtype=float)
    cap = cap[np.isfinite(cap)]
    return MAX_SPEED_FACTOR * float(cap.max() if cap.size else 40.0)


def _reach_error(
    ctx: PlanContext, d_from: float, d_to: float, dt_s: float, since: str, what: str
) -> str | None:
    """Why the vehicle cannot have driven from ``d_from`` to ``d_to`` [m along the trip] in
    ``dt_s`` [s], or None if it can (to within :data:`POSITION_TOLERANCE_M`)."""
    v_max = _max_speed_mps(ctx)
    gap = d_to - d_from
    if gap <= POSITION_TOLERANCE_M + v_max * max(dt_s, 0.0):
        return None
    speed = f"{gap / dt_s:.1f} m/s" if dt_s > 0 else "an instant"
    return (
        f"{what}: {gap / 1000:.2f} km along the trip in {dt_s:.0f} s {since} ({speed}), more "
        f"than the {v_max:.0f} m/s ({MAX_SPEED_FACTOR:g} x the trip's highest limit) a vehicle "
        "can average; check the position and time_s (seconds since the trip started)"
    )


def _match(
    ctx: PlanContext,
    lat_deg: float,
    lon_deg: float,
    time_s: float,
    prev: PreviousReport | None,
) -> tuple[float, float, float, float]:
    """Place a lat/lon report on the trip using its time (module docstring, "matching").

    Of the candidates (:func:`_candidates`), those the vehicle can have reached: not more than
    :data:`BACKTRACK_M` behind the previous report, and not farther from it (from the start at
    0 s if there is none) than :func:`_max_speed_mps` allows in the time between. Of those,
    the one at which the vehicle's lateness against the plan's eco schedule changed least
    since the previous report (0 at the start): a vehicle keeps to its schedule, or drifts
    from it slowly, while the other laps through the same place are minutes of schedule
    away. Returns (trip distance along the polyline [m], snapped lat, snapped lon, distance
    from the polyline [m]); raises :class:`ProgressError` when no candidate is reachable.
    """
    along, lat_s, lon_s, off = _candidates(ctx, lat_deg, lon_deg)
    d_road = np.array([_poly_to_road_m(ctx, a) for a in along])
    base_d = 0.0 if prev is None or prev.distance_m is None else prev.distance_m
    base_t = 0.0 if prev is None or prev.distance_m is None else prev.time_s
    base_late = 0.0 if prev is None or prev.late_s is None else prev.late_s
    on_trip = prev is None or prev.distance_m is not None  # a detour has no trip distance
    ok = np.ones(along.size, dtype=bool)
    why = []
    if on_trip:
        dt = time_s - base_t
        for j, d in enumerate(d_road):
            if d < base_d - BACKTRACK_M:
                ok[j] = False
                why.append(f"{d / 1000:.2f} km (behind)")
            elif _reach_error(ctx, base_d, d, dt, "", "") is not None:
                ok[j] = False
                why.append(f"{d / 1000:.2f} km ({(d - base_d) / max(dt, 1e-9):.0f} m/s)")
    if not ok.any() and float(off.min()) > OFF_ROUTE_M:
        ok[:] = True  # off the route (a detour): the straight-line check has passed it
    if not ok.any():
        since = (
            "from the start at 0 s"
            if prev is None
            else f"from {prev.label} at {base_d / 1000:.2f} km, {time_s - base_t:.0f} s before"
        )
        raise ProgressError(
            f"the position ({lat_deg:.6f}, {lon_deg:.6f}) lies on the trip at {', '.join(why)} "
            f"{since}: the vehicle can be at none of these at {time_s:.0f} s (at most "
            f"{_max_speed_mps(ctx):.0f} m/s, {MAX_SPEED_FACTOR:g} x the trip's highest limit, "
            f"and not more than {BACKTRACK_M:.0f} m back); check the position and time_s "
            "(seconds since the trip started)"
        )
    idx = np.flatnonzero(ok)
    late = np.array([time_s - _eco_at(ctx, float(d_road[j]))[1] for j in idx])
    k = int(idx[np.argmin(np.abs(late - base_late))])
    return float(along[k]), float(lat_s[k]), float(lon_s[k]), float(off[k])


def _poly_to_road_m(ctx: PlanContext, d_poly: float) -> float:
    return d_poly * ctx.road.length_m / float(ctx.poly_m[-1]) if ctx.poly_m[-1] > 0 else 0.0


def _plan_clock(ctx: PlanContext) -> tuple[np.ndarray, np.ndarray]:
    """The plan's eco schedule at its DP nodes: arrival and departure times [s] (departure =
    arrival + the dwell there). Between nodes the speed changes at constant acceleration, so a
    segment takes ``2 ds / (v_i + v_{i+1})``."""
    if ctx.clock is not None:  # the plan's, computed once per context
        return ctx.clock
    e = ctx.eco
    seg_t = 2 * np.diff(e.distance_m) / np.maximum(e.speed_mps[:-1] + e.speed_mps[1:], 1e-9)
    dwell = np.asarray(ctx.road.dwell_s, dtype=float)
    t_arr = np.concatenate(([0.0], np.cumsum(seg_t + dwell[:-1])))
    ctx.clock = (t_arr, t_arr + dwell)
    return ctx.clock


def _eco_at(ctx: PlanContext, d_road: float, *, depart: bool = False) -> tuple[float, float]:
    """The plan's eco speed [m/s] and time [s] at a trip distance.

    The time is exact for the plan's constant-acceleration segments: from the departure at
    node ``i``, ``t = t_dep,i + 2 (d - s_i) / (v_i + v(d))`` with ``v(d)^2`` linear in ``d``.
    At a node that is a stop it is the arrival there, or with ``depart`` the departure (after
    its dwell)."""
    e = ctx.eco
    s, v = e.distance_m, e.speed_mps
    d = float(np.clip(d_road, s[0], s[-1]))
    t_arr, t_dep = _plan_clock(ctx)
    i = int(np.clip(np.searchsorted(s, d, side="right") - 1, 0, s.size - 2))
    if d >= s[i + 1] - 1e-9:  # on node i + 1 (the end)
        i, d = i + 1, float(s[i + 1])
    if d <= s[i] + 1e-9:  # on a node
        return float(v[i]), float(t_dep[i] if depart else t_arr[i])
    f = (d - s[i]) / (s[i + 1] - s[i])
    v_d = math.sqrt(max((1 - f) * v[i] ** 2 + f * v[i + 1] ** 2, 0.0))
    return v_d, float(t_dep[i] + 2 * (d - s[i]) / max(v[i] + v_d, 1e-9))


def check_time(ctx: PlanContext, time_s: float | None, prev: PreviousReport | None) -> None:
    """Refuse a time before the start or before the previous report's."""
    if time_s is None:
        return
    if not math.isfinite(time_s) or time_s < 0:
        raise ProgressError(
            f"time_s must be the seconds since the trip started (>= 0); got {time_s}"
        )
    if prev is not None and time_s < prev.time_s - 1e-6:
        raise ProgressError(
            f"time_s {time_s:g} s is before {prev.label}'s {prev.time_s:g} s: reports come in "
            "the order they are made and time_s counts from the trip's start; send the current "
            "time since the start"
        )


def check_distance(
    ctx: PlanContext, distance_m: float, time_s: float | None, prev: PreviousReport | None
) -> None:
    """Refuse a distance along the trip the vehicle cannot have reached (or gone back from)."""
    d0, t0, since = 0.0, 0.0, "since the start"
    if prev is not None and prev.distance_m is not None:
        d0, t0, since = prev.distance_m, prev.time_s, f"since {prev.label}"
        if distance_m < d0 - BACKTRACK_M:
            raise ProgressError(
                f"distance_m {distance_m:.0f} m is {d0 - distance_m:.0f} m behind {prev.label} "
                f"({d0:.0f} m): the distance along the trip only grows (more than "
                f"{BACKTRACK_M:.0f} m back is a wrong report); send the distance driven since "
                "the start"
            )
    if time_s is None:
        return
    err = _reach_error(
        ctx, d0, min(distance_m, ctx.road.length_m), time_s - t0, since, "distance_m"
    )
    if err is not None:
        raise ProgressError(err)


def check_straight_line(
    ctx: PlanContext,
    lat_deg: float,
    lon_deg: float,
    time_s: float | None,
    prev: PreviousReport | None,
) -> None:
    """Refuse a lat/lon farther in a straight line from the previous report's (or from the
    origin at 0 s) than the vehicle can have driven since: the road is never shorter."""
    from gis.geodesy import distance_m as geo_distance_m

    if time_s is None:
        return
    if prev is not None and prev.lat_deg is not None and prev.lon_deg is not None:
        lat0, lon0, t0, since = prev.lat_deg, prev.lon_deg, prev.time_s, f"at {prev.label}"
    else:
        lat0, lon0, t0, since = (
            float(ctx.lat_deg[0]),
            float(ctx.lon_deg[0]),
            0.0,
            "at the start (the trip's origin)",
        )
    gap = float(geo_distance_m(lon0, lat0, lon_deg, lat_deg))
    v_max = _max_speed_mps(ctx)
    dt = time_s - t0
    if gap > POSITION_TOLERANCE_M + v_max * max(dt, 0.0):
        speed = f"{gap / dt:.1f} m/s" if dt > 0 else "no time at all"
        raise ProgressError(
            f"the position ({lat_deg:.6f}, {lon_deg:.6f}) is {gap / 1000:.2f} km in a straight line "
            f"from where the vehicle was {since}, {dt:.0f} s before ({speed}), more than the "
            f"{v_max:.0f} m/s ({MAX_SPEED_FACTOR:g} x the trip's highest limit) a vehicle can "
            "average; check the position and time_s (seconds since the trip started)"
        )


def check_late(ctx: PlanContext, d_road: float, time_s: float) -> None:
    """Refuse a report so far behind the plan's schedule that it is not this trip any more."""
    late = time_s - _eco_at(ctx, d_road)[1]
    limit = max(MAX_LATE_S, ctx.time_budget_s)
    if late > limit:
        raise ProgressError(
            f"time_s {time_s:.0f} s puts the vehicle {late / 3600:.1f} h behind the plan's "
            f"schedule at {d_road / 1000:.2f} km along the trip, more than the "
            f"{limit / 3600:.1f} h a trip may fall behind and still be re-planned: check "
            "time_s (seconds since this trip started), or plan the trip again (POST /v1/plans)"
        )
