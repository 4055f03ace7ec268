"""``/v1/plans`` (create, list, read, route GeoJSON, per-step trace CSV) and ``/v1/jobs/{id}``
(background plans).

Stored plans never change: their JSON, GeoJSON and CSV carry an ``ETag`` and ``Cache-Control``
and answer ``304`` to a matching ``If-None-Match`` (:mod:`app.http_cache`). Timestamps are
ISO 8601 in UTC; every plan and job carries ``links`` to itself and its related resources.
"""

from __future__ import annotations

from concurrent.futures import Future
from functools import partial
from typing import Annotated, Any, Literal
from urllib.parse import urlencode

from fastapi import APIRouter, Header, Path, Query, Request, Response
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from app import http_cache
from app.deps import ApiKeyDep, Services, ServicesDep
from app.problems import ApiProblem
from app.routes import ERRORS
from app.routes.http_helpers import encode_cursor, iso, parse_cursor, plan_links, wants_csv
from app.schemas import JobOut, PlanList, PlanOut, PlanRequest, ProgressRequest, RouteFeature
from app.services.preflight import preflight_plan
from app.store import new_id

router = APIRouter(
    prefix="/v1", responses={k: ERRORS[k] for k in (400, 404, 410, 413, 422, 500, 503, 507)}
)

CSV_MEDIA_TYPE = "text/csv; charset=utf-8"
PRIVATE_KEYS = ("traces",)  # stored with a plan, served by their own endpoints

# OpenAPI link objects (Swagger UI and ReDoc list them under each response): JSON targets only.
# The report (HTML) and the traces (text/csv) are in the body's `links` but not declared here:
# a client following OpenAPI links (schemathesis's stateful phase) expects JSON (issue #27).
PLAN_LINKS = {
    "self": {
        "operationId": "get_plan",
        "parameters": {"plan_id": "$response.body#/id"},
        "description": "The stored plan (`links.self`)",
    },
    "route": {
        "operationId": "get_plan_route",
        "parameters": {"plan_id": "$response.body#/id"},
        "description": "The route as GeoJSON (`links.route`)",
    },
    "job": {
        "operationId": "get_job",
        "parameters": {"job_id": "$response.body#/id"},
        "description": "The job that computed the plan (`links.job`)",
    },
}
JOB_LINKS = {
    "self": {
        "operationId": "get_job",
        "parameters": {"job_id": "$response.body#/id"},
        "description": "Poll the job (`links.self`)",
    },
    "plan": {
        "operationId": "get_plan",
        "parameters": {"plan_id": "$response.body#/id"},
        "description": "The plan, once the job succeeded (`links.plan`)",
    },
}


def public_plan(plan: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in plan.items() if k not in PRIVATE_KEYS}


def plan_out(plan_id: str, created_at: float, plan: dict[str, Any]) -> dict[str, Any]:
    return {
        "id": plan_id,
        "created_at": iso(created_at),
        "links": plan_links(
            plan_id, list(plan.get("strategies", ())), eco="eco" in (plan.get("traces") or {})
        ),
        **public_plan(plan),
    }


def job_out(job: dict[str, Any]) -> dict[str, Any]:
    links: dict[str, Any] = {"self": f"/v1/jobs/{job['id']}", "job": f"/v1/jobs/{job['id']}"}
    if job.get("kind") == "batch":  # a fleet batch (POST /v1/batches): its own resource
        base = f"/v1/batches/{job['id']}"
        links = {"batch": base, "results": f"{base}/results"} | links
    elif job["status"] == "succeeded":
        links = plan_links(job["id"], (job.get("request") or {}).get("strategies") or ()) | links
    out = {k: job[k] for k in ("id", "kind", "status", "stage", "progress", "error")}
    return out | {
        "created_at": iso(job["created_at"]),
        "updated_at": iso(job["updated_at"]),
        "links": links,
    }


def _record(svc: Services, fut: Future[Any]) -> None:
    """Metrics of a finished plan computation (sync or job); the runner records crashes in the store."""

    def done(f: Future[Any]) -> None:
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


