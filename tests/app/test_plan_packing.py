"""Smaller stored plans (issue #27, item 3): the store packs a plan (app/store/packing.py) and
every download reads the same as from the plan's JSON text, as stored before.

Before: a 315 North plan with 4 round trips and four strategies grew the store by ~535 KB (its
JSON text alone is ~460 KB, the traces 336 KB of it). Target: <= 100 KB.
"""

from __future__ import annotations

import json
import os
import time

import pytest
from sqlalchemy import select

from app.store import Store
from app.store.tables import plans
from tests.app.conftest import SHORT_PLAN


@pytest.fixture(params=["sqlite", "postgresql"])
def store(request, tmp_path):
    s = (
        Store(tmp_path / "plans.sqlite")
        if request.param == "sqlite"
        else Store(request.getfixturevalue("postgres_url"))
    )
    yield s
    s.close()


def _text_row(store: Store, plan_id: str, request: dict, plan: dict, key=None) -> None:
    """A plan row as stores before revision 0008 held it: the plan's JSON text, base64 traces."""
    from app.services.traces import ENCODING, _pack, decode_trace

    doc = dict(plan)
    if "traces" in doc:
        doc["traces"] = {
            name: {
                "encoding": ENCODING,
                "n_steps": t["n_steps"],
                "columns": {c: _pack(v) for c, v in decode_trace(t).items()},
            }
            for name, t in doc["traces"].items()
        }
    with store.engine.begin() as db:
        db.execute(
            plans.insert().values(
                id=plan_id,
                created_at=time.time(),
                request_json=json.dumps(request),
                plan_json=json.dumps(doc),
                api_key_id=key,
            )
        )


def _columns(seed: int, n: int = 900) -> dict:
    import numpy as np

    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=float)
    v = np.abs(np.cumsum(rng.normal(0, 0.3, n)))
    return {
        "time_s": t,
        "distance_m": np.cumsum(v),
        "speed_mps": v,
        "grade": np.zeros(n),
        "soc": 0.9 - 1e-4 * t,
        "engine_power_w": np.where(rng.random(n) < 0.3, rng.random(n) * 4e4, 0.0),
        "battery_power_w": rng.normal(0, 1e4, n),  # noise: no structure to exploit
    }


def test_packing_round_trips_on_both_databases(store):
    from app.services.traces import ENCODING, _pack, decode_trace

    shared = _columns(1)
    plan = {
        "trip": {"distance_m": 4900.5, "duration_s": 600.0},
        "strategies": {"a": {"co2_g": 1.5}, "b": {"co2_g": 2.5}},
        "traces": {
            name: {
                "encoding": ENCODING,
                "n_steps": 900,
                "columns": {c: _pack(v) for c, v in (shared | _columns(seed)).items()},
            }
            for name, seed in (("a", 2), ("b", 3))
        },
    }
    store.save_plan("p1", {"region": "columbus"}, plan)
    _, back = store.get_plan("p1")
    # the store stamps the document's version (#22 item 3); the rest reads back as written
    assert {k: v for k, v in back.items() if k != "traces"} == {"schema_version": 1} | {
        k: v for k, v in plan.items() if k != "traces"
    }
    for name in ("a", "b"):
        a, b = decode_trace(plan["traces"][name]), decode_trace(back["traces"][name])
        assert list(a) == list(b)
        for c in a:  # every value, bit for bit
            assert a[c].astype("<f4").tobytes() == b[c].astype("<f4").tobytes(), (name, c)
    item = store.list_plans(10)[0]
    assert (item["distance_m"], item["duration_s"]) == (4900.5, 600.0)
    with store.engine.connect() as db:
        row = db.execute(select(plans.c.plan_json, plans.c.size_bytes)).first()
    assert row.plan_json == "" and row.size_bytes < len(json.dumps(plan)) / 2


def test_every_download_is_the_same_as_from_the_plan_text(client, api_settings):
    r = client.post("/v1/plans", json=SHORT_PLAN | {"strategies": ["ev_cs", "aecms"]})
    assert r.status_code == 201, r.text[:500]
    new = r.json()["id"]
    store = Store(api_settings.store_target, migrate=False)
    plan = store.get_plan(new)[1]
    with store.engine.connect() as db:
        request = json.loads(
            db.execute(select(plans.c.request_json).where(plans.c.id == new)).scalar_one()
        )
    old = "0123456789abcdef"
    _text_row(store, old, request, plan)
    store.close()

    def same(path: str, **kw) -> None:
        a = client.get(path.format(id=new), **kw)
        b = client.get(path.format(id=old), **kw)
        assert a.status_code == b.status_code == 200, (path, a.text[:300], b.text[:300])
        assert a.content.replace(new.encode(), b"ID") == b.content.replace(old.encode(), b"ID"), (
            path
        )

    for s in ("ev_cs", "aecms"):
        same("/v1/plans/{id}/trace.csv?strategy=" + s)
    same("/v1/plans/{id}/route.geojson")
    same("/v1/plans/{id}?format=csv")
    same("/v1/plans/{id}/report")
    same("/v1/plans/{id}/report?units=si")
    same("/v1/plans/{id}/plots/soc.svg")
    a, b = client.get(f"/v1/plans/{new}").json(), client.get(f"/v1/plans/{old}").json()
    for doc in (a, b):
        for k in ("id", "created_at", "links"):
            doc.pop(k)
    assert a == b


@pytest.mark.slow
def test_a_315_north_plan_grows_the_store_by_at_most_100_kb(tmp_path):
    from app.schemas import PlanRequest
    from app.services.planner import PlanOptions
    from app.services.planner import plan as make_plan

    body = {
        "origin": {"lat_deg": 39.9981, "lon_deg": -83.0400},
        "destination": {"lat_deg": 40.0309, "lon_deg": -83.0291},
        "via": [
            {"lat_deg": 40.0114, "lon_deg": -83.0364},
            {"lat_deg": 40.0186, "lon_deg": -83.0347},
        ],
        "round_trips": 4,
        "region": "columbus",
        "strategies": ["ev_cs", "aecms", "aecms_preview", "dp"],
    }
    req = PlanRequest.model_validate(body)
    p = make_plan(req.origin.pair(), req.destination.pair(), PlanOptions(**req.options_dict()))
    plan = p.to_dict()
    assert len(plan["traces"]) == 4 and len(json.dumps(plan)) > 400_000

    def growth(save) -> int:
        path = tmp_path / f"{save.__name__}.sqlite"
        s = Store(path)
        s.save_plan("warm", {}, {"trip": {}})  # the schema's own pages, then measure
        with s.engine.begin() as db:
            db.exec_driver_sql("PRAGMA wal_checkpoint(TRUNCATE)")
        before = os.path.getsize(path)
        save(s)
        with s.engine.begin() as db:
            db.exec_driver_sql("PRAGMA wal_checkpoint(TRUNCATE)")
        after = os.path.getsize(path)
        s.close()
        return after - before

    def packed(s):
        s.save_plan("p315", req.model_dump(mode="json"), plan)

    def text(s):
        _text_row(s, "p315", req.model_dump(mode="json"), plan)

    grew, grew_text = growth(packed), growth(text)
    print(f"315 North, 4 round trips, 4 strategies: {grew} B packed, {grew_text} B as text")
    assert grew <= 100_000
    assert grew_text > 4 * grew  # the text the store held before
