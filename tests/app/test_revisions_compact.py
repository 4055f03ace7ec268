"""Small revisions (issue #29 item 1): the compact form expands to the full one exactly, it is
a few KB, and the revisions' own retention removes old revisions and nothing else."""

from __future__ import annotations

import json
import random
import time

import pytest

from app.services import replan as R
from app.store.revisions_compact import (
    compact_revision,
    expand_revision,
    pack_ints,
    purge_revisions,
    unpack_ints,
)


def _json(x):
    return json.loads(json.dumps(x))


def test_packed_integers_are_the_decimals_exactly():
    """Python's own decimal rounding (round(x, k)) is the reference: unpacked values are
    exactly those floats, for smooth, rough, negative and long arrays."""
    rng = random.Random(7)
    for k, div in ((1, 10), (3, 1000), (6, 1_000_000)):
        for n in (0, 1, 2, 5, 700):
            start = rng.uniform(-50, 50)
            vals = [
                round(start + sum(rng.uniform(-3, 3) for _ in range(i % 7)) + i, k)
                for i in range(n)
            ]
            field = pack_ints(vals, div)
            assert field is not None and field["count"] == n
            assert unpack_ints(json.loads(json.dumps(field))) == vals
    # not a decimal of that resolution: refused (the caller keeps the list), never rounded
    assert pack_ints([0.123456789], 1000) is None


def test_eco_distances_as_residuals_are_exact():
    """A 1 Hz profile (speeds to 1 mm/s, times to 0.1 s, distances to 0.1 m, with stops and
    uneven steps): the distances come back exactly from their residuals and the other two."""
    from app.store.revisions_compact import pack_eco_distance, unpack_eco_distance

    rng = random.Random(3)
    t, d, v = [0.0], [1234.5], [0.0]
    for _ in range(400):
        t.append(round(t[-1] + rng.choice((1.0, 1.0, 0.7, 1.3)), 1))
        v.append(round(max(0.0, v[-1] + rng.uniform(-2, 2)) if rng.random() > 0.05 else 0.0, 3))
        d.append(round(d[-1] + 0.5 * (v[-2] + v[-1]) * (t[-1] - t[-2]) + rng.uniform(-0.3, 0.3), 1))
    field = json.loads(json.dumps(pack_eco_distance(d, t, v)))
    assert field["encoding"] == "zd32r"
    assert unpack_eco_distance(field, t, v) == d
    assert pack_eco_distance([0.05], [0.0], [0.0]) is None


@pytest.fixture(scope="module")
def short_ctx():
    from app.services.planner import PlanOptions, plan
    from tests.app.conftest import BROADWAY, KINNEAR

    opts = PlanOptions(region="columbus", strategies=["aecms"])
    origin = (KINNEAR["lat_deg"], KINNEAR["lon_deg"])
    dest = (BROADWAY["lat_deg"], BROADWAY["lon_deg"])
    p = plan(origin, dest, opts).to_dict()
    return R.plan_context("compact-test", p)


def test_compact_revisions_expand_to_the_full_ones_exactly(short_ctx):
    ctx = short_ctx
    trip = ctx.road.length_m
    k = ctx.poly_m.size // 3
    reports = [
        {"distance_m": 0.2 * trip, "soc": 0.9, "time_s": ctx.cycle.duration_s * 0.2},
        {
            "lat_deg": float(ctx.lat_deg[k]) + 3e-5,
            "lon_deg": float(ctx.lon_deg[k]),
            "soc": 0.88,
            "time_s": ctx.cycle.duration_s * 0.35,
        },
        {"distance_m": 0.6 * trip, "soc": 0.84, "time_s": ctx.cycle.duration_s * 0.6},
        {"lat_deg": 40.0114, "lon_deg": -83.0364, "soc": 0.8, "time_s": ctx.cycle.duration_s},
        {"distance_m": trip, "soc": 0.7, "time_s": ctx.cycle.duration_s * 1.3},
    ]
    prev = None
    kinds = set()
    for body in reports:
        full = _json(R.progress(ctx, previous=prev, plan_id="compact-test", **body))
        small = _json(compact_revision(full))
        assert expand_revision(small, ctx) == full
        kinds.add((full["status"], full["rerouted"]))
        if full["status"] == "en_route" and not full["rerouted"]:
            assert small["rest"]["route"]["ref"] == "plan"  # by reference, not inline
            assert len(json.dumps(small)) < len(json.dumps(full)) / 3
        prev = {**full, "revision": 1}
    # every kind was covered: on the route, re-routed, arrived
    assert {("en_route", False), ("en_route", True), ("arrived", False)} <= kinds