def choose_region(body: PlanRequest) -> PlanRequest:
    """The request with ``region`` set to the first region holding all its points (bundled
    first), when the default region does not; unchanged if none holds them all (the plan then
    answers 422 naming the region a point lies in)."""
    from gis.regions import regions_containing

    points = [body.origin.pair(), body.destination.pair(), *(v.pair() for v in body.via)]
    names = regions_containing(points)
    if not names or body.region in names:
        return body
    return body.model_copy(update={"region": names[0]})


def overloaded(svc: Services) -> ApiProblem:
    s = svc.settings
    return ApiProblem(
        503,
        "overloaded",
        "Too many plans and simulations in progress",
        f"{svc.admission.count} plans/simulations are queued or running (limit {s.max_pending}, "
        "PHEV_MAX_PENDING); retry after the time in Retry-After",
        headers={"Retry-After": "2"},
    )


def _accepted(svc: Services, job_id: str) -> JSONResponse:
    job = svc.store.get_job(job_id)
    assert job is not None
    return JSONResponse(
        JobOut.model_validate(job_out(job)).model_dump(mode="json"),
        status_code=202,
        headers={"Location": f"/v1/jobs/{job_id}", "Retry-After": "1"},
    )


@router.post(
    "/plans",
    tags=["plans"],
    status_code=201,
    response_model=PlanOut,
    summary="Plan a trip",
    responses={
        201: {
            "description": "The plan, stored under `id` (`Location: /v1/plans/{id}`)",
            "links": PLAN_LINKS,
        },
        202: {
            "model": JobOut,
            "description": "Accepted: the plan runs as a job; poll the Location "
            "(/v1/jobs/{id}) for progress and then the plan",
            "links": JOB_LINKS,
        },
    },
)
async def create_plan(
    body: PlanRequest,
    svc: ServicesDep,
    response: Response,
    api_key: ApiKeyDep,
    prefer: Annotated[
        str | None, Header(description="`respond-async` to always get a job (202)", max_length=200)
    ] = None,
) -> Any:
    """Route -> road grade -> predicted velocity -> each strategy -> CO2, stored under a new id.

    Small plans answer at once (201, the Plan). A plan whose DP grid is larger than
    `PHEV_JOB_THRESHOLD_CELLS`, one still running after `PHEV_REQUEST_TIMEOUT_S`, or any plan
    sent with `Prefer: respond-async` answers 202 with a job whose status URL reports progress
    and then links the plan.
    """
    s = svc.settings
    slot = svc.admission.try_acquire(
        svc.settings.max_pending
    )  # before the first await: admission is atomic
    if slot is None:
        raise overloaded(svc)
    if api_key is not None and s.max_plans_per_key > 0:
        try:
            held = await run_in_threadpool(svc.store.count_plans, api_key)
        except BaseException:
            slot.release()
            raise
        if held >= s.max_plans_per_key:
            slot.release()
            raise ApiProblem(
                507,
                "plan-quota-full",
                "Too many stored plans",
                f"this API key has {held} stored plans, the most allowed "
                f"(PHEV_MAX_PLANS_PER_KEY {s.max_plans_per_key}); delete some first "
                "(DELETE /v1/plans/{id}) or wait for old ones to expire",
            )
    try:
        if "region" not in body.model_fields_set:  # no region given: the one holding the points
            body = await run_in_threadpool(choose_region, body)
        from app.services.user_vehicles import check_owner

        # with API keys, only the key's own stored vehicles (before any work is done)
        await run_in_threadpool(check_owner, svc.store, body.vehicle, api_key)
        options = body.options_dict()
        request = body.model_dump(mode="json")
        est = await run_in_threadpool(
            preflight_plan, body.origin.pair(), body.destination.pair(), options, s
        )
        job_id = new_id()
        await run_in_threadpool(
            partial(
                svc.store.create_job,
                job_id,
                "plan",
                request,
                owner=svc.runner.instance,
                lease_s=s.job_lease_s,
                api_key_id=api_key,
            )
        )
        fut = svc.runner.submit_plan(job_id, request, options, attempt=1, trip=est.trip)
    except BaseException:
        slot.release()
        raise
    slot.release_when_done(fut)
    _record(svc, fut)
    as_job = (
        prefer is not None and "respond-async" in prefer.lower()
    ) or est.dp_cells > s.job_threshold_cells
    if as_job:
        return await run_in_threadpool(_accepted, svc, job_id)
    res = await svc.runner.wait(fut, s.request_timeout_s)
    if res is None:
        return await run_in_threadpool(_accepted, svc, job_id)
    if not res["ok"]:
        p = res["problem"]
        raise ApiProblem(
            p["status"],
            p["type"].rsplit(":", 1)[-1],
            p["title"],
            p["detail"],
            **{
                k: v
                for k, v in p.items()
                if k not in ("type", "title", "status", "detail", "instance")
            },
        )
    stored = await run_in_threadpool(svc.store.get_plan, job_id)
    created = stored[0] if stored else 0.0
    response.headers["Location"] = f"/v1/plans/{job_id}"
    return plan_out(job_id, created, res["plan"])


