"""A small fleet against a live server (issue #29): 50 vehicles on the bundled trips, each with
its own stored plan, reporting every 10 s on their own clocks for 20 s. Asserted: no errors, every report
served, and the store grows by a bounded amount per revision (compact revisions). Not a
timing (bench/bench_fleet.py measures those)."""

from __future__ import annotations

import importlib.util
import sys

import pytest

from tests.app.conftest import ROOT, LiveServer


def _bench():
    spec = importlib.util.spec_from_file_location("bench_fleet", ROOT / "bench" / "bench_fleet.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_fleet"] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_a_small_fleet_is_served_without_errors_and_the_store_stays_small(tmp_path):
    bench = _bench()
    store = tmp_path / "plans.sqlite"
    server = LiveServer(store, PHEV_RATE_LIMIT_PER_MIN="1000000").start(timeout_s=600)
    try:
        # the two short Columbus trips and the Portland one (315 North x4 is the benchmark's)
        trips = bench.TRIPS[1:]
        r = bench.run_fleet(
            [server.url],
            str(store),
            vehicles=50,
            duration_s=20.0,
            every_s=10.0,
            compression=10.0,
            trips=trips,
            timeout_s=600.0,  # correctness, not speed: a report may wait on a loaded machine
        )
    finally:
        server.stop()
    assert r["errors"] == {}, r["first_errors"]
    assert r["sent"] >= 50 * 2 and r["ok"] == r["sent"]
    assert r["new_revisions"] == r["ok"]
    # a compact revision is ~1-3 KB of JSON; SQLite's pages and index add some: < 8 KB each
    # (the full ones grew the store by ~57 KB on 315 North, ~20 KB on these short trips)
    assert r["store_bytes_per_revision"] < 8000
    assert r["answer_bytes_p50"] < 4000
