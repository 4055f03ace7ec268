"""Small revisions (issue #29 item 1): the compact form a re-plan is stored and sent in, its
exact expansion to the full revision, and the revisions' own retention.

A full revision (:func:`app.services.replan.progress`) is ~40 KB of JSON on the 315 North
plan: the SOC references (one point every 100 m of the rest of the trip, and eq. 4.6's 101),
the eco profile ahead at 1 Hz (distance, time, speed) and the GeoJSON of the whole rest of the
route. The compact form keeps every scalar field as it is (position, status, SOC, time,
equivalence factor, schedule, timings) and

* writes each of those arrays as a :func:`pack_ints` field (the eco profile's distances as
  residuals against the distance its speeds cover, :func:`pack_eco_distance`): the values are the full form's
  own rounded decimals (distance to 0.1 m, SOC to 1e-6, time to 0.1 s, speed to 1 mm/s), so
  as integers ``n`` with ``value = n / div`` they are exact; first differences as little-endian
  int32, byte-shuffled, zlib-compressed, base64. A client decodes one in a few lines
  (``numpy.cumsum`` of the int32 differences, divided by ``div``);
* refers to the plan for the rest of the route while the vehicle is on it
  (``rest.route = {"ref": "plan", "from_poly_m": ...}``: the plan's own polyline from there,
  ``GET /v1/plans/{id}/route``). A re-route's new geometry is not in the plan and stays inline.

:func:`expand_revision` rebuilds the full form from the compact one and the plan's
re-planning context exactly (tests/app/test_revisions_compact.py). Rows stored before
revision 0009 hold full revisions and are read as they are (:func:`is_compact`).

Retention (:func:`purge_revisions`, docs/DEPLOY.md "Revisions"): a revision is removed once it
is older than ``PHEV_REVISION_RETENTION_HOURS`` *and* not one of the last
``PHEV_REVISION_KEEP_LAST`` of its plan; the last revision of a plan is never removed (the next
report is checked against it). Plans themselves have their own retention (their revisions go
with them).
"""

from __future__ import annotations

import base64
import copy
import zlib
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy import and_, delete, func, select

from app.store.tables import revisions

if TYPE_CHECKING:
    from app.store import Store

__all__ = [
    "COMPACT",
    "compact_revision",
    "expand_revision",
    "get_revision",
    "is_compact",
    "pack_ints",
    "purge_revisions",
    "unpack_ints",
]

#: The ``detail`` of a compact revision (and of the encoding of its arrays).
COMPACT = "compact"
ENCODING = "zd32"  # first differences, int32 little-endian, byte-shuffled, zlib, base64

# the arrays of a full revision and the divisor of each (the full form's own rounding)
_ARRAYS: dict[str, dict[str, int]] = {
    "soc_reference": {"distance_m": 10, "soc": 1_000_000},
    "soc_reference_linear": {"distance_m": 10, "soc": 1_000_000},
    "eco_ahead": {"distance_m": 10, "time_s": 10, "speed_mps": 1000},
}


def pack_ints(values: list[float] | np.ndarray, div: int) -> dict[str, Any] | None:
    """``values`` (decimals with ``1/div`` resolution) as a compact field, or None if they are
    not exactly ``n / div`` for integers ``n`` (then the caller keeps the list)."""
    v = np.asarray(values, dtype=float)
    n = np.rint(v * div)
    if not np.array_equal(n / div, v) or (v.size and np.abs(n).max() > 2**52):
        return None
    data = _zpack(np.diff(n.astype(np.int64), prepend=np.int64(0)))  # shuffled byte lanes
    if data is None:
        return None
    return {"encoding": ENCODING, "div": div, "count": int(v.size), "data": data}


def _zpack(d: np.ndarray) -> str | None:
    """int64 values as int32 little-endian, byte-shuffled, zlib, base64 (None: out of range)."""
    if d.size and (d.max() > np.iinfo(np.int32).max or d.min() < np.iinfo(np.int32).min):
        return None
    raw = d.astype("<i4").view(np.uint8).reshape(-1, 4).T.tobytes()
    return base64.b64encode(zlib.compress(raw, 9)).decode("ascii")


