"""The FastAPI application: ``create_app(settings)``.

``create_app`` opens the store of plans and jobs (SQLite or PostgreSQL, migrated to the
newest schema; a store that cannot be opened raises :class:`app.store.StoreError`). The
lifespan returns jobs of a stopped server to the queue (or marks them interrupted), loads the bundled regions, DEMs and vehicles once, starts the worker pool and warms the numba
kernels, so the first request is as fast as the others. ``/docs`` and ``/redoc`` are served
from the assets of the ``fastapi-offline`` package (``/redoc`` by :mod:`app.routes.pages`,
with its logo local): they work with no internet. ``/`` is the plan page; ``/static`` holds
its stylesheet, script and the vendored map library.
"""

from __future__ import annotations

import logging
import time
from contextlib import asynccontextmanager
from typing import TYPE_CHECKING, Any

from fastapi import FastAPI
from fastapi_offline import FastAPIOffline
from starlette.concurrency import run_in_threadpool

from app import problems
from app.deps import Services
from app.services.admission import Admission
from app.services.evaluation import claim_jobs as claim_evaluations
from app.services.jobs import JobRunner, warm_up
from app.services.metrics import Metrics
from app.settings import Settings, get_settings
from app.store import Store

if TYPE_CHECKING:
    from collections.abc import AsyncIterator, Iterator

log = logging.getLogger("phev_planner.api")

DESCRIPTION = """
Plan how a plug-in hybrid spends its battery on a trip: route, road grade, predicted
velocity, power-split strategies (EV/CS, ECMS, A-ECMS, preview A-ECMS, DP) and CO2.

Errors are RFC 9457 `application/problem+json`. Map data © OpenStreetMap contributors.
"""


def load_catalogue() -> dict:
    """Regions, vehicles, cycles and strategies, loaded once."""
    from gis.places import place_index
    from gis.regions import list_regions, load_region
    from gis.routing import snapper
    from simcore.cycles import list_cycles
    from simcore.strategies import strategy_catalogue
    from simcore.vehicle import list_vehicles, load_vehicle

    regions = {}
    for name in list_regions():
        region = load_region(name)
        snapper(region)
        place_index(region)  # built once per road file and cached on disk (gis.places)
        regions[name] = region.summary()
    vehicles = {vid: load_vehicle(vid).summary() for vid in list_vehicles()}
    cycles = {c["name"]: c for c in list_cycles()}
    strategies = {entry["name"]: entry for entry in strategy_catalogue()}
    return {"regions": regions, "vehicles": vehicles, "cycles": cycles, "strategies": strategies}


def _startup(services: Services) -> None:
    t0 = time.perf_counter()
    warming = services.runner.start()  # workers warm up in their own processes meanwhile
    if warming:
        log.info("started %d worker process(es); they warm up meanwhile", len(warming))
    log.info("loading the regions (road graphs, DEMs, snapping indexes) and vehicles")
    services.catalogue.update(load_catalogue())
    if services.settings.warmup:
        # the main process routes, samples elevation and checks limits itself; with threads it
        # also runs the strategies
        log.info("loading the numba kernels of this process (compiled on the first start)")
        warm_up(strategies=services.settings.executor == "thread")
    for i, f in enumerate(warming):
        if not f.done():
            log.info("waiting for worker %d of %d to warm up", i + 1, len(warming))
        f.result()
    services.runner.ready = True
    services.runner.beat()  # take queued jobs (e.g. released by a stopped server) at once
    services.ready = True
    log.info("ready in %.1f s", time.perf_counter() - t0)


def _extra_schemas(app: FastAPI) -> None:
    """Add the models of bodies that routes parse themselves (JSON or CSV) to the components."""
    from fastapi.openapi.utils import get_openapi

    from app.routes.vehicle_body import VehicleDocument, VehicleVariant, map_reference_enums
    from app.schemas import SimulationRequest

    regions_seen: list[tuple[str, ...]] = [()]

    def openapi() -> dict[str, Any]:
        from app.services.catalogue import region_ids

        regions = tuple(region_ids())
        if regions != regions_seen[0]:  # a region added (phev-planner regions add): say so
            app.openapi_schema = None
            regions_seen[0] = regions
        if app.openapi_schema is None:
            spec = get_openapi(
                title=app.title,
                version=app.version,
                description=app.description,
                routes=app.routes,
                tags=app.openapi_tags,
            )
            comps = spec.setdefault("components", {}).setdefault("schemas", {})
            for model in (SimulationRequest, VehicleDocument, VehicleVariant):
                extra = model.model_json_schema(ref_template="#/components/schemas/{model}")
                comps.update(extra.pop("$defs", {}))
                comps[model.__name__] = extra
            map_reference_enums(comps)
            _cycle_enum(comps["SimulationRequest"])
            _region_enums(spec, list(regions))
            app.openapi_schema = spec
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def _cycle_enum(request: dict) -> None:
    """A simulation's ``cycle`` as an enum of the bundled cycles and traces (issue #27 item 7)."""
    from simcore.cycles import list_cycles

    _constrain(request["properties"]["cycle"], [c["name"] for c in list_cycles()])


def _constrain(schema: dict, regions: list[str]) -> None:
    for s in schema.get("anyOf", [schema]):
        if s.get("type") == "string":
            s["enum"] = regions