def _not_found(kind: str, plan_id: str) -> ApiProblem:
    return ApiProblem(404, f"unknown-{kind}", f"Unknown {kind}", f"no {kind} with id {plan_id!r}")


async def load_plan(
    svc: Services, plan_id: str, api_key: str | None = None
) -> tuple[float, dict[str, Any]]:
    """The stored plan (with API keys, only the key's own: another key's plan is a 404)."""
    stored = await run_in_threadpool(svc.store.get_plan, plan_id, api_key)
    if stored is None:
        job = await run_in_threadpool(svc.store.get_job, plan_id, api_key)
        if job is not None and job["status"] != "succeeded":
            raise ApiProblem(
                404,
                "plan-not-ready",
                "Plan not ready",
                f"plan {plan_id!r} is {job['status']}; see /v1/jobs/{plan_id}",
                job=f"/v1/jobs/{plan_id}",
            )
        raise await _gone_or_not_found(svc, "plan", plan_id, api_key)
    return stored


async def _gone_or_not_found(
    svc: Services, kind: str, plan_id: str, api_key: str | None
) -> ApiProblem:
    """410 ``plan-removed`` for a plan retention deleted (with when and why), else 404."""
    gone = await run_in_threadpool(svc.store.purged, plan_id, api_key)
    if gone is None:
        return _not_found(kind, plan_id)
    return ApiProblem(
        410,
        "plan-removed",
        "Plan removed",
        f"plan {plan_id!r} was deleted on {iso(gone[0])}: {gone[1]}; plan the trip again",
        removed_at=iso(gone[0]),
    )


@router.get(
    "/plans",
    tags=["plans"],
    response_model=PlanList,
    summary="Stored plans, newest first",
    operation_id="list_plans",
)
async def list_plans(
    svc: ServicesDep,
    api_key: ApiKeyDep,
    limit: Annotated[int, Query(ge=1, le=100, description="plans per page")] = 20,
    cursor: Annotated[
        str | None,
        Query(
            max_length=200,
            pattern=r"^[A-Za-z0-9_-]+$",
            description="`next` cursor of the previous page (opaque)",
        ),
    ] = None,
    region: Annotated[
        str | None, Query(max_length=100, description="only plans of this region")
    ] = None,
) -> Any:
    """One page of plans, newest first, with `links.next` (and `next_cursor`) while more remain.
    Keyset paging: a plan stored while you page never shifts or repeats a page."""
    before = parse_cursor(cursor) if cursor else None
    rows = await run_in_threadpool(svc.store.list_plans, limit + 1, before, region, api_key)
    more = len(rows) > limit
    rows = rows[:limit]
    items = []
    for r in rows:
        req = r["request"]
        items.append(
            {
                "id": r["id"],
                "created_at": iso(r["created_at"]),
                "region": req.get("region"),
                "origin": req.get("origin"),
                "destination": req.get("destination"),
                "via": req.get("via") or [],
                "strategies": req.get("strategies") or [],
                "round_trips": req.get("round_trips"),
                "distance_m": r["distance_m"],
                "duration_s": r["duration_s"],
                "links": plan_links(r["id"], req.get("strategies") or []),
            }
        )
    # query values escaped: a region of "x&cursor=evil" must stay one value in the links
    query = urlencode({"limit": limit, **({"region": region} if region else {})})
    links: dict[str, Any] = {
        "self": f"/v1/plans?{query}" + (f"&{urlencode({'cursor': cursor})}" if cursor else ""),
        "first": f"/v1/plans?{query}",
    }
    next_cursor = encode_cursor(rows[-1]["created_at"], rows[-1]["id"]) if more else None
    if next_cursor:
        links["next"] = f"/v1/plans?{query}&{urlencode({'cursor': next_cursor})}"
    return {"items": items, "next_cursor": next_cursor, "links": links}


