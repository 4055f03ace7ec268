"""Run many simulation points at once: batched Dask tasks, progress, failures, CSV/Parquet.

A *point* is a :func:`research.points.point` dict; a run returns one *row* per point (its
parameters and results, :func:`research.points.run_point`). :func:`run_points` executes a
list of points

* in this process (``workers=0``): the serial reference;
* on a fresh :class:`distributed.LocalCluster` (default): one single-threaded worker process
  per core, bound to 127.0.0.1, no dashboard;
* on an existing Dask cluster (``scheduler="tcp://host:port"``), e.g. the ``dask-scheduler``
  and ``dask-worker`` services of ``docker/compose.yaml``. Its workers need this project
  installed (the same image).

Points are grouped by trip (same cycle, vehicle and SOC window: one shared candidate table)
and cut into batches, a few per worker, so one task is seconds of work rather than
milliseconds (Dask's overhead is ~1 ms per task; a 0.01 s run as its own task would be
mostly overhead). A point that raises becomes a row with ``status="error"`` and the
message; the other points carry on. Rows come back in the order of the points.

Road routes (``cycle="route:..."``) are built on the worker by :func:`resolve_route_cycle`
through the planner's own route -> profile -> velocity helpers, cached per process.

Modules: :mod:`~app.services.batch.routes` (``route:`` cycles),
:mod:`~app.services.batch.tasks` (a batch run in one process; cutting points into batches),
:mod:`~app.services.batch.progress` (the progress bar), :mod:`~app.services.batch.runner`
(serial / LocalCluster / scheduler execution), :mod:`~app.services.batch.output` (CSV, Parquet,
summary).
"""

from __future__ import annotations

from app.services.batch.output import (
    RESULT_COLUMNS,
    SUMMARY_METRICS,
    summarise,
    summary_markdown,
    table_columns,
    varied_keys,
    write_results,
)
from app.services.batch.progress import Progress
from app.services.batch.routes import NAMED_ROUTES, parse_route, resolve_route_cycle, route_has_dem
from app.services.batch.runner import (
    BatchResult,
    default_workers,
    local_cluster,
    report_failures,
    run_points,
)
from app.services.batch.tasks import error_row, make_batches, point_weight, run_batch

__all__ = [
    "NAMED_ROUTES",
    "RESULT_COLUMNS",
    "SUMMARY_METRICS",
    "BatchResult",
    "Progress",
    "default_workers",
    "error_row",
    "local_cluster",
    "make_batches",
    "parse_route",
    "point_weight",
    "report_failures",
    "resolve_route_cycle",
    "route_has_dem",
    "run_batch",
    "run_points",
    "summarise",
    "summary_markdown",
    "table_columns",
    "varied_keys",
    "write_results",
]
