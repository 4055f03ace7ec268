"""Benchmark of ``route()`` alone (issue #28): hot p50, against networkx, where it spends it.

Run:  python bench/bench_route.py [--pairs 400] [--rounds 2] [--baseline REV] [--no-write]

For Columbus and Portland, on the same ``--pairs`` random node pairs (seed 2026, the pairs of
``bench_gis``), in a fresh process per measurement after ``prepare()`` and a warm-up:

* ``route()`` hot: one pass over the pairs, snap + search + polyline + itinerary + ETA, p50;
* ``route()`` and ``networkx.shortest_path_length`` (Dijkstra on a DiGraph of the same road
  graph, weight = length) interleaved pair by pair, p50 of each and their ratio (the ratio is
  what load does not change much: both run in the same process, one right after the other);
* cProfile over 300 ``route()`` calls: the shares of the search (``Searcher.run_arcs``),
  ``_assemble`` (polyline, itinerary, ETA), snapping (``snap_point``) and the code in
  ``gis/traveltime.py``.

``--baseline REV`` also measures the git revision ``REV`` (extracted with ``git archive`` into a
temporary folder, not a worktree), alternating base / current processes ``--rounds`` times, so
that before and after sit in the same run; the table gives both and their ratios. The base
copy compiles its own numba cache the first time (minutes on a loaded machine).

Prints a table and replaces its own section of ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime as dt
import json
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = Path(os.environ.get("PHEV_BENCH_ROOT", HERE.parent)).resolve()
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(HERE))
from _report import extract_revision, machine, markers, write_section  # noqa: E402

START, END = markers("bench_route")
REGIONS = ("columbus", "portland")


def _ms(a: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(a), q)) * 1e3


def measure(name: str, n_pairs: int, n_profile: int = 300) -> dict:  # noqa: C901
    """Measure one region in this process (uses only APIs the baseline also has)."""
    import networkx as nx

    from gis.regions import load_region
    from gis.routing import prepare, route

    region = load_region(name)
    g = region.graph
    prepare(region)
    node_g = nx.DiGraph()
    for u, v, w in zip(g.edge_u.tolist(), g.edge_v.tolist(), g.edge_length_m.tolist(), strict=True):
        if not node_g.has_edge(u, v) or node_g[u][v]["w"] > w:
            node_g.add_edge(u, v, w=w)
    rng = np.random.default_rng(2026)
    pairs = [(a, b) for a, b in rng.integers(0, g.n_nodes, size=(n_pairs, 2)).tolist() if a != b]
    ends = [
        (
            (float(g.node_lat_deg[a]), float(g.node_lon_deg[a])),
            (float(g.node_lat_deg[b]), float(g.node_lon_deg[b])),
        )
        for a, b in pairs
    ]
    for pa, pb in ends[:30]:  # warm-up
        route(region, pa, pb, snap_prevention=())
    hot, c_hot = [], []
    for pa, pb in ends:
        c = time.process_time()
        t = time.perf_counter()
        route(region, pa, pb, snap_prevention=())
        hot.append(time.perf_counter() - t)
        c_hot.append(time.process_time() - c)
    t_r, t_nx, shorter = [], [], 0
    for (a, b), (pa, pb) in zip(pairs, ends, strict=True):
        t = time.perf_counter()
        r = route(region, pa, pb, snap_prevention=())
        t_r.append(time.perf_counter() - t)
        t = time.perf_counter()
        d = nx.shortest_path_length(node_g, a, b, weight="w")
        t_nx.append(time.perf_counter() - t)
        # a turn-aware route is never shorter than the plain shortest path
        shorter += r.length_m < d * (1 - 1e-9) - 1e-9
    prof = cProfile.Profile()
    sel = ends[:n_profile]
    prof.enable()
    for pa, pb in sel:
        route(region, pa, pb, snap_prevention=())
    prof.disable()
    st = pstats.Stats(prof)
    total = search = assemble = snap = tt = 0.0
    for (file, _line, func), (_cc, _nc, tottime, cumtime, _callers) in st.stats.items():  # type: ignore[attr-defined]
        f = file.replace(os.sep, "/")
        if f.endswith("gis/routing.py") and func == "route":
            total = cumtime
        elif (f.endswith("gis/routing.py") and func == "_assemble") or (
            f.endswith("gis/route_assembly.py") and func == "assemble"
        ):
            assemble = cumtime
        elif f.endswith("gis/routing.py") and func == "snap_point":
            snap = cumtime
        elif f.endswith("gis/search.py") and func == "run_arcs":
            search = cumtime
        if f.endswith("gis/traveltime.py"):
            tt += tottime
    return {
        "region": name,
        "n_nodes": g.n_nodes,
        "n_states": g.n_states,
        "pairs": len(pairs),
        "hot_p50_ms": _ms(hot, 50),
        "hot_p90_ms": _ms(hot, 90),
        "hot_cpu_p50_ms": _ms(c_hot, 50),
        "inter_route_p50_ms": _ms(t_r, 50),
        "inter_nx_p50_ms": _ms(t_nx, 50),
        "shorter_than_nx": int(shorter),
        "profile_calls": len(sel),
        "share_search": search / total,
        "share_assemble": assemble / total,
        "share_snap": snap / total,
        "share_traveltime": tt / total,
        "load": os.getloadavg()[0],
    }


def _child(root: Path, name: str, n_pairs: int) -> dict:
    env = dict(os.environ, PHEV_BENCH_ROOT=str(root), PYTHONPATH=str(root))
    out = subprocess.run(
        [sys.executable, str(HERE / "bench_route.py"), "--child", name, "--pairs", str(n_pairs)],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
    )
    if out.returncode:
        raise RuntimeError(f"child {root} {name} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _median(rs: list[dict], k: str) -> float:
    return float(np.median([r[k] for r in rs]))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--baseline", default=None, help="git revision to measure alongside")
    ap.add_argument("--regions", default=",".join(REGIONS))
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ.setdefault("PHEV_CACHE_DIR", str(Path(tempfile.gettempdir()) / "phev-bench-cache"))
    if args.child:
        print(json.dumps(measure(args.child, args.pairs)))
        return 0

    base_rev = None
    trees = {"current": HERE.parent}
    if args.baseline:
        base_rev = subprocess.run(
            ["git", "rev-parse", "--short=10", args.baseline],
            cwd=HERE.parent,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        trees = {"base": extract_revision(base_rev), "current": HERE.parent}
    regions = args.regions.split(",")
    res: dict[tuple[str, str], list[dict]] = {}
    for _ in range(args.rounds):
        for name in regions:
            for label, root in trees.items():
                r = _child(root, name, args.pairs)
                res.setdefault((label, name), []).append(r)
                print(label, json.dumps(r), flush=True)

    head = (
        "| measure | " + " | ".join(f"{n} {lbl}" for n in regions for lbl in trees) + " | target |"
    )
    lines = [head, "|---|" + "---|" * (len(regions) * len(trees)) + "---|"]

    def row(label: str, fmt, target: str = "") -> None:
        cells = [fmt(res[(lbl, n)]) for n in regions for lbl in trees]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {target} |")

    row(
        "route() hot p50 / p90 [ms]",
        lambda r: f"{_median(r, 'hot_p50_ms'):.3f} / {_median(r, 'hot_p90_ms'):.2f}",
        "p50 <= 0.4 ms",
    )
    row("route() hot CPU time p50 [ms]", lambda r: f"{_median(r, 'hot_cpu_p50_ms'):.3f}")
    row("interleaved: route() p50 [ms]", lambda r: f"{_median(r, 'inter_route_p50_ms'):.3f}")
    row(
        "interleaved: networkx shortest_path_length p50 [ms]",
        lambda r: f"{_median(r, 'inter_nx_p50_ms'):.2f}",
    )
    row(
        "**networkx / route() (same process, interleaved)**",
        lambda r: f"**{_median(r, 'inter_nx_p50_ms') / _median(r, 'inter_route_p50_ms'):.1f}x**",
        ">= 40x",
    )
    row(
        "routes shorter than networkx's plain shortest path",
        lambda r: str(max(x["shorter_than_nx"] for x in r)),
        "0",
    )
    n_prof = res[("current", regions[0])][0]["profile_calls"]
    row(
        f"cProfile, {n_prof} calls: search (Searcher.run_arcs)",
        lambda r: f"{100 * _median(r, 'share_search'):.0f} %",
    )
    row(
        "cProfile: _assemble (polyline, itinerary, ETA)",
        lambda r: f"{100 * _median(r, 'share_assemble'):.0f} %",
    )
    row("cProfile: snap_point (both ends)", lambda r: f"{100 * _median(r, 'share_snap'):.0f} %")
    row(
        "cProfile: code in gis/traveltime.py",
        lambda r: f"{100 * _median(r, 'share_traveltime'):.0f} %",
    )
    row("load average (1 min) at the end of the process", lambda r: f"{_median(r, 'load'):.1f}")
    if base_rev:
        for n in regions:
            b, c = res[("base", n)], res[("current", n)]
            hot = _median(b, "hot_p50_ms") / _median(c, "hot_p50_ms")
            rb = _median(b, "inter_nx_p50_ms") / _median(b, "inter_route_p50_ms")
            rc = _median(c, "inter_nx_p50_ms") / _median(c, "inter_route_p50_ms")
            lines.append(
                f"\n{n}: route() hot p50 {hot:.2f}x faster than {base_rev}; against networkx "
                f"{rb:.1f}x ({base_rev}) -> {rc:.1f}x (current)."
            )
    table = "\n".join(lines)
    print(table)
    if args.no_write:
        return 0
    n_pairs = res[("current", regions[0])][0]["pairs"]
    section = "\n".join(
        [
            START,
            "## route() (`bench/bench_route.py`)",
            "",
            f"Run {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC on {machine()}; load "
            f"average {os.getloadavg()[0]:.1f} at the end (the machine was shared: compare "
            "ratios within the run, not absolute times).",
            "",
            f"{n_pairs} random node pairs per region (seed 2026), `snap_prevention=()`; each "
            "column is the median over "
            f"{args.rounds} fresh processes"
            + (
                f", alternating the base revision `{base_rev}` (before) and the current tree "
                "(after) so both saw the same load"
                if base_rev
                else ""
            )
            + ". Each process runs `prepare()` (compiled search) and 30 warm-up routes; `hot` is "
            "one pass of route() alone; `interleaved` calls route() and networkx's "
            "`shortest_path_length` (Dijkstra on a DiGraph of the same road graph, no turn rules) "
            "pair by pair, so their ratio is what the load does not change.",
            "",
            "What `route()` runs since issue #28 (2026-12-22): once the process searches "
            "compiled, the polyline, nodes, itinerary runs and the sums of the ETA come from one "
            "compiled pass over the path (`gis/_route_kernel.py`) that reads per-edge cruise "
            "times (curves included) and per-turn delays computed once per region, instead of "
            "a few dozen small NumPy calls and a per-route pricing of its edges and turns; the "
            "search marks a settled state in its stamp array (one read per relaxed arc less); "
            "snapping keeps its road-class mask per prevention tuple. A one-off command-line "
            "query still assembles with NumPy (no numba), the reference the tests compare the "
            "compiled assembly with.",
            "",
            table,
            END,
        ]
    )
    write_section("bench_route", section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
