"""The versioned plan document (#22 item 3), checked against a plan written by main c99bedf.

``tests/app/data/plan_c99bedf.*`` was written by the code of main c99bedf (before the plan
document had a version), from a 5 km Columbus plan with ev_cs, aecms and an eco velocity:
``.packed`` is the stored form (the ``plan_z`` column), ``.request.json`` the stored request,
``.served.json`` what ``GET /v1/plans/{id}`` answered then. Those files are the independent
reference: the current code must read that plan, upgrade it once, read its fields typed, and
serve the same JSON plus ``schema_version``.
"""

from __future__ import annotations

import copy
import datetime as dt
import json
from collections import defaultdict
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from app.documents import PLAN_SCHEMA_VERSION, upgrade_plan
from app.schemas import PlanDocument
from app.store import Store
from app.store.packing import unpack_plan
from app.store.tables import plans

DATA = Path(__file__).with_name("data")
OLD_SECTIONS = ("co2", "preset", "charge_depletion", "eco", "route_comparison")


@cache
def _files() -> tuple[bytes, str, dict[str, Any]]:
    return (
        (DATA / "plan_c99bedf.packed").read_bytes(),
        (DATA / "plan_c99bedf.request.json").read_text().strip(),
        json.loads((DATA / "plan_c99bedf.served.json").read_text()),
    )


def fixture_document() -> dict[str, Any]:
    """The c99bedf plan as the store reads it now (upgraded; a fresh copy)."""
    return upgrade_plan(unpack_plan(_files()[0]))


def _insert_c99bedf_row(store: Store) -> tuple[str, float]:
    """The fixture's row, as main c99bedf stored it (no schema_version in the blob)."""
    blob, request_json, served = _files()
    created = dt.datetime.fromisoformat(served["created_at"].replace("Z", "+00:00")).timestamp()
    with store.engine.begin() as db:
        db.execute(
            plans.insert().values(
                id=served["id"],
                created_at=created,
                request_json=request_json,
                plan_json="",
                plan_z=blob,
                distance_m=served["trip"]["distance_m"],
                duration_s=served["trip"]["duration_s"],
                size_bytes=len(blob) + len(request_json),
            )
        )
    return served["id"], created


def test_the_fixture_predates_the_version():
    raw = unpack_plan(_files()[0])
    assert "schema_version" not in raw  # written by c99bedf: version 0
    assert set(OLD_SECTIONS) <= set(raw) and raw["eco"] is not None


def test_a_c99bedf_plan_reads_upgraded_and_typed(tmp_path):
    store = Store(tmp_path / "plans.sqlite")
    pid, created = _insert_c99bedf_row(store)
    got_created, doc = store.get_plan(pid)
    store.close()
    assert got_created == created and doc["schema_version"] == PLAN_SCHEMA_VERSION == 1
    plan = PlanDocument.model_validate(doc)
    served = _files()[2]  # what c99bedf served, read as plain JSON
    assert plan.route.length_m == served["route"]["length_m"]
    assert (
        plan.route.geojson.geometry.coordinates
        == served["route"]["geojson"]["geometry"]["coordinates"]
    )
    assert [i.name for i in plan.route.itinerary] == [
        i["name"] for i in served["route"]["itinerary"]
    ]
    assert plan.trip.distance_m == served["trip"]["distance_m"]
    assert plan.velocity.speed_mps == served["velocity"]["speed_mps"]
    assert plan.elevation.grade == served["elevation"]["grade"]
    assert list(plan.strategies) == ["ev_cs", "aecms"]
    for name, s in plan.strategies.items():
        assert s.co2_g == served["strategies"][name]["co2_g"]
        assert s.soc_trace is not None
        assert s.soc_trace.soc == served["strategies"][name]["soc_trace"]["soc"]
    assert plan.eco is not None and plan.eco.time_slack == 0.05
    assert plan.eco.chart.eco.speed_mps == served["eco"]["chart"]["eco"]["speed_mps"]
    assert plan.co2 is not None and plan.co2.basis == "battery"


