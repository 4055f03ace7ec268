"""``/v1/plans`` (create, read, route GeoJSON) and ``/v1/jobs/{id}`` (background plans)."""

from __future__ import annotations

from functools import partial
from typing import Annotated, Any

from fastapi import APIRouter, Header, Response
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from app.deps import Services, ServicesDep
from app.problems import ApiProblem
from app.routes import ERRORS
from app.schemas import JobOut, PlanOut, PlanRequest, ProgressRequest, RouteFeature
from app.services.preflight import preflight_plan
from app.store import new_id

router = APIRouter(prefix="/v1", responses={k: ERRORS[k] for k in (400, 404, 413, 422, 500, 503)})


def plan_links(plan_id: str) -> dict[str, str]:
    base = f"/v1/plans/{plan_id}"
    return {"self": base, "route_geojson": f"{base}/route.geojson", "report": f"{base}/report",
            "job": f"/v1/jobs/{plan_id}", "progress": f"{base}/progress", "revisions": f"{base}/revisions"}


def plan_out(plan_id: str, created_at: float, plan: dict[str, Any]) -> dict[str, Any]:
    return {"id": plan_id, "created_at": created_at, "links": plan_links(plan_id), **plan}


def job_out(job: dict[str, Any]) -> dict[str, Any]:
    links = {"self": f"/v1/jobs/{job['id']}"}
    if job["status"] == "succeeded":
        links["plan"] = f"/v1/plans/{job['id']}"
        links["report"] = f"/v1/plans/{job['id']}/report"
    return {k: job[k] for k in ("id", "kind", "status", "stage", "progress", "created_at", "updated_at", "error")} | {
        "links": links}


def _record(svc: Services, fut) -> None:
    """Metrics of a finished plan computation (sync or job); the runner records crashes in the store."""

    def done(f) -> None:
        if f.cancelled():
            return
        if f.exception() is not None:
            if not svc.runner.stopping:
                svc.metrics.jobs.labels("crashed").inc()
            return
        res = f.result()
        if res.get("ok"):
            svc.metrics.jobs.labels("succeeded").inc()
            for stage, t in (res["plan"].get("timings_s") or {}).items():
                if t is not None:
                    svc.metrics.stages.labels(stage).observe(float(t))
        else:
            svc.metrics.jobs.labels("failed").inc()

    fut.add_done_callback(done)


def _accepted(svc: Services, job_id: str) -> JSONResponse:
    job = svc.store.get_job(job_id)
    assert job is not None
    return JSONResponse(JobOut.model_validate(job_out(job)).model_dump(mode="json"), status_code=202,
                        headers={"Location": f"/v1/jobs/{job_id}", "Retry-After": "1"})


@router.post(
    "/plans", tags=["plans"], status_code=201, response_model=PlanOut, summary="Plan a trip",
    responses={202: {"model": JobOut, "description": "Accepted: the plan runs as a job; poll the Location "
                     "(/v1/jobs/{id}) for progress and then the plan"}},
)
async def create_plan(
    body: PlanRequest, svc: ServicesDep, response: Response,
    prefer: Annotated[str | None, Header(description="`respond-async` to always get a job (202)",
                                         max_length=200)] = None,
):
    """Route -> road grade -> predicted velocity -> each strategy -> CO2, stored under a new id.

    Small plans answer at once (201, the Plan). A plan whose DP grid is larger than
    `PHEV_JOB_THRESHOLD_CELLS`, one still running after `PHEV_REQUEST_TIMEOUT_S`, or any plan
    sent with `Prefer: respond-async` answers 202 with a job whose status URL reports progress
    and then links the plan.
    """
    s = svc.settings
    if svc.runner.pending >= s.max_pending:
        raise ApiProblem(503, "overloaded", "Too many plans in progress",
                         f"{svc.runner.pending} plans/simulations are queued or running (limit {s.max_pending}, "
                         "PHEV_MAX_PENDING); retry shortly", headers={"Retry-After": "2"})
    options = body.options_dict()
    request = body.model_dump(mode="json")
    est = await run_in_threadpool(preflight_plan, body.origin.pair(), body.destination.pair(), options, s)
    job_id = new_id()
    await run_in_threadpool(partial(svc.store.create_job, job_id, "plan", request, owner=svc.runner.instance,
                                    lease_s=s.job_lease_s))
    fut = svc.runner.submit_plan(job_id, request, options, attempt=1)
    _record(svc, fut)
    as_job = (prefer is not None and "respond-async" in prefer.lower()) or est.dp_cells > s.job_threshold_cells
    if as_job:
        return await run_in_threadpool(_accepted, svc, job_id)
    res = await svc.runner.wait(fut, s.request_timeout_s)
    if res is None:
        return await run_in_threadpool(_accepted, svc, job_id)
    if not res["ok"]:
        p = res["problem"]
        raise ApiProblem(p["status"], p["type"].rsplit(":", 1)[-1], p["title"], p["detail"],
                         **{k: v for k, v in p.items() if k not in ("type", "title", "status", "detail", "instance")})
    stored = await run_in_threadpool(svc.store.get_plan, job_id)
    created = stored[0] if stored else 0.0
    response.headers["Location"] = f"/v1/plans/{job_id}"
    return plan_out(job_id, created, res["plan"])


def _not_found(kind: str, plan_id: str) -> ApiProblem:
    return ApiProblem(404, f"unknown-{kind}", f"Unknown {kind}", f"no {kind} with id {plan_id!r}")


