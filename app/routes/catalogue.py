"""``/v1/cycles``, ``/v1/vehicles``, ``/v1/regions``, ``/v1/strategies``: what is bundled."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

from app.deps import ServicesDep
from app.problems import ApiProblem
from app.routes import ERRORS
from app.schemas import CycleDetail, CycleInfo, RegionInfo, StrategyInfo, VehicleInfo

router = APIRouter(prefix="/v1", tags=["catalogue"], responses={k: ERRORS[k] for k in (404, 500)})


def _not_found(kind: str, name: str, known) -> ApiProblem:
    return ApiProblem(404, f"unknown-{kind}", f"Unknown {kind}",
                      f"unknown {kind} {name!r}; known: {', '.join(sorted(known))}")


@router.get("/cycles", response_model=list[CycleInfo], summary="Bundled drive cycles and traces")
async def list_cycles(svc: ServicesDep):
    return list(svc.catalogue["cycles"].values())


def _cycle_detail(name: str, info: dict) -> dict:
    from simcore.cycles import load_cycle

    c = load_cycle(name)
    return {**info, "time_s": c.time_s.tolist(), "speed_mps": c.speed_mps.tolist(), "grade": c.grade.tolist()}


@router.get("/cycles/{name}", response_model=CycleDetail, summary="One drive cycle with its samples")
async def get_cycle(name: str, svc: ServicesDep):
    cycles = svc.catalogue["cycles"]
    if name not in cycles:
        raise _not_found("cycle", name, cycles)
    return await run_in_threadpool(_cycle_detail, name, cycles[name])


@router.get("/vehicles", response_model=list[VehicleInfo], summary="Bundled vehicles")
async def list_vehicles(svc: ServicesDep):
    return list(svc.catalogue["vehicles"].values())


@router.get("/vehicles/{vehicle_id}", response_model=VehicleInfo, summary="One vehicle")
async def get_vehicle(vehicle_id: str, svc: ServicesDep):
    vehicles = svc.catalogue["vehicles"]
    if vehicle_id not in vehicles:
        raise _not_found("vehicle", vehicle_id, vehicles)
    return vehicles[vehicle_id]


@router.get("/regions", response_model=list[RegionInfo], summary="Bundled regions (bounds, attribution, has_dem)")
async def list_regions(svc: ServicesDep):
    return list(svc.catalogue["regions"].values())


@router.get("/regions/{name}", response_model=RegionInfo, summary="One region")
async def get_region(name: str, svc: ServicesDep):
    regions = svc.catalogue["regions"]
    if name not in regions:
        raise _not_found("region", name, regions)
    return regions[name]


@router.get("/strategies", response_model=list[StrategyInfo], summary="Registered power-split strategies")
async def list_strategies(svc: ServicesDep):
    """Each strategy with its options (type, default, bounds, description), from the
    strategies' own options models: the same options the plan and simulation requests take."""
    return list(svc.catalogue["strategies"].values())
