"""``/v1/cycles``, ``/v1/regions``, ``/v1/strategies``: the catalogue (``/v1/vehicles`` is its own router)."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

from app.deps import ServicesDep
from app.problems import ApiProblem
from app.routes import ERRORS
from app.schemas import CycleDetail, CycleInfo, RegionInfo, StrategyInfo

if TYPE_CHECKING:
    from collections.abc import Iterable

    from app.deps import Services

log = logging.getLogger("phev_planner.api")
router = APIRouter(prefix="/v1", tags=["catalogue"], responses={k: ERRORS[k] for k in (404, 500)})


def _not_found(kind: str, name: str, known: Iterable[str]) -> ApiProblem:
    return ApiProblem(
        404,
        f"unknown-{kind}",
        f"Unknown {kind}",
        f"unknown {kind} {name!r}; known: {', '.join(sorted(known))}",
    )


@router.get("/cycles", response_model=list[CycleInfo], summary="Bundled drive cycles and traces")
async def list_cycles(svc: ServicesDep) -> list[dict[str, Any]]:
    return list(svc.catalogue["cycles"].values())


def _cycle_detail(name: str, info: dict) -> dict:
    from simcore.cycles import load_cycle

    c = load_cycle(name)
    return {
        **info,
        "time_s": c.time_s.tolist(),
        "speed_mps": c.speed_mps.tolist(),
        "grade": c.grade.tolist(),
    }


@router.get(
    "/cycles/{name}", response_model=CycleDetail, summary="One drive cycle with its samples"
)
async def get_cycle(name: str, svc: ServicesDep) -> dict[str, Any]:
    cycles = svc.catalogue["cycles"]
    if name not in cycles:
        raise _not_found("cycle", name, cycles)
    return await run_in_threadpool(_cycle_detail, name, cycles[name])


def _region_summaries(svc: Services) -> dict[str, dict[str, Any]]:
    """Bundled regions (loaded at start-up) and the user's, read from the regions folder now:
    a region added with `phev-planner regions add` while the server runs is listed at once."""
    from gis.regions import list_user_regions, load_region

    out = {
        name: s | {"source": "bundled"}
        for name, s in svc.catalogue["regions"].items()
        if s.get("source", "bundled") == "bundled"
    }
    for name in list_user_regions():
        try:
            out[name] = load_region(name).summary()
        except (OSError, ValueError) as exc:  # a broken user folder must not hide the others
            log.warning("user region %r cannot be loaded: %s", name, exc)
    return out


@router.get(
    "/regions",
    response_model=list[RegionInfo],
    summary="Bundled and user regions (road bounds, DEM coverage, attribution)",
)
async def list_regions(svc: ServicesDep) -> list[dict[str, Any]]:
    """``bounds_deg`` is the road network's extent; ``dem`` gives the DEM's own bounds and the
    share of road nodes it covers (null without a DEM)."""
    return list((await run_in_threadpool(_region_summaries, svc)).values())


@router.get("/regions/{name}", response_model=RegionInfo, summary="One region")
async def get_region(name: str, svc: ServicesDep) -> dict[str, Any]:
    regions = await run_in_threadpool(_region_summaries, svc)
    if name not in regions:
        raise _not_found("region", name, regions)
    return regions[name]


@router.get(
    "/strategies", response_model=list[StrategyInfo], summary="Registered power-split strategies"
)
async def list_strategies(svc: ServicesDep) -> list[dict[str, Any]]:
    """Each strategy with its options (type, default, bounds, description), from the
    strategies' own options models: the same options the plan and simulation requests take."""
    return list(svc.catalogue["strategies"].values())