def test_a_full_revision_from_before_0009_reads_as_it_is(short_ctx):
    full = _json(R.progress(short_ctx, soc=0.9, time_s=10.0, distance_m=100.0))
    assert expand_revision(full, None) is full


def test_retention_removes_old_revisions_and_nothing_else(tmp_path):
    from sqlalchemy import select, update

    from app.store import Store
    from app.store.tables import revisions

    store = Store(tmp_path / "s.sqlite")
    now = time.time()
    day = 86400.0
    # (plan, how many revisions, how many of the first are old)
    layout = {"a": (10, 7), "b": (5, 5), "c": (2, 2), "d": (4, 0)}
    for pid, (n, _) in layout.items():
        for i in range(n):
            store.add_revision(pid, {"i": i}, {"time_s": float(i), "detail": "compact"})
    with store._tx() as db:
        for pid, (_, n_old) in layout.items():
            db.execute(
                update(revisions)
                .where(revisions.c.plan_id == pid, revisions.c.revision <= n_old)
                .values(created_at=now - 2 * day)
            )
    keep_last = 3
    # brute force: old (before the cut) and not among the plan's last 3
    expected = {
        (pid, r)
        for pid, (n, n_old) in layout.items()
        for r in range(1, n + 1)
        if r <= n_old and r <= n - keep_last
    }
    assert expected == {("a", r) for r in range(1, 8)} | {("b", 1), ("b", 2)}
    before = {(pid, r) for pid, (n, _) in layout.items() for r in range(1, n + 1)}
    # one plan only: the others are not touched
    assert purge_revisions(store, keep_last=keep_last, older_than=now - day, plan_id="b") == 2
    removed = purge_revisions(store, keep_last=keep_last, older_than=now - day)
    assert removed == len(expected) - 2
    with store._tx() as db:
        left = set(db.execute(select(revisions.c.plan_id, revisions.c.revision)).all())
    assert left == before - expected
    assert store.last_revision("c")["revision"] == 2  # the last one stays, however old
    # again: nothing more to remove
    assert purge_revisions(store, keep_last=keep_last, older_than=now - day) == 0


def test_the_api_sends_compact_revisions_and_the_full_one_on_request(client):
    from tests.app.conftest import SHORT_PLAN

    pid = client.post("/v1/plans", json={**SHORT_PLAN, "strategies": ["ev_cs"]}).json()["id"]
    body = {"distance_m": 1500.0, "soc": 0.85, "time_s": 150.0}
    full = client.post(f"/v1/plans/{pid}/progress?detail=full", json=body)
    assert full.status_code == 201, full.text
    nxt = client.post(
        f"/v1/plans/{pid}/progress", json={"distance_m": 2500.0, "soc": 0.8, "time_s": 250.0}
    )
    assert nxt.status_code == 201 and nxt.json()["detail"] == "compact"
    small = nxt.json()
    # every field a vehicle needs is there, the arrays packed
    for key in ("position", "equivalence_factor", "soc_reference", "eco_ahead", "schedule"):
        assert small[key] is not None, key
    assert small["eco_ahead"]["speed_mps"]["encoding"] == "zd32"
    assert len(nxt.content) < len(full.content) / 3
    # the first revision, stored compact, read back in full: what the POST answered in full
    one = client.get(f"/v1/plans/{pid}/revisions/1?detail=full").json()
    want = {k: v for k, v in full.json().items() if k not in ("links", "created_at")}
    got = {k: v for k, v in one.items() if k not in ("request", "created_at")}
    assert got == want
    assert client.get(f"/v1/plans/{pid}/revisions/1").json()["detail"] == "compact"
    listed = client.get(f"/v1/plans/{pid}/revisions?detail=full").json()["revisions"]
    assert listed[0]["eco_ahead"] == full.json()["eco_ahead"]
    assert client.get(f"/v1/plans/{pid}/revisions/3").status_code == 404
