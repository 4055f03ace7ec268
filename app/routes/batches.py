"""``/v1/batches``: many trips of a fleet planned as one job (issue #29 item 3).

``POST /v1/batches`` answers 202 at once with the batch job; its trips run on the executor
(:mod:`app.services.fleet_batch`), each chunk's rows and the progress are written to the store
as they finish. ``GET /v1/batches/{id}`` polls it; ``/results`` pages the rows (keyset paging
by trip index, as ``GET /v1/plans``), ``/results.csv`` and ``/results.parquet`` download all of
them once the batch has finished. A trip that cannot be planned is an error row with a
problem type; only a malformed request (4xx here) or a lost server fails the batch.
"""

from __future__ import annotations

import base64
import binascii
from functools import partial
from typing import Annotated, Any
from urllib.parse import urlencode

from fastapi import APIRouter, Query, Response
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from app.deps import ApiKeyDep, Services, ServicesDep
from app.problems import ApiProblem
from app.routes import ERRORS
from app.routes.plans import iso, overloaded
from app.schemas_batch import BatchOut, BatchPage, BatchRequest
from app.store import batches as store_batches
from app.store import new_id

router = APIRouter(
    prefix="/v1", tags=["batches"], responses={k: ERRORS[k] for k in (400, 404, 413, 422, 500, 503)}
)

CSV_MEDIA_TYPE = "text/csv; charset=utf-8"
PARQUET_MEDIA_TYPE = "application/vnd.apache.parquet"
BATCH_LINKS = {
    "self": {
        "operationId": "get_batch",
        "parameters": {"batch_id": "$response.body#/id"},
        "description": "Poll the batch (`links.self`)",
    },
    "results": {
        "operationId": "get_batch_results",
        "parameters": {"batch_id": "$response.body#/id"},
        "description": "The rows so far, one page (`links.results`)",
    },
}
ROW_EXAMPLE = {
    "items": [
        {
            "index": 0,
            "trip_id": "van-7 morning",
            "status": "ok",
            "region": "columbus",
            "vehicle": "challenge_x_phev",
            "soc_init": 0.9,
            "distance_m": 4923.4,
            "duration_s": 545.0,
            "results": {
                "ev_cs": {
                    "co2_g": 512.3,
                    "co2_g_per_mi": 167.5,
                    "fuel_g": 0.0,
                    "fuel_gal": 0.0,
                    "grid_energy_kwh": 0.9,
                    "battery_energy_kwh": 0.9,
                    "soc_final": 0.81,
                    "engine_starts": 0,
                }
            },
            "problem": None,
        },
        {
            "index": 1,
            "trip_id": "van-9",
            "status": "error",
            "region": None,
            "vehicle": "no_such_van",
            "soc_init": 0.9,
            "distance_m": None,
            "duration_s": None,
            "results": {},
            "problem": {
                "type": "urn:phev-planner:problem:unknown-vehicle",
                "title": "Unknown vehicle",
                "status": 404,
                "detail": "unknown vehicle 'no_such_van'; bundled: challenge_x_phev; stored "
                "vehicles: GET /v1/vehicles",
            },
        },
    ],
    "complete": True,
    "next_cursor": None,
    "links": {
        "self": "/v1/batches/ID/results?limit=100",
        "first": "/v1/batches/ID/results?limit=100",
    },
}


def batch_links(batch_id: str) -> dict[str, str]:
    base = f"/v1/batches/{batch_id}"
    return {
        "self": base,
        "results": f"{base}/results",
        "csv": f"{base}/results.csv",
        "parquet": f"{base}/results.parquet",
        "job": f"/v1/jobs/{batch_id}",
    }


def batch_out(job: dict[str, Any]) -> dict[str, Any]:
    out = {k: job[k] for k in ("id", "status", "stage", "progress", "trips", "done", "errors")}
    return out | {
        "error": job.get("error"),
        "created_at": iso(job["created_at"]),
        "updated_at": iso(job["updated_at"]),
        "links": batch_links(job["id"]),
    }


async def _load(svc: Services, batch_id: str, api_key: str | None) -> dict[str, Any]:
    job = await run_in_threadpool(store_batches.get_batch, svc.store, batch_id, api_key)
    if job is None:
        raise ApiProblem(404, "unknown-batch", "Unknown batch", f"no batch with id {batch_id!r}")
    return job


def _unknown_vehicles(svc: Services, body: BatchRequest, api_key: str | None) -> set[str]:
    """With API keys, the stored vehicles of other keys the trips name (those trips become
    ``unknown-vehicle`` rows, as a single plan answers 404 for them)."""
    from app.services.user_vehicles import check_owner
    from simcore.errors import UnknownVehicleError

    out = set()
    for vid in {t.vehicle for t in body.trips}:
        try:
            check_owner(svc.store, vid, api_key)
        except UnknownVehicleError:
            out.add(vid)
    return out


