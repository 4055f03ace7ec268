"""Executing points: serially, on a fresh LocalCluster, or on an existing Dask scheduler."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, TextIO

from app.services.batch.output import varied_keys
from app.services.batch.progress import Progress
from app.services.batch.tasks import error_row, make_batches, run_batch


@dataclass
class BatchResult:
    rows: list[dict[str, Any]]
    elapsed_s: float
    n_workers: int
    n_batches: int
    where: str
    failures: list[dict[str, Any]] = field(default_factory=list)


def default_workers() -> int:
    return max(
        1,
        len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1),
    )


def local_cluster(n_workers: int | None = None) -> Any:
    """A loopback-only LocalCluster: ``n_workers`` single-threaded processes, no dashboard."""
    import warnings

    from distributed import LocalCluster

    with warnings.catch_warnings():
        # without a dashboard the scheduler still serves /health on 127.0.0.1, moving off a
        # port another cluster holds; that move is not worth a warning
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        # NUMBA_NUM_THREADS=1: the DP kernel is numba-parallel; with one worker process per
        # core, letting each also spawn a thread per core would oversubscribe the machine
        return LocalCluster(
            n_workers=n_workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            host="127.0.0.1",
            silence_logs=40,
            env={"NUMBA_NUM_THREADS": "1"},
        )


def run_points(
    points: Iterable[dict[str, Any]],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    batch_size: int | None = None,
    traces: bool = False,
    progress: bool = True,
    label: str = "sweep",
) -> BatchResult:
    """Run points and return one row per point, in order (see module docstring).

    Parameters
    ----------
    points : iterable of dict
        Run points (:func:`research.points.point`).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``). Default: a LocalCluster.
    workers : int, optional
        LocalCluster worker processes (default: the cores); 0 runs serially in this process.
    batch_size : int, optional
        Points per task (default: ~4 tasks per worker, weighted by cost).
    traces : bool
        Keep each run's down-sampled SOC trace in ``row["trace"]``.
    progress : bool
        Progress bar on stderr.
    """
    from research.points import point as complete

    pts = []
    for i, p in enumerate(points):
        q = complete(**{k: v for k, v in p.items() if k != "_index"})
        q["_index"] = i
        pts.append(q)
    with Progress(len(pts), label=label, enabled=progress) as bar:
        t0 = time.perf_counter()
        rows: list[dict[str, Any]] = []
        if scheduler is None and workers == 0:
            batches = make_batches(pts, 1, batch_size)
            for b in batches:
                out = run_batch(b, traces)
                rows.extend(out)
                bar.update(len(out), sum(r["status"] != "ok" for r in out))
            n_workers, where = 0, "serial (this process)"
        else:
            from distributed import Client, as_completed

            cluster = None
            if scheduler is None:
                cluster = local_cluster(workers)
                client = Client(cluster)
                where = f"LocalCluster ({len(cluster.workers)} workers x 1 thread, 127.0.0.1)"
            else:
                client = Client(scheduler, timeout="10s")
                where = f"Dask scheduler {scheduler}"
            try:
                n_workers = max(1, len(client.scheduler_info().get("workers", {})))
                batches = make_batches(pts, n_workers, batch_size)
                futures = {client.submit(run_batch, b, traces, pure=False): b for b in batches}
                for fut in as_completed(futures):
                    b = futures[fut]
                    try:
                        out = fut.result()
                    except Exception as exc:  # noqa: BLE001 -- the task itself died (worker lost,
                        # unpicklable...): its points become error rows and the sweep goes on
                        out = []
                        for p in b:
                            r = error_row({k: v for k, v in p.items() if k != "_index"}, exc)
                            r["_index"] = p["_index"]
                            out.append(r)
                    rows.extend(out)
                    bar.update(len(out), sum(r["status"] != "ok" for r in out))
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    rows.sort(key=lambda r: r["_index"])
    for r in rows:
        r.pop("_index", None)
    failures = [r for r in rows if r["status"] != "ok"]
    return BatchResult(
        rows=rows,
        elapsed_s=time.perf_counter() - t0,
        n_workers=n_workers,
        n_batches=len(batches),
        where=where,
        failures=failures,
    )


def report_failures(result: BatchResult, stream: TextIO | None = None) -> None:
    """One line per failed point on stderr: its varying parameters and the error."""
    stream = stream or sys.stderr
    if not result.failures:
        return
    varied = varied_keys(result.rows)
    print(f"{len(result.failures)} of {len(result.rows)} points failed:", file=stream)
    for r in result.failures:
        params = ", ".join(f"{k}={r.get(k)!r}" for k in varied) or "(single point)"
        print(f"  {params}: {r['error']}", file=stream)