async def load_plan(svc: Services, plan_id: str) -> tuple[float, dict[str, Any]]:
    stored = await run_in_threadpool(svc.store.get_plan, plan_id)
    if stored is None:
        job = await run_in_threadpool(svc.store.get_job, plan_id)
        if job is not None and job["status"] != "succeeded":
            raise ApiProblem(404, "plan-not-ready", "Plan not ready",
                             f"plan {plan_id!r} is {job['status']}; see /v1/jobs/{plan_id}", job=f"/v1/jobs/{plan_id}")
        raise _not_found("plan", plan_id)
    return stored


@router.get("/plans/{plan_id}", tags=["plans"], response_model=PlanOut, summary="A stored plan")
async def get_plan(plan_id: str, svc: ServicesDep):
    created, plan = await load_plan(svc, plan_id)
    return plan_out(plan_id, created, plan)


@router.delete("/plans/{plan_id}", tags=["plans"], status_code=204, summary="Delete a stored plan",
               responses={204: {"description": "Deleted (the plan and its job)"}, 409: ERRORS[409]})
async def delete_plan(plan_id: str, svc: ServicesDep) -> Response:
    """Delete the plan and its job record. A plan whose job is still queued or running answers
    409 (its worker would store it again): wait for the job, then delete. Deleting is final;
    `PHEV_PLAN_RETENTION_DAYS` deletes old plans on its own."""
    job = await run_in_threadpool(svc.store.get_job, plan_id)
    if job is not None and job["status"] in ("queued", "running"):
        raise ApiProblem(409, "job-unfinished", "Job still running",
                         f"plan {plan_id!r} is still {job['status']}; delete it once /v1/jobs/{plan_id} has finished",
                         job=f"/v1/jobs/{plan_id}")
    if not await run_in_threadpool(svc.store.delete_plan, plan_id):
        raise _not_found("plan", plan_id)
    for key in [k for k in svc.svg_cache if k[0] == plan_id]:
        svc.svg_cache.pop(key, None)
    return Response(status_code=204)


@router.get("/plans/{plan_id}/route.geojson", tags=["plans"], response_model=RouteFeature,
            summary="The plan's route as a GeoJSON Feature",
            responses={200: {"content": {"application/geo+json": {}}}})
async def get_plan_route(plan_id: str, svc: ServicesDep):
    _, plan = await load_plan(svc, plan_id)
    return JSONResponse(plan["route"]["geojson"], media_type="application/geo+json")


def _replan(svc: Services, plan_id: str, created: float, plan: dict[str, Any], body: ProgressRequest):
    from app.services.replan import ProgressError, plan_context, progress

    ctx = plan_context(plan_id, plan, created)
    last = svc.store.last_revision(plan_id)
    last_m = float((last or {}).get("position", {}).get("distance_m") or 0.0)
    try:
        rev = progress(ctx, soc=body.soc, time_s=body.time_s, lat_deg=body.lat_deg, lon_deg=body.lon_deg,
                       distance_m=body.distance_m, speed_mps=body.speed_mps, last_distance_m=last_m,
                       horizon_m=body.horizon_m)
    except ProgressError as exc:
        raise ApiProblem(422, "invalid-progress", "Progress report does not fit the plan", str(exc)) from None
    n, now = svc.store.add_revision(plan_id, body.model_dump(mode="json"), rev)
    return {"plan_id": plan_id, "revision": n, "created_at": now,
            "links": {"self": f"/v1/plans/{plan_id}/revisions/{n}", "plan": f"/v1/plans/{plan_id}",
                      "revisions": f"/v1/plans/{plan_id}/revisions"}, **rev}


@router.post("/plans/{plan_id}/progress", tags=["plans"], status_code=201,
             summary="Report the vehicle's position, SOC and time; get the plan for the rest of the trip")
async def post_progress(plan_id: str, body: ProgressRequest, svc: ServicesDep, response: Response):
    """The rest of the route from the snapped position (re-routed when off the route), the SOC
    reference from the current SOC to the floor (thesis eq. 4.6), the equivalence factor of the
    charge-depletion plan for the rest, and the eco velocity ahead; stored as the plan's next
    revision (`GET /v1/plans/{id}/revisions`)."""
    created, plan = await load_plan(svc, plan_id)
    out = await run_in_threadpool(_replan, svc, plan_id, created, plan, body)
    response.headers["Location"] = out["links"]["self"]
    return out


@router.get("/plans/{plan_id}/revisions", tags=["plans"], summary="Every re-plan of a plan, oldest first")
async def get_revisions(plan_id: str, svc: ServicesDep):
    await load_plan(svc, plan_id)
    revs = await run_in_threadpool(svc.store.list_revisions, plan_id)
    return {"plan_id": plan_id, "count": len(revs), "revisions": revs}


@router.get("/plans/{plan_id}/revisions/{revision}", tags=["plans"], summary="One re-plan of a plan")
async def get_revision(plan_id: str, revision: int, svc: ServicesDep):
    await load_plan(svc, plan_id)
    revs = await run_in_threadpool(svc.store.list_revisions, plan_id)
    for r in revs:
        if r["revision"] == revision:
            return {"plan_id": plan_id, **r}
    raise ApiProblem(404, "unknown-revision", "Unknown revision",
                     f"plan {plan_id!r} has {len(revs)} revision(s); no revision {revision}")


@router.get("/jobs/{job_id}", tags=["jobs"], response_model=JobOut, summary="Status of a background plan")
async def get_job(job_id: str, svc: ServicesDep):
    """`queued` -> `running` (with `stage` and `progress`) -> `succeeded` (links the plan) or
    `failed` (with the problem). A job unfinished when the server stopped reads `failed`."""
    job = await run_in_threadpool(svc.store.get_job, job_id)
    if job is None:
        raise _not_found("job", job_id)
    return job_out(job)