def _zunpack(data: str, count: int) -> np.ndarray:
    raw = zlib.decompress(base64.b64decode(data))
    lanes = np.frombuffer(raw, dtype=np.uint8).reshape(4, count)
    return np.ascontiguousarray(lanes.T).view("<i4").ravel().astype(np.int64)


def _eco_step_dm(speed_mm_s: np.ndarray, time_ds: np.ndarray) -> np.ndarray:
    """The distance [dm] each 1 Hz step of the eco profile covers at its mean speed, in integers
    (what the distance residuals of ``zd32r`` are taken against)."""
    mean2 = speed_mm_s[:-1] + speed_mm_s[1:]  # 2 x mean speed [mm/s]
    return (mean2 * np.diff(time_ds) + 1000) // 2000  # [mm/s * ds / 2000 = dm]


def pack_eco_distance(
    distance_m: list[float], time_s: list[float], speed_mps: list[float]
) -> dict[str, Any] | None:
    """The eco profile's distances as their residuals against the distance the speeds cover
    between samples (``zd32r``: a few decimetres, where the distances themselves grow by
    metres), or None if any of the three is not exactly decimals of its resolution."""
    d, t, v = (np.asarray(x, dtype=float) for x in (distance_m, time_s, speed_mps))
    nd, nt, nv = np.rint(d * 10), np.rint(t * 10), np.rint(v * 1000)
    if not (
        d.size == t.size == v.size >= 1
        and np.array_equal(nd / 10, d)
        and np.array_equal(nt / 10, t)
        and np.array_equal(nv / 1000, v)
    ):
        return None
    nd, nt, nv = nd.astype(np.int64), nt.astype(np.int64), nv.astype(np.int64)
    resid = np.diff(nd) - _eco_step_dm(nv, nt)
    data = _zpack(resid)
    if data is None:
        return None
    return {"encoding": "zd32r", "div": 10, "count": int(d.size), "first": int(nd[0]), "data": data}


def unpack_ints(field: dict[str, Any]) -> list[float]:
    """The values of a :func:`pack_ints` field, as the full revision holds them."""
    if field.get("encoding") != ENCODING:
        raise ValueError(f"unknown array encoding {field.get('encoding')!r}")
    d = _zunpack(field["data"], int(field["count"]))
    return (np.cumsum(d) / int(field["div"])).tolist()


def unpack_eco_distance(
    field: dict[str, Any], time_s: list[float], speed_mps: list[float]
) -> list[float]:
    """The distances of a ``zd32r`` field (:func:`pack_eco_distance`)."""
    nt = np.rint(np.asarray(time_s) * 10).astype(np.int64)
    nv = np.rint(np.asarray(speed_mps) * 1000).astype(np.int64)
    resid = _zunpack(field["data"], int(field["count"]) - 1)
    nd = int(field["first"]) + np.concatenate(([0], np.cumsum(resid + _eco_step_dm(nv, nt))))
    return (nd / int(field["div"])).tolist()


def is_compact(rev: dict[str, Any] | None) -> bool:
    return bool(rev) and rev.get("detail") == COMPACT  # type: ignore[union-attr]


def compact_revision(full: dict[str, Any]) -> dict[str, Any]:
    """The compact form of a full revision (module docstring); ``full`` is not changed."""
    out = {k: v for k, v in full.items() if k not in _ARRAYS and k != "rest"}
    out["detail"] = COMPACT
    for part, fields in _ARRAYS.items():
        src = full.get(part)
        if src is None:
            out[part] = None
            continue
        dst = dict(src)
        for name, div in fields.items():
            packed = (
                pack_eco_distance(src["distance_m"], src["time_s"], src["speed_mps"])
                if part == "eco_ahead" and name == "distance_m"
                else None
            ) or pack_ints(src[name], div)
            if packed is not None:
                dst[name] = packed
        out[part] = dst
    rest = dict(full["rest"]) if full.get("rest") is not None else None
    if rest is not None and not full.get("rerouted") and rest.get("route") is not None:
        props = rest["route"].get("properties") or {}
        pos = full["position"]
        rest["route"] = {
            "ref": "plan",
            "from_poly_m": props.get("from_poly_m"),
            "lat_deg": pos["lat_deg"],
            "lon_deg": pos["lon_deg"],
        }
        if rest["route"]["from_poly_m"] is None:  # an older full form: keep it inline
            rest["route"] = full["rest"]["route"]
    out["rest"] = rest
    return out