@router.post(
    "/batches",
    status_code=202,
    response_model=BatchOut,
    summary="Plan many trips of a fleet as one job",
    operation_id="create_batch",
    responses={
        202: {
            "description": "Accepted: the batch runs as a job; poll the Location "
            "(/v1/batches/{id}) for progress, then read its results",
            "links": BATCH_LINKS,
        }
    },
)
async def create_batch(body: BatchRequest, svc: ServicesDep, api_key: ApiKeyDep) -> JSONResponse:
    """Up to 1,000 trips (origin, destination, optional via points, vehicle id, initial SOC,
    strategies) planned on the executor, a few trips per worker task. Per trip: the CO2, fuel,
    grid energy and end SOC of each strategy, or -- a point off every region's map, an
    unknown vehicle, an SOC outside the vehicle's window, no road between the points -- an
    error row whose problem type names the cause; the batch goes on. The batch takes one of the
    `PHEV_MAX_PENDING` slots while it runs (503 `overloaded` when none is free)."""
    from app.services.fleet_batch import error_row, problem, start_batch, trip_tasks
    from gis.regions import list_regions

    s = svc.settings
    if body.region is not None and body.region not in list_regions():
        msg = f"unknown region {body.region!r}; choose from {', '.join(list_regions())} or omit it"
        raise ApiProblem(
            422,
            "validation-error",
            "Invalid request",
            f"region: {msg}",
            errors=[{"field": "region", "in": "body", "message": msg, "type": "enum"}],
        )
    slot = svc.admission.try_acquire(s.max_pending)  # before the first await
    if slot is None:
        raise overloaded(svc)
    try:
        tasks = trip_tasks(body, s)
        foreign = await run_in_threadpool(_unknown_vehicles, svc, body, api_key)
        batch_id = new_id()
        request = body.model_dump(mode="json")
        await run_in_threadpool(
            partial(
                store_batches.create_batch,
                svc.store,
                batch_id,
                request,
                owner=svc.runner.instance,
                lease_s=s.job_lease_s,
                attempts=s.job_max_attempts,
                api_key_id=api_key,
            )
        )
        if s.plan_retention_days > 0:  # old batches go with the plans' retention
            import time

            await run_in_threadpool(
                store_batches.purge_batches_before,
                svc.store,
                time.time() - s.plan_retention_days * 86400.0,
            )
        if foreign:
            rows = []
            for t in tasks:
                if t["vehicle"] in foreign:
                    msg = f"unknown vehicle {t['vehicle']!r}; stored vehicles: GET /v1/vehicles"
                    rows.append(
                        error_row(t, problem("unknown-vehicle", "Unknown vehicle", msg, 404))
                    )
            tasks = [t for t in tasks if t["vehicle"] not in foreign]
            await run_in_threadpool(
                store_batches.add_rows,
                svc.store,
                batch_id,
                rows,
                len(rows),
                len(body.trips),
                s.job_lease_s,
            )
        start_batch(
            svc, batch_id, tasks, slot, total=len(body.trips), done=len(body.trips) - len(tasks)
        )
    except BaseException:
        slot.release()
        raise
    job = await _load(svc, batch_id, api_key)
    return JSONResponse(
        BatchOut.model_validate(batch_out(job)).model_dump(mode="json"),
        status_code=202,
        headers={"Location": f"/v1/batches/{batch_id}", "Retry-After": "2"},
    )


@router.get(
    "/batches/{batch_id}",
    response_model=BatchOut,
    summary="Status of a batch",
    operation_id="get_batch",
    responses={200: {"description": "The batch", "links": BATCH_LINKS}},
)
async def get_batch(batch_id: str, svc: ServicesDep, api_key: ApiKeyDep) -> dict[str, Any]:
    """`running` (with `done` of `trips`, `errors` and `progress`) -> `succeeded` (every trip
    has its row) or `failed` (the server stopped; the rows done so far stay readable)."""
    return batch_out(await _load(svc, batch_id, api_key))


def _cursor(index: int) -> str:
    return base64.urlsafe_b64encode(f"i|{index}".encode()).decode().rstrip("=")


def _parse_cursor(cursor: str) -> int:
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)).decode()
        tag, idx = raw.split("|", 1)
        if tag != "i":
            raise ValueError(tag)
        return int(idx)
    except (ValueError, binascii.Error, UnicodeDecodeError):
        msg = "not a cursor of this batch's results; use the `next` link of a previous page, or omit it"
        raise ApiProblem(
            422,
            "validation-error",
            "Invalid request",
            f"cursor: {msg}",
            errors=[{"field": "cursor", "in": "query", "message": msg, "type": "cursor"}],
        ) from None


