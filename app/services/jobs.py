"""CPU work off the event loop: plans and simulations run on an executor
(:mod:`app.services.executors`: worker processes by default, a Dask cluster by setting), and
plan jobs are leased from the store (:mod:`app.store`).

The numba kernels (a DP's backward pass above all) hold the GIL for their whole call, so a
thread pool would stall the event loop and every other request; a process pool does not.
Workers are started with ``spawn`` and warmed up (regions, snapping indexes, every strategy's
kernels) before the service reports ready.

Worker functions never raise: they return ``{"ok": True, ...}`` or ``{"ok": False,
"problem": {...}}`` (exceptions with custom constructors do not survive pickling). Plan workers
write progress and the finished plan into the store themselves, with the attempt they run, so a
job's status is visible from any process or replica and survives a restart.

:class:`JobRunner` owns this server's jobs: its heartbeat renews their leases, returns jobs
whose owner died to the queue (or fails them as interrupted when no attempt is left), claims
queued jobs when a worker is free, and applies the retention setting.
"""

from __future__ import annotations

import asyncio
import functools
import logging
import os
import socket
import threading
import time
import traceback
import uuid
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Callable

    from app.settings import Settings
    from app.store import Store
    from simcore.cycles import DriveCycle

log = logging.getLogger("phev_planner.jobs")

# A short Columbus trip (Kinnear Rd -> North Broadway) that touches every kernel at warm-up.
WARM_FROM = (39.9981, -83.0400)
WARM_TO = (40.0309, -83.0291)

_STORES: dict[str, Any] = {}
HEARTBEAT_MAX_S = 5.0  # at least this often: leases, the queue and retention
RETENTION_CHECK_S = 3600.0

WORKER_CRASHED = {
    "type": "urn:phev-planner:problem:worker-crashed",
    "title": "Worker crashed",
    "status": 503,
    "detail": "the worker process computing this request stopped (out of memory?); try again, "
    "or lower soc_points / round_trips",
}


def _store(target: str) -> Store:
    from app.store import Store

    if target not in _STORES:
        _STORES[target] = Store(target, pool_size=1, migrate=False)
    return _STORES[target]


def warm_up(strategies: bool = True) -> dict[str, float]:
    """Load every bundled region (graph, DEM, snapping index, route metrics) and vehicle, and run a tiny plan
    with every registered strategy (``strategies=False``: route, profile and velocity only) so
    that numba has loaded each kernel; then the eco-velocity and re-planning kernels and the
    bundled vehicles' eco cost surfaces (:func:`app.services.replan.warm_eco`; progress updates
    run in the server process itself). Returns timings [s]."""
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
            from app.services.trip import plan_trip

            opts = PlanOptions()
            plan_trip(load_region(opts.region), None, [WARM_FROM, WARM_TO], opts, name="warm-up")
    except Exception:  # noqa: BLE001 -- a broken strategy must not keep the service down;
        # the warning logs it and requests will say so
        log.warning("warm-up plan failed:\n%s", traceback.format_exc())
    t["kernels"] = time.perf_counter() - t0
    try:  # eco velocity and re-planning: plan jobs (eco section) and progress updates use them
        from app.services.replan import warm_eco

        t["eco"] = warm_eco()
    except Exception:  # noqa: BLE001 -- as above: logged, and the requests that need it will say so
        log.warning("eco warm-up failed:\n%s", traceback.format_exc())
    return t


def init_worker(
    warm: bool, numba_threads: int = 1, catalogue: tuple[str | None, str | None] = (None, None)
) -> None:
    """Worker start: limit numba's threads, then warm up.

    The DP's backward pass opens one parallel region per time step; with more numba threads
    than free cores (several workers on few cores) each region waits for descheduled threads
    and a 10 ms DP takes a second. Parallelism comes from the worker processes instead.
    """
    import numba

    from app.services.user_vehicles import configure_process

    configure_process(*catalogue)  # stored vehicles (store path) and user regions (folder)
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


def _hold(hold_file: str | None) -> None:
    """Tests only (``PHEV_TEST_HOLD_FILE``): wait while the file exists."""
    while hold_file is not None and os.path.exists(hold_file):
        time.sleep(0.05)