def expand_revision(rev: dict[str, Any], ctx: Any = None) -> dict[str, Any]:
    """The full revision of a compact one (a full one is returned as it is). ``ctx`` is the
    plan's re-planning context (:func:`app.services.replan.plan_context`), needed only for
    the rest of the route of an on-route revision."""
    if not is_compact(rev):
        return rev
    out = {k: v for k, v in rev.items() if k != "detail"}
    for part, fields in _ARRAYS.items():
        src = rev.get(part)
        if src is None:
            continue
        dst = dict(src)
        for name in fields:
            if isinstance(src.get(name), dict) and src[name].get("encoding") == ENCODING:
                dst[name] = unpack_ints(src[name])
        if isinstance(src.get("distance_m"), dict) and src["distance_m"]["encoding"] == "zd32r":
            dst["distance_m"] = unpack_eco_distance(
                src["distance_m"], dst["time_s"], dst["speed_mps"]
            )
        out[part] = dst
    rest = rev.get("rest")
    if rest is not None and isinstance(rest.get("route"), dict) and rest["route"].get("ref"):
        from app.services.replan_rest import rest_geojson

        if ctx is None:
            raise ValueError("expanding an on-route revision needs the plan's context")
        r = rest["route"]
        out["rest"] = {
            **rest,
            "route": rest_geojson(ctx, float(r["from_poly_m"]), r["lat_deg"], r["lon_deg"]),
        }
    else:
        out["rest"] = copy.deepcopy(rest)
    return out


def get_revision(store: Store, plan_id: str, revision: int) -> dict[str, Any] | None:
    """One stored revision (as stored: compact, or full for rows from before 0009)."""
    import json

    with store._tx() as db:
        r = db.execute(
            select(revisions).where(
                revisions.c.plan_id == plan_id, revisions.c.revision == int(revision)
            )
        ).first()
    if r is None:
        return None
    return {
        "revision": r.revision,
        "created_at": r.created_at,
        "request": json.loads(r.request_json),
        **json.loads(r.revision_json),
    }


def count_revisions(store: Store, plan_id: str) -> int:
    with store._tx() as db:
        return int(
            db.execute(
                select(func.count()).select_from(revisions).where(revisions.c.plan_id == plan_id)
            ).scalar_one()
        )


def purge_revisions(
    store: Store,
    *,
    keep_last: int,
    older_than: float,
    plan_id: str | None = None,
) -> int:
    """Remove the revisions created before ``older_than`` [epoch s] that are not among the
    last ``keep_last`` (>= 1) of their plan (of one plan with ``plan_id``); returns how many."""
    keep_last = max(int(keep_last), 1)
    newest = (
        select(revisions.c.plan_id, func.max(revisions.c.revision).label("top"))
        .group_by(revisions.c.plan_id)
        .subquery()
    )
    cond = [revisions.c.created_at < float(older_than)]
    if plan_id is not None:
        cond.append(revisions.c.plan_id == plan_id)
    with store._tx() as db:
        ids = db.execute(
            select(revisions.c.plan_id, revisions.c.revision)
            .join(newest, newest.c.plan_id == revisions.c.plan_id)
            .where(*cond, revisions.c.revision <= newest.c.top - keep_last)
        ).all()
        removed = 0
        for pid in {p for p, _ in ids}:
            nums = [n for p, n in ids if p == pid]
            removed += db.execute(
                delete(revisions).where(
                    and_(revisions.c.plan_id == pid, revisions.c.revision.in_(nums))
                )
            ).rowcount
    return int(removed)