def test_the_served_json_is_c99bedfs_plus_schema_version(tmp_path):
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.settings import Settings

    settings = Settings(
        store_path=tmp_path / "plans.sqlite", executor="thread", warmup=False, workers=1
    )
    store = Store(settings.store_target)
    pid, _ = _insert_c99bedf_row(store)
    store.close()
    with TestClient(create_app(settings), raise_server_exceptions=False) as c:
        r = c.get(f"/v1/plans/{pid}")
        report = c.get(f"/v1/plans/{pid}/report?units=si")
        plots = {n: c.get(f"/v1/plans/{pid}/plots/{n}.svg") for n in ("route", "co2", "eco")}
    assert r.status_code == 200, r.text[:500]
    body = r.json()
    assert body.pop("schema_version") == 1
    assert body == _files()[2]  # every field, value and nesting as c99bedf served it
    assert report.status_code == 200, report.text[:500]
    assert '<table id="eco">' in report.text and "Kinnear" in report.text
    for name, p in plots.items():
        assert p.status_code == 200 and "<svg" in p.text, name


def test_the_report_reads_the_typed_fields():
    from app.services.reports import report_context
    from app.services.units import SI

    doc = fixture_document()
    served = _files()[2]
    ctx = report_context("p1", 0.0, doc, defaultdict(lambda: "<svg></svg>"), SI)
    best = min(served["strategies"], key=lambda n: served["strategies"][n]["co2_g"])
    assert ctx["best"] == best
    assert [r["name"] for r in ctx["rows"]] == list(served["strategies"])
    for row in ctx["rows"]:  # kg from the served grams, independently
        assert row["co2_mass"] == pytest.approx(served["strategies"][row["name"]]["co2_g"] / 1e3)
    assert ctx["co2_basis"].startswith(served["co2"]["caption"].rstrip("."))
    assert [r["name"] for r in ctx["eco_rows"]] == list(served["eco"]["strategies"])
    roads = [i["name"] or i["ref"] or "(unnamed)" for i in served["route"]["itinerary"]]
    assert ctx["roads"] == " → ".join(dict.fromkeys(roads))


def test_a_plan_from_before_the_co2_basis_is_upgraded_once(tmp_path):
    """A version-0 plan older than c99bedf (before 2026-12-15: no co2, charge_depletion,
    preset, eco or route_comparison section) reads with those sections null."""
    from app.services.reports import report_html
    from app.services.units import US

    old = unpack_plan(_files()[0])
    for key in (*OLD_SECTIONS, "traces"):  # a text row of that time (its traces aside)
        del old[key]
    store = Store(tmp_path / "plans.sqlite")
    with store.engine.begin() as db:  # as a text row of that time
        db.execute(
            plans.insert().values(
                id="old", created_at=1.7e9, request_json="{}", plan_json=json.dumps(old)
            )
        )
    doc = store.get_plan("old")[1]
    store.close()
    assert doc["schema_version"] == 1
    assert all(doc[k] is None for k in OLD_SECTIONS)
    plan = PlanDocument.model_validate(doc)
    assert plan.eco is None and plan.co2 is None and plan.charge_depletion is None
    html = report_html("old", 0.0, plan, defaultdict(lambda: "<svg></svg>"), US)
    assert '<table id="eco">' not in html and "How each strategy spends" not in html
    assert "CO2 counts " in html  # the factors read back from the plan's own totals


def test_the_upgrade_changes_nothing_else_and_refuses_newer_versions():
    raw = unpack_plan(_files()[0])
    before = copy.deepcopy({k: v for k, v in raw.items() if k != "traces"})
    up = upgrade_plan(raw)
    assert {k: v for k, v in up.items() if k not in ("traces", "schema_version")} == before
    assert upgrade_plan(up) is up and up["schema_version"] == 1  # a current plan stays
    with pytest.raises(ValueError, match="version 2"):
        upgrade_plan({"schema_version": 2})
