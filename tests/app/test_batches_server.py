"""A batch through a real uvicorn server (``phev-planner serve``, one worker process): posted
over HTTP, polled to the end, its rows paged and downloaded; bad trips are rows, not failures."""

from __future__ import annotations

import csv
import io
import time

import httpx
import pytest

from tests.app.conftest import BROADWAY, KINNEAR

pytestmark = pytest.mark.slow


def test_batch_over_http(live_server):
    trips = [
        {"trip_id": f"t{i}", "origin": KINNEAR, "destination": BROADWAY, "soc_init": 0.5 + 0.1 * i}
        for i in range(4)
    ]  # soc_init 0.8 is fine; 0.5 + 0.1 * 5 would not be: t4 below is out of range
    trips.append({"trip_id": "t4", "origin": KINNEAR, "destination": BROADWAY, "soc_init": 1.0})
    with httpx.Client(base_url=live_server.url, timeout=60) as c:
        r = c.post("/v1/batches", json={"trips": trips, "strategies": ["ev_cs"]})
        assert r.status_code == 202, r.text
        url = r.headers["location"]
        seen = set()
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:
            b = c.get(url).json()
            seen.add(b["done"])
            if b["status"] in ("succeeded", "failed"):
                break
            time.sleep(0.2)
        assert b["status"] == "succeeded", b
        assert b["done"] == 5 and b["errors"] == 1 and b["progress"] == 1.0
        assert max(seen) == 5 and all(0 <= n <= 5 for n in seen)
        page = c.get(b["links"]["results"], params={"limit": 3}).json()
        rest = c.get(page["links"]["next"]).json()
        rows = page["items"] + rest["items"]
        assert [r["trip_id"] for r in rows] == [t["trip_id"] for t in trips]
        assert [r["status"] for r in rows] == ["ok"] * 4 + ["error"]
        assert rows[4]["problem"]["type"].endswith("soc-out-of-range")
        # the same route from a higher SOC spends no more fuel and ends higher
        ends = [r["results"]["ev_cs"]["soc_final"] for r in rows[:4]]
        assert ends == sorted(ends) and ends[0] < 0.5
        text = c.get(b["links"]["csv"]).text
        lines = list(csv.DictReader(io.StringIO(text)))
        assert [float(x["soc_final"]) for x in lines[:4]] == ends
        assert c.get(b["links"]["parquet"]).content[:4] == b"PAR1"
