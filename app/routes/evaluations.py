"""``/v1/evaluations`` (issue #24 item 3): a plan's strategies on N realized drives of its trip,
as a background job, and ``/evaluations/{id}``, its report page with the distribution plot.

The job is a row of the store's ``jobs`` table (kind ``evaluation``, :mod:`app.store.evaluations`);
its route and plan, then each realization, run on the server's executor (worker processes, or
Dask) from a coordinator thread (:func:`app.services.evaluation.run_job`).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response
from fastapi.responses import HTMLResponse, JSONResponse
from starlette.concurrency import run_in_threadpool

from app.deps import ApiKeyDep, ServicesDep
from app.problems import ApiProblem
from app.routes import ERRORS
from app.routes.plans import choose_region, iso, overloaded
from app.schemas_evaluation import (
    MAX_API_REALIZATIONS,
    NOT_TAKEN,
    EvaluationJobOut,
    EvaluationRequest,
)
from app.store import new_id

router = APIRouter(responses={k: ERRORS[k] for k in (400, 404, 413, 422, 500, 503, 507)})

TOO_MANY = {
    "description": "Too many evaluations of this API key queued or running "
    "(PHEV_MAX_EVALUATIONS_PER_KEY); retry after Retry-After",
    **{k: v for k, v in ERRORS[503].items() if k != "description"},
}
EVALUATION_LINKS = {
    "self": {
        "operationId": "get_evaluation",
        "parameters": {"evaluation_id": "$response.body#/id"},
        "description": "Poll the evaluation (`links.self`): status, progress, then the result",
    }
}


def evaluation_out(job: dict[str, Any]) -> dict[str, Any]:
    jid = job["id"]
    req = job.get("request") or {}
    return {
        **{k: job[k] for k in ("id", "status", "stage", "progress", "error")},
        "kind": "evaluation",
        "realizations": int(req.get("realizations", 0)),
        "seed": int(req.get("seed", 0)),
        "created_at": iso(job["created_at"]),
        "updated_at": iso(job["updated_at"]),
        "links": {"self": f"/v1/evaluations/{jid}", "report": f"/evaluations/{jid}"},
        "result": job.get("result"),
    }


async def _load(svc: Any, evaluation_id: str, api_key: str | None) -> dict[str, Any]:
    from app.store.evaluations import get_evaluation_job

    job = await run_in_threadpool(get_evaluation_job, svc.store, evaluation_id, api_key)
    if job is None:
        raise ApiProblem(
            404,
            "unknown-evaluation",
            "Unknown evaluation",
            f"no evaluation with id {evaluation_id!r}",
        )
    return job


def _preflight(body: EvaluationRequest, settings: Any) -> tuple[dict[str, Any], Any]:
    """The plan request's options and its trip (route, profile, predicted drive), checked as
    ``POST /v1/plans`` checks them, and the hindsight DP's grid against the DP limit."""
    from app.services.preflight import check_dp, preflight_plan

    plan_req = body.plan_request()
    options = plan_req.options_dict()
    est = preflight_plan(plan_req.origin.pair(), plan_req.destination.pair(), options, settings)
    check_dp(["dp"], options.get("strategy_options", {}).get("soc_points"), est.n_steps, settings)
    return options, est.trip


