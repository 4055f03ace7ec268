"""CPU work off the event loop: plans and simulations run in a pool of worker processes.

The numba kernels (a DP's backward pass above all) hold the GIL for their whole call, so a
thread pool would stall the event loop and every other request; a process pool does not.
Workers are started with ``spawn`` and warmed up (regions, snapping indexes, every strategy's
kernels) before the service reports ready. ``PHEV_EXECUTOR=thread`` runs the same functions in
threads (debugging, tests of the wiring).

Worker functions never raise: they return ``{"ok": True, ...}`` or ``{"ok": False,
"problem": {...}}`` (exceptions with custom constructors do not survive pickling). Plan workers
write progress and the finished plan into the store themselves, so a job's status is visible
from any process and survives a restart.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import threading
import time
import traceback
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

log = logging.getLogger("phev_planner.jobs")

# A short Columbus trip (Kinnear Rd -> North Broadway) that touches every kernel at warm-up.
WARM_FROM = (39.9981, -83.0400)
WARM_TO = (40.0309, -83.0291)

_STORES: dict[str, Any] = {}

WORKER_CRASHED = {"type": "urn:phev-planner:problem:worker-crashed", "title": "Worker crashed", "status": 503,
                  "detail": "the worker process computing this request stopped (out of memory?); try again, "
                            "or lower soc_points / round_trips"}


def _store(path: str):
    from app.store import Store

    if path not in _STORES:
        _STORES[path] = Store(path)
    return _STORES[path]


def warm_up(strategies: bool = True) -> dict[str, float]:
    """Load every bundled region (graph, DEM, snapping index, route metrics) and vehicle, and run a tiny plan
    with every registered strategy (``strategies=False``: route, profile and velocity only) so
    that numba has loaded each kernel. Returns timings [s]."""
    from app.services.planner import PlanOptions, plan
    from gis.regions import list_regions, load_region
    from gis.routing import prepare
    from simcore.strategies import list_strategies
    from simcore.vehicle import list_vehicles, load_vehicle

    t: dict[str, float] = {}
    t0 = time.perf_counter()
    for name in list_regions():
        prepare(load_region(name))  # snapping index, distance/time metrics, compiled search
    for vid in list_vehicles():
        load_vehicle(vid)
    t["data"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    try:
        if strategies:
            plan(WARM_FROM, WARM_TO, PlanOptions(strategies=list_strategies(), soc_points=11))
        else:
            from app.services.planner import cycle_from_profile, join_profiles, route_legs

            opts = PlanOptions()
            prof = join_profiles(load_region(opts.region), route_legs(load_region(opts.region), [WARM_FROM, WARM_TO],
                                                                   "distance", None, None), True)
            cycle_from_profile(prof, opts, "warm-up")
    except Exception:  # a broken strategy must not keep the service down; requests will say so
        log.warning("warm-up plan failed:\n%s", traceback.format_exc())
    t["kernels"] = time.perf_counter() - t0
    return t


def init_worker(warm: bool, numba_threads: int = 1) -> None:
    """Worker start: limit numba's threads, then warm up.

    The DP's backward pass opens one parallel region per time step; with more numba threads
    than free cores (several workers on few cores) each region waits for descheduled threads
    and a 10 ms DP takes a second. Parallelism comes from the worker processes instead.
    """
    import numba

    numba.set_num_threads(max(1, min(numba_threads, int(numba.config.NUMBA_NUM_THREADS))))  # type: ignore[attr-defined]
    if warm:
        warm_up()


def ping() -> int:
    import os

    return os.getpid()


def _problem_dict(exc: BaseException) -> dict[str, Any]:
    from app.problems import internal_problem, problem_for

    p = problem_for(exc)
    if p is None:
        log.error("worker error:\n%s", traceback.format_exc())
        p = internal_problem()
    return p.to_dict()


def run_plan(store_path: str, job_id: str, request: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    """Worker: compute a plan, recording progress and the result (or the error) in the store."""
    from app.services.planner import PlanOptions, plan

    store = _store(store_path)

    def progress(stage: str, fraction: float) -> None:  # once per stage: a handful of writes
        store.job_progress(job_id, stage, fraction)

    try:
        origin = (request["origin"]["lat_deg"], request["origin"]["lon_deg"])
        dest = (request["destination"]["lat_deg"], request["destination"]["lon_deg"])
        p = plan(origin, dest, PlanOptions(**options), progress=progress)
        store.finish_job(job_id, request, p)
        return {"ok": True, "plan": p}
    except BaseException as exc:  # noqa: BLE001 -- reported, never raised across the pool
        prob = _problem_dict(exc)
        try:
            store.fail_job(job_id, prob)
        except Exception:
            log.error("could not record the failure of job %s:\n%s", job_id, traceback.format_exc())
        return {"ok": False, "problem": prob}


def run_simulation(cycle, vehicle: str, strategies: list[tuple[str, dict[str, Any]]],
                   problem_kw: dict[str, Any], include_trace: bool) -> dict[str, Any]:
    """Worker: each strategy on one drive cycle."""
    from simcore.problem import TripProblem
    from simcore.strategies import get_strategy

    try:
        problem = TripProblem.create(cycle, vehicle, **problem_kw)
        results: dict[str, Any] = {}
        timings: dict[str, float] = {}
        for name, opts in strategies:
            t0 = time.perf_counter()
            res = get_strategy(name, **opts).solve(problem)
            timings[name] = time.perf_counter() - t0
            entry = res.summary()
            if include_trace:
                entry["trace"] = {"time_s": res.time_s.tolist(), "distance_m": res.distance_m.tolist(),
                                  "soc": res.soc.tolist(), "soc_ref": res.soc_ref.tolist()}
            results[name] = entry
        from app.services.planner import _clean

        return {"ok": True, "results": _clean(results), "timings_s": timings}
    except BaseException as exc:  # noqa: BLE001
        return {"ok": False, "problem": _problem_dict(exc)}


class JobRunner:
    """The pool, and how many submissions are pending."""

    def __init__(self, kind: str, workers: int, warm: bool) -> None:
        self.kind, self.workers, self.warm = kind, workers, warm
        self._executor: Executor | None = None
        self._lock = threading.Lock()
        self.pending = 0
        self.ready = False
        self.stopping = False  # set by shutdown(): work ending now was interrupted, not crashed

    def _make(self) -> Executor:
        if self.kind == "thread":
            return ThreadPoolExecutor(self.workers, thread_name_prefix="phev-worker")
        threads = max(1, (os.cpu_count() or 1) // self.workers)
        return ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=init_worker, initargs=(self.warm, threads))

    def start(self) -> list[Future]:
        """Start the pool; the returned futures finish when every worker is warm."""
        self._executor = self._make()
        if self.kind == "process":
            return [self._executor.submit(ping) for _ in range(self.workers)]
        return []

    def shutdown(self) -> None:
        """Stop at once: queued work is cancelled and running workers are terminated (their jobs
        then read as failed at the next start, see :meth:`app.store.Store.fail_unfinished`)."""
        self.ready = False
        self.stopping = True
        ex, self._executor = self._executor, None
        if ex is None:
            return
        procs = list(getattr(ex, "_processes", {}).values()) if isinstance(ex, ProcessPoolExecutor) else []
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(5)

    def submit(self, fn, *args) -> Future:
        with self._lock:
            assert self._executor is not None, "the job runner is not started"
            try:
                fut = self._executor.submit(fn, *args)
            except BrokenProcessPool:  # a worker died (e.g. out of memory): start a new pool
                log.error("worker pool broken; restarting it")
                self._executor.shutdown(wait=False, cancel_futures=True)
                self._executor = self._make()
                fut = self._executor.submit(fn, *args)
            self.pending += 1
        fut.add_done_callback(self._done)
        return fut

    def _done(self, fut: Future) -> None:
        with self._lock:
            self.pending -= 1

    @staticmethod
    async def wait(fut: Future, timeout_s: float) -> dict[str, Any] | None:
        """The worker's answer, or None if it is still running after ``timeout_s``."""
        try:
            return await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(fut)), timeout_s)
        except TimeoutError:
            return None
        except BrokenProcessPool:
            return {"ok": False, "problem": WORKER_CRASHED}
