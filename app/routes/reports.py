"""``/v1/plans/{id}/report`` (HTML) and ``/v1/plans/{id}/plots/{name}.svg``."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter
from fastapi.responses import HTMLResponse, Response
from starlette.concurrency import run_in_threadpool

from app.deps import ApiKeyDep, Services, ServicesDep
from app.routes import ERRORS
from app.routes.plans import load_plan
from app.services.reports import PLOTS, plot_svg, report_html

router = APIRouter(prefix="/v1/plans", tags=["reports"], responses={k: ERRORS[k] for k in (404, 422, 500)})

CACHE_MAX = 200  # rendered SVGs kept in memory (plans never change once stored)


def _svg(svc: Services, plan_id: str, plan: dict, name: str) -> str:
    key = (plan_id, name)
    svg = svc.svg_cache.get(key)
    if svg is None:
        svg = plot_svg(plan, name)
        if len(svc.svg_cache) >= CACHE_MAX:
            svc.svg_cache.pop(next(iter(svc.svg_cache)))
        svc.svg_cache[key] = svg
    return svg


@router.get("/{plan_id}/report", response_class=HTMLResponse, summary="The plan's report page",
            responses={200: {"content": {"text/html": {"schema": {"type": "string"}}}}})
async def get_report(plan_id: str, svc: ServicesDep, api_key: ApiKeyDep) -> HTMLResponse:
    """Route shape, elevation and grade, velocity, SOC of each strategy against distance with
    SOC_ref, CO2 bars and the table of results; SVG charts inline, no scripts or fonts."""
    created, plan = await load_plan(svc, plan_id, api_key)

    def render() -> str:
        svgs = {n: _svg(svc, plan_id, plan, n) for n in PLOTS}
        return report_html(plan_id, created, plan, svgs)

    return HTMLResponse(await run_in_threadpool(render))


@router.get("/{plan_id}/plots/{name}.svg", summary="One chart of the plan as SVG",
            response_class=Response, responses={200: {"content": {"image/svg+xml": {"schema": {"type": "string"}}}}})
async def get_plot(plan_id: str, name: Literal["route", "elevation", "velocity", "soc", "co2"], svc: ServicesDep,
                   api_key: ApiKeyDep):
    _, plan = await load_plan(svc, plan_id, api_key)
    svg = await run_in_threadpool(_svg, svc, plan_id, plan, name)
    return Response('<?xml version="1.0" encoding="utf-8"?>\n' + svg, media_type="image/svg+xml")