@router.post(
    "/v1/evaluations",
    tags=["evaluations"],
    status_code=202,
    response_model=EvaluationJobOut,
    summary="Evaluate a plan on realized drives (a job)",
    operation_id="create_evaluation",
    responses={
        202: {
            "description": "Accepted: poll the Location (`/v1/evaluations/{id}`) for progress "
            "and then the result",
            "links": EVALUATION_LINKS,
        },
        429: TOO_MANY,
    },
)
async def create_evaluation(
    body: EvaluationRequest, svc: ServicesDep, api_key: ApiKeyDep
) -> JSONResponse:
    """The trip as `POST /v1/plans` plans it (route, grade, predicted velocity, the DP plan),
    then `realizations` realized drives of the same route drawn from `seed` (signal states,
    queues, the driver's launches, braking and cruise speed), each strategy run on each as the
    vehicle would, and the DP in hindsight as the lower bound: `phev-planner evaluate` as a
    job. The result (`GET /v1/evaluations/{id}` when `succeeded`) is what
    `phev-planner evaluate --json` prints for the same trip and seed.

    Limits: `realizations` 1 … 200; the trip's limits are the plans'; at most
    `PHEV_MAX_EVALUATIONS_PER_KEY` evaluations of one key queued or running (429), and with
    API keys at most `PHEV_MAX_PLANS_PER_KEY` stored (507)."""
    from app.services.evaluation import counts_of, start_job
    from app.store.evaluations import (
        count_evaluations,
        count_unfinished_evaluations,
        create_evaluation_job,
    )

    s = svc.settings
    slot = svc.admission.try_acquire(s.max_pending)  # before the first await
    if slot is None:
        raise overloaded(svc)
    try:
        if s.max_evaluations_per_key > 0:
            held = await run_in_threadpool(count_unfinished_evaluations, svc.store, api_key)
            if held >= s.max_evaluations_per_key:
                raise ApiProblem(
                    429,
                    "evaluation-limit",
                    "Too many evaluations running",
                    f"{held} evaluations of this API key are queued or running, the most "
                    f"allowed (PHEV_MAX_EVALUATIONS_PER_KEY {s.max_evaluations_per_key}); "
                    "wait for one to finish (GET /v1/evaluations/{id})",
                    headers={"Retry-After": "10"},
                )
        if api_key is not None and s.max_plans_per_key > 0:
            stored = await run_in_threadpool(count_evaluations, svc.store, api_key)
            if stored >= s.max_plans_per_key:
                raise ApiProblem(
                    507,
                    "evaluation-quota-full",
                    "Too many stored evaluations",
                    f"this API key has {stored} evaluations stored, the most allowed "
                    f"(PHEV_MAX_PLANS_PER_KEY {s.max_plans_per_key}); delete some first "
                    "(DELETE /v1/evaluations/{id}) or wait for old ones to expire",
                )
        if "region" not in body.model_fields_set:
            body = await run_in_threadpool(choose_region, body)  # type: ignore[arg-type]
        from app.services.user_vehicles import check_owner

        await run_in_threadpool(check_owner, svc.store, body.vehicle, api_key)
        options, trip = await run_in_threadpool(_preflight, body, s)
        request = body.model_dump(mode="json", exclude=set(NOT_TAKEN))
        counts = counts_of(body, MAX_API_REALIZATIONS)
        job_id = new_id()
        await run_in_threadpool(
            lambda: create_evaluation_job(
                svc.store,
                job_id,
                request,
                owner=svc.runner.instance,
                lease_s=s.job_lease_s,
                api_key_id=api_key,
            )
        )
        start_job(
            svc.runner, svc.store, job_id, request, options, counts, 1, trip, done=slot.release
        )
    except BaseException:
        slot.release()
        raise
    job = await _load(svc, job_id, api_key)
    return JSONResponse(
        EvaluationJobOut.model_validate(evaluation_out(job)).model_dump(mode="json"),
        status_code=202,
        headers={"Location": f"/v1/evaluations/{job_id}", "Retry-After": "2"},
    )


@router.get(
    "/v1/evaluations/{evaluation_id}",
    tags=["evaluations"],
    response_model=EvaluationJobOut,
    summary="An evaluation: status, progress, and when done the result",
    operation_id="get_evaluation",
)
async def get_evaluation(
    evaluation_id: str, svc: ServicesDep, api_key: ApiKeyDep
) -> EvaluationJobOut:
    """`status` queued → running → succeeded | failed, `stage` (`route`, `realizations k/N`,
    `done`), `progress` [0, 1]; `result` once succeeded, `error` (a problem) once failed."""
    job = await _load(svc, evaluation_id, api_key)
    return EvaluationJobOut.model_validate(evaluation_out(job))


@router.delete(
    "/v1/evaluations/{evaluation_id}",
    tags=["evaluations"],
    status_code=204,
    summary="Delete a finished evaluation",
    operation_id="delete_evaluation",
    responses={409: ERRORS[409]},
)
async def delete_evaluation(evaluation_id: str, svc: ServicesDep, api_key: ApiKeyDep) -> Response:
    """`204`; `409 job-unfinished` while it is queued or running; `404` for an unknown id.
    Finished evaluations also go by themselves after `PHEV_PLAN_RETENTION_DAYS`."""
    from app.store.evaluations import delete_evaluation_job

    job = await _load(svc, evaluation_id, api_key)
    if not await run_in_threadpool(delete_evaluation_job, svc.store, evaluation_id, api_key):
        raise ApiProblem(
            409,
            "job-unfinished",
            "Evaluation still running",
            f"evaluation {evaluation_id!r} is {job['status']}; delete it once it has finished",
        )
    return Response(status_code=204)


@router.get("/evaluations/{evaluation_id}", response_class=HTMLResponse, include_in_schema=False)
async def evaluation_page(
    request: Request, evaluation_id: str, svc: ServicesDep, api_key: ApiKeyDep
) -> HTMLResponse:
    """The evaluation's report: the CO2 of each strategy across the realized drives."""
    from app.services.evaluation_report import render_page

    job = await _load(svc, evaluation_id, api_key)
    html = await run_in_threadpool(render_page, request, job)
    return HTMLResponse(html)