@router.get(
    "/plans/{plan_id}",
    tags=["plans"],
    response_model=PlanOut,
    summary="A stored plan",
    operation_id="get_plan",
    responses={
        200: {
            "description": "The plan (JSON), or with `Accept: text/csv` its results table: one "
            "row per strategy",
            "content": {"text/csv": {"schema": {"type": "string"}}},
            "links": PLAN_LINKS,
        },
        304: {"description": "Not modified (`If-None-Match` matched the `ETag`)"},
    },
)
async def get_plan(
    plan_id: str,
    svc: ServicesDep,
    request: Request,
    api_key: ApiKeyDep,
    format: Annotated[
        Literal["json", "csv"] | None,
        Query(
            description="`csv`: the results table, as with `Accept: text/csv` (for links in a browser)"
        ),
    ] = None,
) -> Any:
    """The plan as stored (the same as the POST answered). `ETag` and `Cache-Control` are set
    (plans never change); `If-None-Match` with the tag answers 304. `Accept: text/csv` (or
    `?format=csv`) gives the results table as CSV instead: one row per strategy."""
    created, plan = await load_plan(svc, plan_id, api_key)
    as_csv = format == "csv" or (format is None and wants_csv(request.headers.get("accept")))
    tag = http_cache.etag("plan", plan_id, "csv" if as_csv else "json")
    headers = http_cache.cache_headers(tag, http_cache.IMMUTABLE, vary="Accept")
    if http_cache.matches(request, tag):
        return http_cache.not_modified(tag, http_cache.IMMUTABLE, vary="Accept")
    if as_csv:
        from app.services.traces import results_csv

        headers["Content-Disposition"] = f'inline; filename="plan-{plan_id}.csv"'
        return Response(results_csv(plan["strategies"]), media_type=CSV_MEDIA_TYPE, headers=headers)
    body = PlanOut.model_validate(plan_out(plan_id, created, plan)).model_dump(mode="json")
    return JSONResponse(body, headers=headers)


@router.delete(
    "/plans/{plan_id}",
    tags=["plans"],
    status_code=204,
    summary="Delete a stored plan",
    responses={204: {"description": "Deleted (the plan and its job)"}, 409: ERRORS[409]},
)
async def delete_plan(plan_id: str, svc: ServicesDep, api_key: ApiKeyDep) -> Response:
    """Delete the plan and its job record. A plan whose job is still queued or running answers
    409 (its worker would store it again): wait for the job, then delete. Deleting is final;
    `PHEV_PLAN_RETENTION_DAYS` deletes old plans on its own. With API keys, a key deletes
    only its own plans (another key's plan is a 404)."""
    job = await run_in_threadpool(svc.store.get_job, plan_id, api_key)
    if job is not None and job["status"] in ("queued", "running"):
        raise ApiProblem(
            409,
            "job-unfinished",
            "Job still running",
            f"plan {plan_id!r} is still {job['status']}; delete it once /v1/jobs/{plan_id} has finished",
            job=f"/v1/jobs/{plan_id}",
        )
    if not await run_in_threadpool(svc.store.delete_plan, plan_id, api_key):
        raise _not_found("plan", plan_id)
    for key in [k for k in svc.svg_cache if k[0] == plan_id]:
        svc.svg_cache.pop(key, None)
    return Response(status_code=204)