def run_plan(
    store_target: str,
    job_id: str,
    request: dict[str, Any],
    options: dict[str, Any],
    attempt: int | None = None,
    hold_file: str | None = None,
    trip: Any = None,
) -> dict[str, Any]:
    """Worker: compute a plan, recording progress and the result (or the error) in the store.

    Writes carry ``attempt``: if the job was meanwhile retried elsewhere or failed, they are
    ignored (``stale: True`` in the answer) and nothing is stored twice. ``trip``: the
    preflight's :class:`app.services.trip.Trip` of this request (legs, profile, predicted
    velocity), used instead of computing them again."""
    import socket

    from app.services.planner import PlanOptions, plan

    store = _store(store_target)
    where = f"{os.getpid()}@{socket.gethostname()}"
    first = [True]

    def progress(stage: str, fraction: float) -> None:  # once per stage: a handful of writes
        store.job_progress(job_id, stage, fraction, attempt, worker=where if first[0] else None)
        first[0] = False
        _hold(hold_file)

    try:
        progress("started", 0.0)
        origin = (request["origin"]["lat_deg"], request["origin"]["lon_deg"])
        dest = (request["destination"]["lat_deg"], request["destination"]["lon_deg"])
        opts = PlanOptions.model_validate(options)
        p = plan(origin, dest, opts, progress=progress, trip=trip).to_dict()
        stored = store.finish_job(job_id, request, p, attempt)
        return {"ok": True, "plan": p, "stale": not stored}
    except BaseException as exc:  # noqa: BLE001 -- reported, never raised across the pool
        prob = _problem_dict(exc)
        try:
            store.fail_job(job_id, prob, attempt)
        except Exception:  # noqa: BLE001 -- the store itself failed: log it, still report the job
            log.error("could not record the failure of job %s:\n%s", job_id, traceback.format_exc())
        return {"ok": False, "problem": prob}


def run_simulation(
    cycle: DriveCycle,
    vehicle: str,
    strategies: list[tuple[str, dict[str, Any]]],
    problem_kw: dict[str, Any],
    include_trace: bool,
) -> dict[str, Any]:
    """Worker: each strategy on one drive cycle."""
    from app.services.user_vehicles import lookup_vehicle
    from simcore.problem import TripProblem
    from simcore.strategies import get_strategy

    try:
        problem = TripProblem.create(cycle, lookup_vehicle(vehicle), **problem_kw)
        results: dict[str, Any] = {}
        timings: dict[str, float] = {}
        for name, opts in strategies:
            t0 = time.perf_counter()
            res = get_strategy(name, **opts).solve(problem)
            timings[name] = time.perf_counter() - t0
            entry = res.summary()
            if res.audit is not None:
                entry["energy_audit"] = res.audit.as_dict()
            if include_trace:
                entry["trace"] = {
                    "time_s": res.time_s.tolist(),
                    "distance_m": res.distance_m.tolist(),
                    "soc": res.soc.tolist(),
                    "soc_ref": res.soc_ref.tolist(),
                }
            results[name] = entry
        from app.services.planner import _clean

        return {"ok": True, "results": _clean(results), "timings_s": timings}
    except BaseException as exc:  # noqa: BLE001
        return {"ok": False, "problem": _problem_dict(exc)}