@router.get(
    "/batches/{batch_id}/results",
    response_model=BatchPage,
    summary="A batch's rows, one page, in trip order",
    operation_id="get_batch_results",
    responses={200: {"content": {"application/json": {"example": ROW_EXAMPLE}}}},
)
async def get_batch_results(
    batch_id: str,
    svc: ServicesDep,
    api_key: ApiKeyDep,
    limit: Annotated[int, Query(ge=1, le=1000, description="rows per page")] = 100,
    cursor: Annotated[
        str | None,
        Query(
            max_length=200,
            pattern=r"^[A-Za-z0-9_-]+$",
            description="`next` cursor of the previous page (opaque)",
        ),
    ] = None,
    status: Annotated[
        str | None,
        Query(pattern=r"^(ok|error)$", description="only rows with this status"),
    ] = None,
) -> dict[str, Any]:
    """One row per trip, in the order of the request's trips: `status: ok` with each
    strategy's `co2_g`, `fuel_gal`, `grid_energy_kwh`, `soc_final`..., or `status: error` with
    the `problem`. `links.next` (and `next_cursor`) while more rows are stored; while the batch
    runs (`complete: false`) a page holds the trips finished so far."""
    job = await _load(svc, batch_id, api_key)
    after = _parse_cursor(cursor) if cursor else -1
    rows: list[dict[str, Any]] = []
    last = after
    while len(rows) <= limit:  # a status filter may need more than one read
        got = await run_in_threadpool(store_batches.list_rows, svc.store, batch_id, last, limit + 1)
        if not got:
            break
        last = got[-1]["index"]
        rows.extend(r for r in got if status is None or r["status"] == status)
        if len(got) <= limit:
            break
    more = len(rows) > limit
    rows = rows[:limit]
    query = urlencode({"limit": limit, **({"status": status} if status else {})})
    base = f"/v1/batches/{batch_id}/results"
    links: dict[str, Any] = {
        "self": f"{base}?{query}" + (f"&{urlencode({'cursor': cursor})}" if cursor else ""),
        "first": f"{base}?{query}",
        "batch": f"/v1/batches/{batch_id}",
    }
    next_cursor = _cursor(rows[-1]["index"]) if more else None
    if next_cursor:
        links["next"] = f"{base}?{query}&{urlencode({'cursor': next_cursor})}"
    return {
        "items": rows,
        "complete": job["status"] == "succeeded",
        "next_cursor": next_cursor,
        "links": links,
    }


async def _finished_rows(svc: Services, batch_id: str, api_key: str | None) -> list[dict[str, Any]]:
    job = await _load(svc, batch_id, api_key)
    if job["status"] in ("queued", "running"):
        raise ApiProblem(
            409,
            "batch-unfinished",
            "Batch still running",
            f"batch {batch_id!r} has {job['done']} of {job['trips']} trips done; download its "
            f"results once /v1/batches/{batch_id} has succeeded (or page the rows so far: "
            f"/v1/batches/{batch_id}/results)",
        )
    return await run_in_threadpool(store_batches.list_rows, svc.store, batch_id)


_TABLE_DOC = (
    "One line per trip and strategy (an error row: one line with `problem_type` and "
    "`problem_detail`, no strategy). Columns: index, trip_id, status, problem_type, "
    "problem_detail, region, vehicle, soc_init, distance_m, duration_s, strategy, co2_g, "
    "co2_g_per_mi, fuel_g, fuel_gal, grid_energy_kwh, battery_energy_kwh, soc_final, "
    "engine_starts. 409 `batch-unfinished` while the batch runs."
)


@router.get(
    "/batches/{batch_id}/results.csv",
    summary="A batch's rows as CSV",
    operation_id="get_batch_results_csv",
    response_class=Response,
    description=_TABLE_DOC,
    responses={
        200: {"content": {"text/csv": {"schema": {"type": "string"}}}},
        409: ERRORS[409],
    },
)
async def get_batch_results_csv(batch_id: str, svc: ServicesDep, api_key: ApiKeyDep) -> Response:
    from app.services.fleet_batch import to_csv

    rows = await _finished_rows(svc, batch_id, api_key)
    text = await run_in_threadpool(to_csv, rows)
    return Response(
        text,
        media_type=CSV_MEDIA_TYPE,
        headers={"Content-Disposition": f'attachment; filename="batch-{batch_id}.csv"'},
    )


@router.get(
    "/batches/{batch_id}/results.parquet",
    summary="A batch's rows as Parquet",
    operation_id="get_batch_results_parquet",
    response_class=Response,
    description=_TABLE_DOC + " Typed columns: text, int64 (index, engine_starts), float64.",
    responses={
        200: {"content": {PARQUET_MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}}}},
        409: ERRORS[409],
    },
)
async def get_batch_results_parquet(
    batch_id: str, svc: ServicesDep, api_key: ApiKeyDep
) -> Response:
    from app.services.fleet_batch import to_parquet

    rows = await _finished_rows(svc, batch_id, api_key)
    data = await run_in_threadpool(to_parquet, rows)
    return Response(
        data,
        media_type=PARQUET_MEDIA_TYPE,
        headers={"Content-Disposition": f'attachment; filename="batch-{batch_id}.parquet"'},
    )
