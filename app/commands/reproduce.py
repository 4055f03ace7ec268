"""``phev-planner reproduce``: regenerate the thesis's chapter 4 studies, figures and report.

Every study of :mod:`research.studies` is listed as run points and executed in one batch by
:func:`app.services.batch.run_points` (the code path of ``phev-planner sweep``); the rows are
analysed, drawn (PNG and SVG, matplotlib) and written up in ``REPRODUCTION.md`` beside the
thesis's numbers. ``--quick`` uses coarser grids (fewer packs, gains, horizons, seeds and a
401-point DP) and finishes in a few minutes.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.commands._help import description

if TYPE_CHECKING:
    from collections.abc import Sequence


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="regenerate the thesis's chapter 4 studies (figures + report)",
        description=description(__doc__),
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output folder: REPRODUCTION.md, figures/, data/",
    )
    p.add_argument("--quick", action="store_true", help="coarse grids, a few minutes (CI)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="existing Dask scheduler")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="LocalCluster workers (default: cores; 0 = serial)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from app.services.batch.extra import require_sweep_extra

    serial = args.scheduler is None and args.workers == 0
    require_sweep_extra("reproduce", ["pyarrow"] if serial else ["distributed", "pyarrow"])
    t0 = time.perf_counter()
    out = reproduce(
        args.out,
        quick=args.quick,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.no_progress,
    )
    print(
        f"reproduce: {out['n_runs']} runs ({out['n_failed']} failed) in {time.perf_counter() - t0:.0f} s; "
        f"report {out['report']}, {len(out['figures'])} figures in {out['figures_dir']}"
    )
    return 0 if out["n_failed"] == 0 else 1


def _plan_eco(
    region: str,
    origin: tuple[float, float],
    destination: tuple[float, float],
    via: Sequence[tuple[float, float]],
    round_trips: int | None,
    strategies: Sequence[str],
    time_slack: float,
) -> dict[str, Any]:
    """One plan with the eco velocity, as :func:`research.eco.eco_runs` asks for it."""
    from app.services.planner import PlanOptions, plan

    opts = PlanOptions(
        region=region,
        via=list(via),
        round_trips=round_trips,
        strategies=list(strategies),
        eco_time_slack=time_slack,
    )
    return plan(origin, destination, opts).to_dict()


def reproduce(
    out_dir: str | Path,
    *,
    quick: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run every study, write figures, data and the report; returns what was written."""
    import matplotlib

    matplotlib.use("Agg")
    from app.services.batch import report_failures, run_points, write_results
    from research.figures import make_figures
    from research.report import write_report
    from research.studies import all_points, analyse_all

    t0 = time.perf_counter()
    out = Path(out_dir)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    points = all_points(quick)
    res = run_points(
        points,
        scheduler=scheduler,
        workers=workers,
        traces=True,
        progress=progress,
        label="reproduce",
    )
    report_failures(res)
    data_paths = write_results(res.rows, out / "data", stem="runs")
    analyses: dict[str, Any] = dict(analyse_all(res.rows))  # the thesis's basis (battery)
    analyses["wall"] = dict(analyse_all(res.rows, "wall"))  # beside it where they disagree
    from app.services.presets import THESIS_315_NORTH
    from app.vocabulary import DEFAULT_STRATEGIES
    from research.eco import eco_runs

    # issue #14: CO2 saved by the eco velocity
    analyses["eco"] = eco_runs(_plan_eco, THESIS_315_NORTH, DEFAULT_STRATEGIES, quick)
    from app.services.evaluation import evaluate_route
    from research.robustness import robustness_runs

    # issue #24: the strategies on realized drives, against the DP in hindsight
    analyses["robustness"] = robustness_runs(evaluate_route, THESIS_315_NORTH, quick)
    figures = make_figures(analyses, fig_dir)
    meta = {
        "quick": quick,
        "n_runs": len(res.rows),
        "n_failed": len(res.failures),
        "where": res.where,
        "batch_elapsed_s": res.elapsed_s,
        "n_batches": res.n_batches,
        "total_elapsed_s": time.perf_counter() - t0,
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {res.n_workers or 1} worker(s)",
        "failures": [
            (r.get("study"), r.get("cycle"), r.get("strategy"), r.get("error"))
            for r in res.failures
        ],
        "route_facts": route_facts(),
    }
    report = out / "REPRODUCTION.md"
    report.write_text(
        write_report(analyses, meta, figures, fig_dir.name, data_paths), encoding="utf-8"
    )
    return {
        "report": report,
        "figures": figures,
        "figures_dir": fig_dir,
        "n_runs": len(res.rows),
        "n_failed": len(res.failures),
        "elapsed_s": meta["total_elapsed_s"],
        "analyses": analyses,
    }


def route_facts() -> dict[str, Any]:
    """Facts about the two road routes, for the report (DEM or not, distance, climb)."""
    from app.services.batch import parse_route, resolve_route_cycle
    from gis.regions import load_region
    from research.studies import ROUTE_315, ROUTE_HILLY
    from simcore.units import M_PER_MI

    facts = {}
    for name in (ROUTE_315, ROUTE_HILLY):
        region = load_region(parse_route(name)[0])
        cyc = resolve_route_cycle(name, True)
        elev = cyc.elevation_m
        facts[name] = {
            "region": region.name,
            "has_dem": bool(region.has_dem),
            "one_way_mi": cyc.total_distance_m / M_PER_MI,
            "one_way_s": cyc.duration_s,
            "climb_m": float(elev.max() - elev[0]) if elev.size else 0.0,
            "max_grade": float(abs(cyc.grade).max()),
        }
    return facts


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run(argparse.Namespace()))