def _region_enums(spec: dict, regions: list[str]) -> None:
    """Every ``region`` parameter or property of the schema, and the ``name`` of
    ``/v1/regions/{name}...``, as an enum of the regions served (the pattern alone let
    generated clients send names the server refuses, issue #27)."""
    for path, item in spec.get("paths", {}).items():
        for op in item.values():
            for param in op.get("parameters", []) if isinstance(op, dict) else []:
                if (param.get("name") == "region" and path != "/v1/plans") or (  # (a filter)
                    param.get("name") == "name" and path.startswith("/v1/regions/{name}")
                ):
                    _constrain(param.get("schema", {}), regions)
    for comp in spec.get("components", {}).get("schemas", {}).values():
        region = comp.get("properties", {}).get("region")
        if isinstance(region, dict):
            _constrain(region, regions)


class _JobEvents:
    """``phev_job_events_total{event}``: the runner's job lifecycle counts, read at scrape time."""

    def __init__(self, runner: JobRunner) -> None:
        self.runner = runner

    def collect(self) -> Iterator[Any]:
        from prometheus_client.core import CounterMetricFamily

        fam = CounterMetricFamily(
            "phev_job_events",
            "Job events on this server: claimed from the queue, "
            "requeued or interrupted after an owner's lease expired, crashed workers, "
            "plans purged by retention.",
            labels=["event"],
        )
        for event, n in sorted(self.runner.counts.items()):
            fam.add_metric([event], n)
        yield fam


def create_app(settings: Settings | None = None) -> FastAPI:
    """The application, configured by ``settings`` (default: from the environment)."""
    settings = settings or get_settings()
    metrics = Metrics()
    from app.services.user_vehicles import configure_process

    # stored vehicles (the store) and user regions (the regions folder), here and in each worker
    configure_process(settings.store_target, settings.regions_folder)
    store = Store(settings.store_target, pool_size=settings.database_pool_size)
    services = Services(
        settings=settings,
        store=store,
        runner=JobRunner(settings, store),
        metrics=metrics,
        admission=Admission(),
    )
    services.runner.admission = services.admission  # claimed jobs hold admission slots too
    services.runner.claimers.append(claim_evaluations)  # queued POST /v1/evaluations jobs
    metrics.gauge(
        "phev_jobs_pending",
        "Plans and simulations queued or running.",
        lambda: services.runner.pending,
    )
    metrics.gauge(
        "phev_ready", "1 when the service is ready.", lambda: 1.0 if services.ready else 0.0
    )
    metrics.registry.register(_JobEvents(services.runner))

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        await run_in_threadpool(_startup, services)
        try:
            yield
        finally:
            services.ready = False
            services.runner.shutdown()

    app = FastAPIOffline(
        title="phev-planner",
        version="0.1.0",
        description=DESCRIPTION,
        lifespan=lifespan,
        openapi_tags=[
            {
                "name": "plans",
                "description": "Trip plans: route -> grade -> velocity -> strategies -> CO2",
            },
            {"name": "jobs", "description": "Plans computed in the background"},
            {
                "name": "simulations",
                "description": "Strategies on a drive cycle or an uploaded profile",
            },
            {"name": "routes", "description": "Routing on the bundled road graphs"},
            {"name": "elevation", "description": "DEM elevation and grade"},
            {
                "name": "vehicles",
                "description": "Bundled and stored vehicles: documents of one schema",
            },
            {"name": "catalogue", "description": "Bundled cycles, regions and strategies"},
            {"name": "reports", "description": "HTML report pages and SVG charts"},
            {"name": "health", "description": "Liveness, readiness and metrics"},
        ],
        swagger_ui_parameters={
            "tryItOutEnabled": False,
            "displayRequestDuration": True,
            "validatorUrl": None,
        },  # no badge from validator.swagger.io
        redoc_url=None,  # app.routes.pages serves /redoc with no remote logo
    )
    app.state.services = services
    problems.install(app)
    _extra_schemas(app)

    from fastapi.staticfiles import StaticFiles

    from app.middleware import LimitsAndMetrics
    from app.routes import (
        batches,
        catalogue,
        elevation,
        evaluations,
        health,
        pages,
        places,
        plans,
        reports,
        routes,
        simulations,
        vehicles,
    )
    from app.security import KeyRing

    keyring = KeyRing(settings.api_keys, settings.rate_limit_per_min, settings.rate_limit_burst)
    if not keyring.enabled and settings.host not in ("127.0.0.1", "::1", "localhost"):
        log.warning(
            "serving on %s without API keys: anyone who can reach it can plan and read plans "
            "(set PHEV_API_KEYS, see docs/API.md)",
            settings.host,
        )
    app.add_middleware(
        LimitsAndMetrics,
        metrics=metrics,
        max_body_bytes=settings.max_body_bytes,
        body_timeout_s=settings.body_timeout_s,
        keyring=keyring,
        page_csp=settings.content_security_policy,
        max_header_bytes=settings.max_header_bytes,
        max_in_progress=settings.limit_concurrency,
    )
    if settings.cors_origins:  # outermost: answers preflights before the key check
        from starlette.middleware.cors import CORSMiddleware

        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "DELETE"],
            allow_headers=["Authorization", "X-API-Key", "Content-Type", "Prefer"],
            expose_headers=["Location", "Retry-After"],
            max_age=600,
        )
    for module in (
        plans,
        batches,
        evaluations,
        simulations,
        routes,
        elevation,
        vehicles,
        catalogue,
        reports,
        health,
        pages,
        places,
    ):
        app.include_router(module.router)
    app.mount("/static", StaticFiles(directory=pages.STATIC), name="static")
    return app
