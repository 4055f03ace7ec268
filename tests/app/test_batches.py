"""Batch planning (``POST /v1/batches``, issue #29 item 3): bad trips come back as error rows
with their problem type and the others as results equal to single plans of the same trips
(:func:`app.services.planner.plan`, run here in the test process); limits answer 4xx; the
CSV and Parquet downloads hold exactly the JSON rows; the CLI gives the same rows."""

from __future__ import annotations

import csv
import io
import json
import time
from concurrent.futures import Future

import pytest

from tests.app.conftest import BROADWAY, KINNEAR

# Portland: downtown -> Marquam Hill (about 3 km)
PDX_A = {"lat_deg": 45.5189, "lon_deg": -122.6780}
PDX_B = {"lat_deg": 45.4986, "lon_deg": -122.7083}
OFF_MAP = {"lat_deg": 10.0, "lon_deg": 10.0}

TRIPS = [
    {"trip_id": "cmh", "origin": KINNEAR, "destination": BROADWAY, "soc_init": 0.9},
    {"trip_id": "off-map", "origin": OFF_MAP, "destination": BROADWAY},
    {"trip_id": "ghost", "origin": KINNEAR, "destination": BROADWAY, "vehicle": "no_such_van"},
    {"trip_id": "overfull", "origin": KINNEAR, "destination": BROADWAY, "soc_init": 0.99},
    {
        "trip_id": "pdx",
        "origin": PDX_A,
        "destination": PDX_B,
        "soc_init": 0.6,
        "strategies": ["ev_cs"],
    },
]
EXPECTED_ERRORS = {1: "outside-region", 2: "unknown-vehicle", 3: "soc-out-of-range"}
BATCH = {"trips": TRIPS, "strategies": ["ev_cs", "aecms"]}
FIELDS = ("co2_g", "fuel_g", "fuel_gal", "grid_energy_kwh", "battery_energy_kwh", "soc_final")