@router.get(
    "/plans/{plan_id}/route.geojson",
    tags=["plans"],
    response_model=RouteFeature,
    summary="The plan's route as a GeoJSON Feature",
    operation_id="get_plan_route",
    responses={
        200: {"content": {"application/geo+json": {}}},
        304: {"description": "Not modified (`If-None-Match` matched the `ETag`)"},
    },
)
async def get_plan_route(
    plan_id: str, svc: ServicesDep, request: Request, api_key: ApiKeyDep
) -> Any:
    _, plan = await load_plan(svc, plan_id, api_key)
    tag = http_cache.etag("route", plan_id)
    if http_cache.matches(request, tag):
        return http_cache.not_modified(tag, http_cache.IMMUTABLE)
    return JSONResponse(
        plan["route"]["geojson"],
        media_type="application/geo+json",
        headers=http_cache.cache_headers(tag, http_cache.IMMUTABLE),
    )


@router.get(
    "/plans/{plan_id}/trace.csv",
    tags=["plans"],
    summary="Per-step trace of one strategy (CSV)",
    operation_id="get_plan_trace",
    response_class=Response,
    responses={
        200: {
            "description": "One row per 1 s step; the columns' units are in their names",
            "content": {"text/csv": {"schema": {"type": "string"}}},
        },
        304: {"description": "Not modified (`If-None-Match` matched the `ETag`)"},
    },
)
async def get_plan_trace(
    plan_id: str,
    svc: ServicesDep,
    request: Request,
    api_key: ApiKeyDep,
    strategy: Annotated[
        str,
        Query(
            max_length=100,
            description="one of the plan's strategies, or `eco` for the eco velocity at 1 Hz",
        ),
    ],
) -> Response:
    """Per step `k` (reported at its start): `time_s`, `distance_m`, `speed_mps`, `grade`,
    `soc`, `engine_power_w`, `motor_power_w`, `battery_power_w` (> 0 discharging),
    `brake_power_w` (friction braking), `fuel_rate_g_s`. With `strategy=eco` (a plan with an
    eco velocity): the eco profile every second, `time_s`, `distance_m` (the exact position),
    `speed_mps`, `grade`; the plan's strategies ran on exactly these samples."""
    from app.services.traces import decode_trace, trace_csv

    _, plan = await load_plan(svc, plan_id, api_key)
    traces = plan.get("traces") or {}
    if strategy == "eco" and "eco" not in plan["strategies"]:
        if not plan.get("eco"):
            msg = 'the plan has no eco velocity; plan it with eco_velocity (e.g. {"time_slack": 0.05})'
            raise ApiProblem(
                422,
                "validation-error",
                "Invalid request",
                f"strategy: {msg}",
                errors=[{"field": "strategy", "in": "query", "message": msg, "type": "enum"}],
            )
        if "eco" not in traces:
            raise ApiProblem(
                404,
                "no-trace",
                "No trace stored",
                f"plan {plan_id!r} was stored before its eco velocity was kept at 1 Hz; plan the "
                "trip again",
            )
    elif strategy not in plan["strategies"]:
        msg = f"the plan has no strategy {strategy!r}; it has {', '.join(plan['strategies'])}"
        raise ApiProblem(
            422,
            "validation-error",
            "Invalid request",
            f"strategy: {msg}",
            errors=[{"field": "strategy", "in": "query", "message": msg, "type": "enum"}],
        )
    if strategy not in traces:  # (eco: checked above)
        raise ApiProblem(
            404,
            "no-trace",
            "No trace stored",
            f"plan {plan_id!r} was stored before per-step traces were kept; plan the trip again",
        )
    tag = http_cache.etag("trace", plan_id, strategy)
    if http_cache.matches(request, tag):
        return http_cache.not_modified(tag, http_cache.IMMUTABLE)
    text = await run_in_threadpool(lambda: trace_csv(decode_trace(traces[strategy])))
    headers = http_cache.cache_headers(tag, http_cache.IMMUTABLE)
    headers["Content-Disposition"] = f'attachment; filename="plan-{plan_id}-{strategy}.csv"'
    return Response(text, media_type=CSV_MEDIA_TYPE, headers=headers)


