"""The unit of work: a batch of points run in one process, and how points are cut into batches.

Points are grouped by trip (same cycle, vehicle and SOC window: one shared candidate table)
and cut into batches, a few per worker, so one task is seconds of work rather than
milliseconds (Dask's overhead is ~1 ms per task). A point that raises becomes a row with
``status="error"`` and the message; the other points carry on.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from app.services.batch.routes import resolve_route_cycle

if TYPE_CHECKING:
    from research.points import PointRunner

_RUNNER = None


def _runner() -> PointRunner:
    global _RUNNER
    if _RUNNER is None:
        from research.points import PointRunner

        _RUNNER = PointRunner(resolve_route_cycle)
    return _RUNNER


def error_row(params: dict[str, Any], exc: BaseException | str) -> dict[str, Any]:
    row = dict(params)
    row["status"] = "error"
    row["error"] = exc if isinstance(exc, str) else f"{type(exc).__name__}: {exc}"
    return row


def run_batch(points: list[dict[str, Any]], traces: bool = False) -> list[dict[str, Any]]:
    """Run a batch of points in this process; a failing point becomes an error row."""
    from research.points import run_point

    out = []
    for p in points:
        idx = p.get("_index")
        params = {k: v for k, v in p.items() if k != "_index"}
        try:
            row = run_point(params, traces=traces, runner=_runner())
            row["status"] = "ok"
            row["error"] = None
        except Exception as exc:  # noqa: BLE001 -- any failure of a point is reported as its row
            # (with its parameters and traceback); the sweep goes on
            row = error_row(params, exc)
            row["traceback"] = traceback.format_exc(limit=4)
        row["_index"] = idx
        out.append(row)
    return out


def _trip_key(p: dict[str, Any]) -> tuple:
    keys = (
        "cycle",
        "use_grade",
        "round_trip",
        "repeat",
        "target_distance_mi",
        "vehicle",
        "pack_kwh",
        "soc_init",
        "soc_min",
        "grid_co2_g_per_kwh",
    )
    return tuple(str(p.get(k)) for k in keys)


def make_batches(
    points: list[dict[str, Any]],
    n_workers: int,
    batch_size: int | None = None,
    weight: Callable[[dict[str, Any]], float] | None = None,
) -> list[list[dict[str, Any]]]:
    """Cut points into batches: points of one trip together, about 4 batches per worker.

    ``weight`` (default :func:`point_weight`) estimates each point's cost, so that batches
    carry similar work. Batches come back heaviest first (submitted in that order, the long
    ones do not end up alone at the tail of the run).
    """
    w = weight or point_weight
    ordered = sorted(points, key=_trip_key)
    total = sum(w(p) for p in ordered)
    if batch_size is None:
        target = max(1.0, total / max(1, 4 * n_workers))
    else:
        target = float(batch_size)
    batches: list[list[dict[str, Any]]] = []
    cur: list[dict[str, Any]] = []
    acc = 0.0
    for p in ordered:
        cur.append(p)
        acc += w(p) if batch_size is None else 1.0
        if acc >= target:
            batches.append(cur)
            cur, acc = [], 0.0
    if cur:
        batches.append(cur)
    batches.sort(key=lambda b: -sum(w(p) for p in b))
    return batches


def point_weight(p: dict[str, Any]) -> float:
    """Rough relative cost of a point: a DP (1401 SOC points on a 40 mi trip, ~3 s) is worth
    ~30 A-ECMS runs (~0.1 s); scaled by its SOC grid."""
    if p.get("strategy") == "dp":
        return 30.0 * (p.get("soc_points") or 1401) / 1401
    return 1.0