class JobRunner:
    """The executor, this server's jobs and their leases, and how much work is pending."""

    def __init__(self, settings: Settings, store: Store) -> None:
        from app.services.executors import make_executor

        self.settings, self.store = settings, store
        self.kind = settings.executor
        self.instance = f"{socket.gethostname()[:32]}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        # each worker is pointed at the store (stored vehicles) and the regions folder
        init = functools.partial(
            init_worker, catalogue=(settings.store_target, str(settings.regions_folder))
        )
        self.executor = make_executor(
            settings.executor,
            settings.workers,
            warm=settings.warmup,
            dask_scheduler=settings.dask_scheduler,
            init=init,
        )
        self._lock = threading.Lock()
        self._inflight: dict[str, int] = {}  # job id -> attempt, for the heartbeat
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None
        self._next_purge = 0.0
        self._next_revision_purge = 0.0
        self.pending = 0
        #: the API's admission counter (set by ``create_app``): claimed jobs take its slots too
        self.admission: Any = None
        self.ready = False
        self.stopping = False  # set by shutdown(): work ending now was interrupted, not crashed
        #: claim queued jobs of other kinds, ``fn(runner) -> jobs started`` (each heartbeat)
        self.claimers: list[Any] = []
        self.counts = {
            "claimed": 0,
            "requeued": 0,
            "interrupted": 0,
            "crashed": 0,
            "purged": 0,
            "revisions_purged": 0,
        }

    @property
    def workers(self) -> int:
        return self.executor.workers

    def start(self) -> list[Future]:
        """Start the executor and the heartbeat; the returned futures finish when every worker is warm."""
        self.recover()
        warming = self.executor.start()
        self._beat = threading.Thread(target=self._heartbeat, name="phev-heartbeat", daemon=True)
        self._beat.start()
        return warming

    def shutdown(self) -> None:
        """Stop at once: this server's unfinished jobs are released (their leases expire now, so
        another replica or the next start retries them or marks them interrupted), queued work
        is cancelled and running workers are terminated."""
        self.ready = False
        self.stopping = True
        self._stop.set()
        with self._lock:
            ids = list(self._inflight)
        if ids:
            try:
                self.store.release_jobs(self.instance, ids)
            except Exception:  # noqa: BLE001 -- the leases then expire on their own
                log.warning(
                    "could not release %d job(s) at shutdown:\n%s", len(ids), traceback.format_exc()
                )
        self.executor.shutdown()
        if self._beat is not None:
            self._beat.join(5)

    # ---- submissions -------------------------------------------------------------------
    def track(self, job_id: str, attempt: int) -> None:
        """Renew the lease of a job this server runs by other means (an evaluation's
        coordinator thread, :func:`app.services.evaluation.run_job`) until :meth:`untrack`."""
        with self._lock:
            self._inflight[job_id] = attempt

    def untrack(self, job_id: str) -> None:
        with self._lock:
            self._inflight.pop(job_id, None)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        with self._lock:
            self.pending += 1
        try:
            fut = self.executor.submit(fn, *args)
        except BaseException:
            with self._lock:
                self.pending -= 1
            raise
        fut.add_done_callback(self._done)
        return fut

    def _done(self, fut: Future) -> None:
        with self._lock:
            self.pending -= 1

    def submit_plan(
        self,
        job_id: str,
        request: dict[str, Any],
        options: dict[str, Any],
        attempt: int,
        trip: Any = None,
    ) -> Future:
        """Run a plan job this server owns (created with ``owner=self.instance`` or claimed);
        ``trip`` is the preflight's (:func:`app.services.preflight.preflight_plan`), handed to
        the worker so that it does not route again (a claimed job has none)."""
        s = self.settings
        with self._lock:
            self._inflight[job_id] = attempt
        hold = str(s.test_hold_file) if s.test_hold_file is not None else None
        try:
            fut = self.submit(
                run_plan, s.store_target, job_id, request, options, attempt, hold, trip
            )
        except BaseException:
            with self._lock:
                self._inflight.pop(job_id, None)
            raise
        fut.job_id = job_id  # type: ignore[attr-defined]

        def done(f: Future) -> None:
            with self._lock:
                self._inflight.pop(job_id, None)
            if self.stopping or f.cancelled() or f.exception() is None:
                return  # released at shutdown, or the worker recorded the outcome itself
            self.counts["crashed"] += 1
            problem = WORKER_CRASHED | {"detail": f"{WORKER_CRASHED['detail']} ({f.exception()!s})"}
            try:
                self.store.fail_job(job_id, problem, attempt)
            except Exception:  # noqa: BLE001
                log.error(
                    "could not record the crash of job %s:\n%s", job_id, traceback.format_exc()
                )

        fut.add_done_callback(done)
        return fut

    # ---- leases ------------------------------------------------------------------------
    def recover(self) -> None:
        """Jobs whose owner's lease expired: retry (attempts left) or interrupted."""
        requeued, failed = self.store.recover_expired(self.settings.job_max_attempts)
        self.counts["requeued"] += requeued
        self.counts["interrupted"] += failed
        if requeued or failed:
            log.warning(
                "jobs of a stopped server: %d back in the queue, %d interrupted", requeued, failed
            )

    def _take_slots(self, n: int) -> list[Any]:
        """Up to ``n`` admission slots (``n`` that hold nothing without an admission counter)."""
        from app.services.admission import Slot

        if self.admission is None:
            return [Slot(lambda: None) for _ in range(n)]
        slots: list[Any] = []
        while len(slots) < n:
            slot = self.admission.try_acquire(self.settings.max_pending)
            if slot is None:
                break
            slots.append(slot)
        return slots

    def claim(self) -> int:
        """Take queued jobs (any replica's) while a worker and an admission slot are free.

        A claimed job holds one of the ``PHEV_MAX_PENDING`` slots like a request admitted by
        the API (before, jobs taken back from a dead server took none: 4 pending with a limit
        of 2). The slots are taken *before* the claim, so a request admitted meanwhile cannot
        push the total over the limit; slots the claim did not use are given back."""
        from app.schemas import PlanRequest

        free = self.workers - self.pending
        if not self.ready or self.stopping or free <= 0:
            return 0
        slots = self._take_slots(free)
        if not slots:
            return 0
        claimed: list[tuple[str, dict[str, Any], int]] = []
        try:
            claimed = self.store.claim_jobs(self.instance, len(slots), self.settings.job_lease_s)
        finally:  # the slots no claimed job took (all of them if the claim failed)
            for slot in slots[len(claimed) :]:
                slot.release()
        for k, (job_id, request, attempt) in enumerate(claimed):
            try:
                options = PlanRequest.model_validate(request).options_dict()
            except Exception as exc:  # noqa: BLE001 -- e.g. a request from an older release
                slots[k].release()
                self.store.fail_job(job_id, _problem_dict(exc), attempt)
                continue
            try:
                fut = self.submit_plan(job_id, request, options, attempt)
            except BaseException:
                for rest in slots[k : len(claimed)]:
                    rest.release()
                raise
            slots[k].release_when_done(fut)
        self.counts["claimed"] += len(claimed)
        return len(claimed)

    def beat(self) -> None:
        """One heartbeat: renew leases, recover expired jobs, claim queued ones, retention."""
        s = self.settings
        with self._lock:
            ids = list(self._inflight)
        self.store.renew_leases(self.instance, s.job_lease_s, ids)
        self.recover()
        self.claim()
        for claim in self.claimers:  # jobs of other kinds (evaluations)
            self.counts["claimed"] += claim(self)
        self.retain()

    def retain(self) -> None:
        """Retention (docs/DEPLOY.md): plans older than ``PHEV_PLAN_RETENTION_DAYS`` (hourly),
        then the oldest plans while the store holds more than ``PHEV_STORE_MAX_MB`` (every
        heartbeat: one indexed sum). Removed ids answer 410 with the reason."""
        s = self.settings
        if s.plan_retention_days > 0 and time.time() >= self._next_purge:
            self.counts["purged"] += self.store.purge_before(
                time.time() - s.plan_retention_days * 86400.0,
                f"older than {s.plan_retention_days:g} days (PHEV_PLAN_RETENTION_DAYS)",
            )
            self._next_purge = time.time() + RETENTION_CHECK_S
        if time.time() >= self._next_revision_purge:  # revisions' own retention (#29)
            from app.store.revisions_compact import purge_revisions

            self.counts["revisions_purged"] = self.counts.get("revisions_purged", 0) + (
                purge_revisions(
                    self.store,
                    keep_last=s.revision_keep_last,
                    older_than=time.time() - s.revision_retention_hours * 3600.0,
                )
            )
            self._next_revision_purge = time.time() + RETENTION_CHECK_S
        if s.store_max_mb > 0:
            self.counts["purged"] += self.store.purge_to_size(
                int(s.store_max_mb * 1e6),
                f"the store was over {s.store_max_mb:g} MB (PHEV_STORE_MAX_MB) and the "
                "oldest plans were deleted",
            )

    def _heartbeat(self) -> None:
        period = min(HEARTBEAT_MAX_S, self.settings.job_lease_s / 3.0)
        while not self._stop.wait(period):
            try:
                self.beat()
            except Exception:  # noqa: BLE001 -- a store hiccup: the next beat tries again
                log.error("job heartbeat failed:\n%s", traceback.format_exc())

    @staticmethod
    async def wait(fut: Future, timeout_s: float) -> dict[str, Any] | None:
        """The worker's answer, or None if it is still running after ``timeout_s``."""
        from app.services.executors import WorkerCrashed

        try:
            return await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(fut)), timeout_s)
        except TimeoutError:
            return None
        except (WorkerCrashed, BrokenProcessPool):
            return {"ok": False, "problem": WORKER_CRASHED}