Detail = Annotated[
    Literal["compact", "full"],
    Query(
        description="`compact` (default): the SOC references and eco profile ahead as packed "
        "integer arrays and the rest of the route by reference to the plan "
        "(app/store/revisions_compact.py); `full`: every array as a JSON list and the rest of "
        "the route as GeoJSON"
    ),
]


def _context(svc: Services, plan_id: str, created: float, plan: dict[str, Any] | None) -> Any:
    """The plan's re-planning context: this worker's cached one, or built from the stored plan."""
    from app.services.replan import cached_context, plan_context

    ctx = cached_context(plan_id, created) if plan is None else None
    if ctx is None:  # not cached (or dropped from the cache meanwhile): from the stored plan
        if plan is None:
            stored = svc.store.get_plan(plan_id)
            if stored is None:
                raise _not_found("plan", plan_id)
            created, plan = stored
        ctx = plan_context(plan_id, plan, created, cache_size=svc.settings.replan_cache_plans)
    return ctx


def _revision_links(plan_id: str, n: int) -> dict[str, str]:
    return {
        "self": f"/v1/plans/{plan_id}/revisions/{n}",
        "full": f"/v1/plans/{plan_id}/revisions/{n}?detail=full",
        "plan": f"/v1/plans/{plan_id}",
        "route": f"/v1/plans/{plan_id}/route.geojson",
        "revisions": f"/v1/plans/{plan_id}/revisions",
    }


def _replan(
    svc: Services,
    plan_id: str,
    created: float,
    plan: dict[str, Any] | None,
    body: ProgressRequest,
    detail: str,
) -> Any:
    from app.services.replan import ProgressError, progress
    from app.store.revisions_compact import compact_revision, purge_revisions

    ctx = _context(svc, plan_id, created, plan)
    last = svc.store.last_revision(plan_id)
    try:  # checked against the last revision; a refused report stores nothing
        rev = progress(
            ctx,
            soc=body.soc,
            time_s=body.time_s,
            lat_deg=body.lat_deg,
            lon_deg=body.lon_deg,
            distance_m=body.distance_m,
            speed_mps=body.speed_mps,
            horizon_m=body.horizon_m,
            previous=last,
            plan_id=plan_id,
        )
    except ProgressError as exc:
        raise ApiProblem(
            422, "invalid-progress", "Progress report does not fit the plan", str(exc)
        ) from None
    small = compact_revision(rev)
    n, now = svc.store.add_revision(plan_id, body.model_dump(mode="json"), small)
    s = svc.settings
    if n % s.revision_keep_last == 0:  # this plan's own retention, every N revisions
        purge_revisions(
            svc.store,
            keep_last=s.revision_keep_last,
            older_than=now - s.revision_retention_hours * 3600.0,
            plan_id=plan_id,
        )
    out = rev if detail == "full" else small
    return {
        "plan_id": plan_id,
        "revision": n,
        "created_at": now,
        "links": _revision_links(plan_id, n),
        **out,
    }