def wait_done(get, batch_id: str, timeout_s: float = 600.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        b = get(f"/v1/batches/{batch_id}").json()
        assert b["status"] != "failed", b
        if b["status"] == "succeeded":
            return b
        time.sleep(0.2)
    raise AssertionError(f"batch {batch_id} not finished in {timeout_s} s")


def single_plan(trip: dict, strategies: list[str]) -> dict:
    """The same trip planned alone by plan() in this process: the independent reference."""
    from app.services.planner import PlanOptions, plan

    region = "portland" if trip["origin"]["lat_deg"] > 44 else "columbus"
    opts = PlanOptions(
        region=region,
        strategies=trip.get("strategies") or strategies,
        soc_init=trip.get("soc_init"),
    )
    o, d = trip["origin"], trip["destination"]
    p = plan((o["lat_deg"], o["lon_deg"]), (d["lat_deg"], d["lon_deg"]), opts)
    return {"region": region, "distance_m": p.trip_distance_m, "results": p.results}


@pytest.fixture(scope="module")
def finished(client):
    r = client.post("/v1/batches", json=BATCH)
    assert r.status_code == 202, r.text
    b = r.json()
    assert r.headers["location"] == f"/v1/batches/{b['id']}"
    assert b["trips"] == len(TRIPS)
    return wait_done(client.get, b["id"])


def all_rows(client, batch_id: str, limit: int) -> list[dict]:
    rows, url = [], f"/v1/batches/{batch_id}/results?limit={limit}"
    while url:
        page = client.get(url).json()
        assert len(page["items"]) <= limit and page["complete"]
        rows += page["items"]
        url = page["links"].get("next")
    return rows


def test_bad_rows_are_errors_and_the_rest_equal_single_plans(client, finished):
    assert finished["done"] == len(TRIPS) and finished["errors"] == len(EXPECTED_ERRORS)
    assert finished["progress"] == 1.0
    job = client.get(f"/v1/jobs/{finished['id']}").json()
    assert job["kind"] == "batch"
    # the job's links lead to the batch and its rows (a plan's links would answer 404)
    for name in ("batch", "results"):
        assert client.get(job["links"][name]).status_code == 200, name
    assert job["links"].get("plan") is None
    rows = all_rows(client, finished["id"], limit=2)  # three pages
    assert [r["index"] for r in rows] == list(range(len(TRIPS)))
    assert [r["trip_id"] for r in rows] == [t["trip_id"] for t in TRIPS]
    for i, kind in EXPECTED_ERRORS.items():
        assert rows[i]["status"] == "error" and rows[i]["results"] == {}
        assert rows[i]["problem"]["type"].endswith(":" + kind), rows[i]["problem"]
        assert rows[i]["problem"]["detail"]
    assert "no_such_van" in rows[2]["problem"]["detail"]
    assert "0.99" in rows[3]["problem"]["detail"]
    for i in (0, 4):
        row, trip = rows[i], TRIPS[i]
        ref = single_plan(trip, BATCH["strategies"])
        assert row["status"] == "ok" and row["region"] == ref["region"]
        assert row["distance_m"] == pytest.approx(ref["distance_m"], rel=1e-12)
        assert list(row["results"]) == (trip.get("strategies") or BATCH["strategies"])
        for name, res in ref["results"].items():
            got = row["results"][name]
            co2 = res.co2.as_dict()
            for f in FIELDS:
                want = res.soc_final if f == "soc_final" else co2[f]
                assert got[f] == pytest.approx(want, rel=1e-9, abs=1e-12), (i, name, f)
            assert got["soc_final"] < trip["soc_init"]  # the battery was used


def test_status_filter_pages_only_those_rows(client, finished):
    page = client.get(f"/v1/batches/{finished['id']}/results?status=error&limit=2").json()
    assert [r["index"] for r in page["items"]] == [1, 2]
    rest = client.get(page["links"]["next"]).json()
    assert [r["index"] for r in rest["items"]] == [3] and rest["next_cursor"] is None


def _expected_table(rows: list[dict]) -> list[dict]:
    """The JSON rows flattened by hand: one line per trip and strategy, one per error."""
    out = []
    for r in rows:
        p = r["problem"] or {}
        base = {
            "index": r["index"],
            "trip_id": r["trip_id"],
            "status": r["status"],
            "problem_type": p["type"].split(":")[-1] if p else None,
            "region": r["region"],
            "vehicle": r["vehicle"],
            "soc_init": r["soc_init"],
            "distance_m": r["distance_m"],
        }
        if not r["results"]:
            out.append(base | {"strategy": None, "co2_g": None, "soc_final": None})
        for name, res in r["results"].items():
            out.append(
                base | {"strategy": name, "co2_g": res["co2_g"], "soc_final": res["soc_final"]}
            )
    return out


def test_csv_and_parquet_downloads_round_trip(client, finished):
    import pyarrow.parquet as pq

    rows = all_rows(client, finished["id"], limit=100)
    want = _expected_table(rows)
    r = client.get(f"/v1/batches/{finished['id']}/results.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    lines = list(csv.DictReader(io.StringIO(r.text)))

    def num(v: str):
        return None if v == "" else float(v)

    got_csv = [
        {
            "index": int(x["index"]),
            "trip_id": x["trip_id"],
            "status": x["status"],
            "problem_type": x["problem_type"] or None,
            "region": x["region"] or None,
            "vehicle": x["vehicle"] or None,
            "soc_init": num(x["soc_init"]),
            "distance_m": num(x["distance_m"]),
            "strategy": x["strategy"] or None,
            "co2_g": num(x["co2_g"]),
            "soc_final": num(x["soc_final"]),
        }
        for x in lines
    ]
    assert got_csv == want  # floats exactly: written with repr
    r = client.get(f"/v1/batches/{finished['id']}/results.parquet")
    assert r.status_code == 200
    table = pq.read_table(io.BytesIO(r.content)).to_pylist()
    assert [{k: t[k] for k in want[0]} for t in table] == want
    assert {t["problem_detail"] for t in table if t["status"] == "error"} == {
        x["problem"]["detail"] for x in rows if x["status"] == "error"
    }


@pytest.mark.parametrize(
    ("body", "where"),
    [
        ({"trips": []}, "trips"),
        ({"trips": [TRIPS[0]] * 1001}, "trips"),
        ({"trips": [TRIPS[0] | {"via": [KINNEAR] * 11}]}, "via"),
        ({"trips": [TRIPS[0]], "strategies": ["ev_cs", "ev_cs"]}, "strategies"),
        ({"trips": [TRIPS[0]], "strategies": ["warp_drive"]}, "strategies"),
        ({"trips": [TRIPS[0] | {"strategies": []}]}, "strategies"),
        ({"trips": [TRIPS[0] | {"soc_init": 1e9}]}, "soc_init"),
        ({"trips": [TRIPS[0] | {"origin": {"lat_deg": 91, "lon_deg": 0}}]}, "lat_deg"),
        ({"trips": [TRIPS[0] | {"vehicle": "../etc/passwd"}]}, "vehicle"),
        ({"trips": [TRIPS[0] | {"trip_id": "x" * 101}]}, "trip_id"),
        ({"trips": [TRIPS[0]], "colour": "red"}, "colour"),
    ],
)
def test_limits_answer_422_naming_the_field(client, body, where):
    r = client.post("/v1/batches", json=body)
    assert r.status_code == 422, r.text
    p = r.json()
    assert p["type"].endswith("validation-error") and where in p["detail"], p


def test_unknown_batch_bad_cursor_and_unfinished_download(client, finished):
    from app.store import batches as store_batches

    assert client.get("/v1/batches/nope").status_code == 404
    assert client.get("/v1/batches/nope/results").json()["type"].endswith("unknown-batch")
    r = client.get(f"/v1/batches/{finished['id']}/results?cursor=Zm9v")
    assert r.status_code == 422 and "cursor" in r.json()["detail"]
    # a plan's job is not a batch
    plan = client.post(
        "/v1/plans", json={"origin": KINNEAR, "destination": BROADWAY, "strategies": ["ev_cs"]}
    )
    assert plan.status_code == 201, plan.text
    assert client.get(f"/v1/batches/{plan.json()['id']}").status_code == 404
    # a batch still running: pages answer (incomplete), downloads 409
    svc = client.app.state.services
    store_batches.create_batch(
        svc.store, "held", {"trips": [{}, {}]}, owner="elsewhere", lease_s=600, attempts=2
    )
    assert client.get("/v1/batches/held").json()["status"] == "running"
    page = client.get("/v1/batches/held/results").json()
    assert page["items"] == [] and page["complete"] is False
    for ext in ("csv", "parquet"):
        r = client.get(f"/v1/batches/held/results.{ext}")
        assert r.status_code == 409 and r.json()["type"].endswith("batch-unfinished")


def test_a_crashed_chunk_becomes_error_rows_and_the_rest_go_on():
    from app.services.fleet_batch import execute

    tasks = [{"index": i, "trip_id": None, "vehicle": "v"} for i in range(5)]
    calls = []

    def submit(fn, chunk):
        f: Future = Future()
        calls.append([t["index"] for t in chunk])
        if chunk[0]["index"] == 0:
            f.set_exception(RuntimeError("killed"))
        else:
            f.set_result([{"index": t["index"], "status": "ok"} for t in chunk])
        return f

    got: list[dict] = []
    done = execute(submit, tasks, 1, lambda rows, n: got.extend(rows))
    assert done == 5 and sorted(r["index"] for r in got) == list(range(5))
    assert sorted(i for c in calls for i in c) == list(range(5))
    crashed = [r for r in got if r["status"] == "error"]
    assert crashed and all(r["problem"]["type"].endswith("worker-crashed") for r in crashed)
    assert {r["index"] for r in crashed} == set(calls[0])


def test_cli_batch_same_rows_as_single_plans(tmp_path, capsys):
    from app.cli import main

    trips = tmp_path / "trips.csv"
    trips.write_text(
        "trip_id,origin_lat,origin_lon,destination_lat,destination_lon,vehicle,soc_init,strategies\n"
        f"a,{KINNEAR['lat_deg']},{KINNEAR['lon_deg']},{BROADWAY['lat_deg']},{BROADWAY['lon_deg']},,0.9,\n"
        f"b,forty,{KINNEAR['lon_deg']},{BROADWAY['lat_deg']},{BROADWAY['lon_deg']},,,\n"
        f"c,{KINNEAR['lat_deg']},{KINNEAR['lon_deg']},{BROADWAY['lat_deg']},{BROADWAY['lon_deg']},no_such_van,,\n"
        f"d,{PDX_A['lat_deg']},{PDX_A['lon_deg']},{PDX_B['lat_deg']},{PDX_B['lon_deg']},,0.6,ev_cs;aecms\n",
        encoding="utf-8",
    )
    out = tmp_path / "rows.json"
    code = main(
        ["batch", str(trips), "--strategies", "ev_cs", "--workers", "0", "--json", "-o", str(out)]
    )
    assert code == 0
    err = capsys.readouterr().err
    assert "2 of 4 trips planned" in err and "line 3" in err
    rows = json.loads(out.read_text())
    assert [r["status"] for r in rows] == ["ok", "error", "error", "ok"]
    assert rows[1]["problem"]["type"].endswith("invalid-line")
    assert rows[2]["problem"]["type"].endswith("unknown-vehicle")
    for i, trip in ((0, TRIPS[0]), (3, {"origin": PDX_A, "destination": PDX_B, "soc_init": 0.6})):
        strategies = ["ev_cs"] if i == 0 else ["ev_cs", "aecms"]
        ref = single_plan(trip, strategies)
        assert list(rows[i]["results"]) == strategies
        for name in strategies:
            assert rows[i]["results"][name]["co2_g"] == pytest.approx(
                ref["results"][name].co2.co2_g, rel=1e-9
            )
    # the same file as Parquet through worker processes of the job machinery
    pq_out = tmp_path / "rows.parquet"
    assert (
        main(
            [
                "batch",
                str(trips),
                "--strategies",
                "ev_cs",
                "--workers",
                "1",
                "--no-progress",
                "--parquet",
                "-o",
                str(pq_out),
            ]
        )
        == 0
    )
    import pyarrow.parquet as pq

    table = pq.read_table(pq_out).to_pylist()
    assert [t["status"] for t in table] == ["ok", "error", "error", "ok", "ok"]
    assert table[0]["co2_g"] == rows[0]["results"]["ev_cs"]["co2_g"]


def test_cli_batch_file_errors(tmp_path, capsys):
    from app.cli import main

    bad = tmp_path / "bad.csv"
    bad.write_text("from,to\n1,2\n", encoding="utf-8")
    assert main(["batch", str(bad), "--workers", "0"]) == 2
    assert "missing column" in capsys.readouterr().err
    assert main(["batch", str(bad), "--parquet"]) == 2
    assert "-o" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_batch_on_a_dask_cluster(tmp_path, capsys):
    """``--scheduler``: the same rows from a Dask cluster's worker (a LocalCluster here)."""
    from distributed import LocalCluster

    from app.cli import main

    trips = tmp_path / "trips.csv"
    trips.write_text(
        "origin_lat,origin_lon,destination_lat,destination_lon,soc_init\n"
        f"{KINNEAR['lat_deg']},{KINNEAR['lon_deg']},{BROADWAY['lat_deg']},{BROADWAY['lon_deg']},0.9\n"
        f"{OFF_MAP['lat_deg']},{OFF_MAP['lon_deg']},{BROADWAY['lat_deg']},{BROADWAY['lon_deg']},\n",
        encoding="utf-8",
    )
    out = tmp_path / "rows.json"
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        host="127.0.0.1",
        silence_logs=40,
    ) as cluster:
        argv = ["batch", str(trips), "--strategies", "ev_cs", "--no-progress", "--json"]
        code = main([*argv, "--scheduler", cluster.scheduler_address, "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    rows = json.loads(out.read_text())
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert rows[1]["problem"]["type"].endswith("outside-region")
    ref = single_plan(TRIPS[0], ["ev_cs"])
    assert rows[0]["results"]["ev_cs"]["co2_g"] == pytest.approx(
        ref["results"]["ev_cs"].co2.co2_g, rel=1e-9
    )
