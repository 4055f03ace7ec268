"""``/v1/plans/{id}/report`` (HTML) and ``/v1/plans/{id}/plots/{name}.svg``.

Both are rendered once per plan, unit system and size, and cached in memory; both carry an
``ETag`` and ``Cache-Control`` (a stored plan never changes) and answer ``304`` to a
matching ``If-None-Match``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import HTMLResponse, Response
from starlette.concurrency import run_in_threadpool

from app import http_cache
from app.deps import ApiKeyDep, Services, ServicesDep
from app.routes import ERRORS
from app.routes.plans import load_plan
from app.schemas import PlanDocument
from app.services.reports import SIZES, plan_units, plot_svg, report_html, report_plots
from app.services.units import Units

router = APIRouter(
    prefix="/v1/plans", tags=["reports"], responses={k: ERRORS[k] for k in (404, 422, 500)}
)

CACHE_MAX = 400  # rendered SVGs kept in memory (plans never change once stored)
UnitsQuery = Annotated[
    Literal["si", "us"] | None,
    Query(
        description="unit system of the page: `si` (km, L, kg) or `us` (mi, gal, lb); default: US for US regions"
    ),
]
NOT_MODIFIED: dict[int | str, dict[str, Any]] = {
    304: {"description": "Not modified (`If-None-Match` matched the `ETag`)"}
}


def _svg(
    svc: Services, plan_id: str, plan: PlanDocument, name: str, units: Units, size: str
) -> str:
    key = (plan_id, name, units.system, size)
    svg = svc.svg_cache.get(key)
    if svg is None:
        svg = plot_svg(plan, name, units, size)
        if len(svc.svg_cache) >= CACHE_MAX:
            svc.svg_cache.pop(next(iter(svc.svg_cache)))
        svc.svg_cache[key] = svg
    return svg


@router.get(
    "/{plan_id}/report",
    response_class=HTMLResponse,
    summary="The plan's report page",
    operation_id="get_report",
    responses={200: {"content": {"text/html": {"schema": {"type": "string"}}}}, **NOT_MODIFIED},
)
async def get_report(
    plan_id: str, svc: ServicesDep, request: Request, api_key: ApiKeyDep, units: UnitsQuery = None
) -> Response:
    """Route over the region's roads, elevation and grade, velocity, SOC of each strategy
    against distance with SOC_ref, CO2 bars, the results table and the downloads; SVG charts
    inline at desktop and phone size, one stylesheet, no scripts."""
    created, stored = await load_plan(svc, plan_id, api_key)
    plan = await run_in_threadpool(PlanDocument.model_validate, stored)
    u = await run_in_threadpool(plan_units, plan, units)
    tag = http_cache.etag("report", plan_id, u.system)
    if http_cache.matches(request, tag):
        return http_cache.not_modified(tag, http_cache.RENDERED)

    def render() -> str:
        svgs = {
            (n, s): _svg(svc, plan_id, plan, n, u, s) for n in report_plots(plan) for s in SIZES
        }
        return report_html(plan_id, created, plan, svgs, u)

    return HTMLResponse(
        await run_in_threadpool(render), headers=http_cache.cache_headers(tag, http_cache.RENDERED)
    )


@router.get(
    "/{plan_id}/plots/{name}.svg",
    summary="One chart of the plan as SVG",
    operation_id="get_plot",
    response_class=Response,
    responses={200: {"content": {"image/svg+xml": {"schema": {"type": "string"}}}}, **NOT_MODIFIED},
)
async def get_plot(
    plan_id: str,
    name: Literal["route", "elevation", "velocity", "soc", "co2", "energy", "eco"],
    svc: ServicesDep,
    request: Request,
    api_key: ApiKeyDep,
    units: UnitsQuery = None,
    size: Annotated[
        Literal["wide", "narrow"], Query(description="desktop or phone layout")
    ] = "wide",
) -> Response:
    _, stored = await load_plan(svc, plan_id, api_key)
    plan = await run_in_threadpool(PlanDocument.model_validate, stored)
    u = await run_in_threadpool(plan_units, plan, units)
    tag = http_cache.etag("plot", plan_id, name, u.system, size)
    if http_cache.matches(request, tag):
        return http_cache.not_modified(tag, http_cache.RENDERED)
    svg = await run_in_threadpool(_svg, svc, plan_id, plan, name, u, size)
    svg = (
        svg.replace("<svg ", '<svg xmlns="http://www.w3.org/2000/svg" ', 1)
        if 'xmlns="' not in svg[:300]
        else svg
    )
    return Response(
        '<?xml version="1.0" encoding="utf-8"?>\n' + svg,
        media_type="image/svg+xml",
        headers=http_cache.cache_headers(tag, http_cache.RENDERED),
    )