@router.post(
    "/plans/{plan_id}/progress",
    tags=["plans"],
    status_code=201,
    response_model=None,  # the revision's documented shape is in `responses`
    summary="Report the vehicle's position, SOC and time; get the plan for the rest of the trip",
)
async def post_progress(
    plan_id: str,
    body: ProgressRequest,
    svc: ServicesDep,
    api_key: ApiKeyDep,
    detail: Detail = "compact",
) -> Any:
    """The rest of the route from the snapped position (re-routed when off the route), the SOC
    reference from the current SOC to the floor (thesis eq. 4.6), the equivalence factor of the
    charge-depletion plan for the rest, and the eco velocity ahead; stored as the plan's next
    revision (`GET /v1/plans/{id}/revisions`). Compact by default (a few KB: `detail`)."""
    from app.services.replan import cached_context

    # a plan this process re-plans already: only its key and time are read, not the plan
    stamp = await run_in_threadpool(svc.store.plan_created_at, plan_id, api_key)
    plan: dict[str, Any] | None = None
    if stamp is None or cached_context(plan_id, stamp) is None:
        stamp, plan = await load_plan(svc, plan_id, api_key)
    out = await run_in_threadpool(_replan, svc, plan_id, stamp, plan, body, detail)
    # plain JSON types already: rendered directly (FastAPI's generic encoder walks every float)
    return JSONResponse(out, status_code=201, headers={"Location": out["links"]["self"]})


def _expanded(
    svc: Services, plan_id: str, created: float, revs: list[dict[str, Any]]
) -> list[dict[str, Any]]:
    from app.store.revisions_compact import expand_revision, is_compact

    if not any(is_compact(r) for r in revs):
        return revs
    ctx = _context(svc, plan_id, created, None)
    return [expand_revision(r, ctx) for r in revs]


@router.get(
    "/plans/{plan_id}/revisions",
    tags=["plans"],
    summary="Every re-plan of a plan, oldest first",
    response_model=None,
)
async def get_revisions(
    plan_id: str, svc: ServicesDep, api_key: ApiKeyDep, detail: Detail = "compact"
) -> Any:
    """The plan's stored revisions (those retention keeps: docs/DEPLOY.md "Revisions")."""
    created, _ = await load_plan(svc, plan_id, api_key)
    revs = await run_in_threadpool(svc.store.list_revisions, plan_id)
    if detail == "full":
        revs = await run_in_threadpool(_expanded, svc, plan_id, created, revs)
    return {"plan_id": plan_id, "count": len(revs), "revisions": revs}


@router.get(
    "/plans/{plan_id}/revisions/{revision}",
    tags=["plans"],
    summary="One re-plan of a plan",
    response_model=None,
)
async def get_revision(
    plan_id: str,
    revision: Annotated[int, Path(ge=1, le=10**9)],
    svc: ServicesDep,
    api_key: ApiKeyDep,
    detail: Detail = "compact",
) -> Any:
    from app.store.revisions_compact import count_revisions
    from app.store.revisions_compact import get_revision as read_revision

    created, _ = await load_plan(svc, plan_id, api_key)
    rev = await run_in_threadpool(read_revision, svc.store, plan_id, revision)
    if rev is None:
        have = await run_in_threadpool(count_revisions, svc.store, plan_id)
        raise ApiProblem(
            404,
            "unknown-revision",
            "Unknown revision",
            f"plan {plan_id!r} has {have} revision(s) stored; no revision {revision} (removed "
            "by retention, or not made yet)",
        )
    if detail == "full":
        rev = (await run_in_threadpool(_expanded, svc, plan_id, created, [rev]))[0]
    return {"plan_id": plan_id, **rev}


@router.get(
    "/jobs/{job_id}",
    tags=["jobs"],
    response_model=JobOut,
    summary="Status of a background plan",
    operation_id="get_job",
    responses={200: {"description": "The job", "links": JOB_LINKS}},
)
async def get_job(job_id: str, svc: ServicesDep, api_key: ApiKeyDep) -> Any:
    """`queued` -> `running` (with `stage` and `progress`) -> `succeeded` (links the plan) or
    `failed` (with the problem). A job unfinished when the server stopped reads `failed`."""
    job = await run_in_threadpool(svc.store.get_job, job_id, api_key)
    if job is None:
        raise await _gone_or_not_found(svc, "job", job_id, api_key)
    return job_out(job)
