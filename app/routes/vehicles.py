"""``/v1/vehicles``: bundled and stored vehicles as documents of one schema.

``POST /v1/vehicles`` takes a vehicle document (the TOML schema as JSON, or the TOML itself
as ``application/toml``; maps by bundled name or inline arrays with units), or a base id and
changes (``{"base": "challenge_x_phev", "set": {"body.mass_kg": 2390}}``, the changes of
``vehicles new --set``), and stores it under a new id (201, ``Location``);
``GET /v1/vehicles/{id}`` returns any vehicle in that same schema, so a client can fetch one,
change a value and post it back; ``DELETE`` removes a stored one.

With API keys a stored vehicle belongs to the key that stored it (as plans and jobs do):
another key cannot list, read, use or delete it (404 ``unknown-vehicle``, the answer for a
vehicle that does not exist), and ``PHEV_MAX_STORED_VEHICLES`` caps each key's vehicles, so
one key cannot fill the store for the others.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from fastapi import APIRouter, Request, Response
from pydantic import Field
from starlette.concurrency import run_in_threadpool

from app.deps import ApiKeyDep, ServicesDep
from app.problems import ApiProblem
from app.routes import ERRORS
from app.routes.vehicle_body import (
    TOML_MEDIA_TYPES,
    VehicleDocument,
    parse_vehicle_body,
)
from app.schemas import VehicleInfo

if TYPE_CHECKING:
    from app.deps import Services

router = APIRouter(
    prefix="/v1", tags=["vehicles"], responses={k: ERRORS[k] for k in (400, 404, 413, 422, 500)}
)


#: Media types of a posted vehicle (no text/plain: a cross-origin "simple" POST is not parsed).
JSON_MEDIA_TYPES = ("application/json",)

# (application/toml is described in the operation's text, not as a second media type here:
# OpenAPI clients and fuzzers have no TOML serializer.)
OPENAPI_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {
                    "oneOf": [
                        {"$ref": "#/components/schemas/VehicleDocument"},
                        {"$ref": "#/components/schemas/VehicleVariant"},
                    ]
                },
                "examples": {
                    "a base and changes": {
                        "value": {
                            "base": "challenge_x_phev",
                            "set": {"body.mass_kg": 2390, "battery.capacity_kwh": 15},
                        }
                    },
                },
            },
        },
    }
}


class VehicleCreated(VehicleInfo):
    links: dict[str, str]
    notes: list[str] = Field(
        default_factory=list,
        description="what the server did with the request beyond storing it (a posted id "
        "replaced by the assigned one)",
    )


def _not_found(vehicle_id: str) -> ApiProblem:
    return ApiProblem(
        404,
        "unknown-vehicle",
        "Unknown vehicle",
        f"unknown vehicle {vehicle_id!r}; GET /v1/vehicles lists the bundled and stored ones",
    )


def _links(vehicle_id: str) -> dict[str, str]:
    return {"self": f"/v1/vehicles/{vehicle_id}", "summary": f"/v1/vehicles/{vehicle_id}/summary"}


def _create(svc: Services, body: VehicleDocument, api_key: str | None = None) -> dict[str, Any]:
    from app.services.user_vehicles import new_vehicle_id
    from simcore.vehicle import check_vehicle, vehicle_document, vehicle_from_document

    limit = svc.settings.max_stored_vehicles
    if svc.store.count_vehicles(api_key) >= limit:
        whose = "this API key has" if api_key is not None else "the store holds"
        raise ApiProblem(
            507,
            "vehicle-store-full",
            "Too many stored vehicles",
            f"{whose} {limit} stored vehicles, the most allowed (PHEV_MAX_STORED_VEHICLES"
            f"{' per key' if api_key is not None else ''}); delete some first "
            "(DELETE /v1/vehicles/{id})",
        )
    vehicle_id = new_vehicle_id()
    doc = body.model_dump(mode="json", exclude_none=True) | {"id": vehicle_id}
    problems = check_vehicle(doc, None)
    if problems:
        errors = [
            {
                "field": p.key or "body",
                "in": "body",
                "message": p.message,
                "type": "invalid-vehicle",
            }
            for p in problems
        ]
        raise ApiProblem(
            422,
            "invalid-vehicle",
            "Invalid vehicle",
            "; ".join(f"{e['field']}: {e['message']}" for e in errors),
            errors=errors,
        )
    vehicle = vehicle_from_document(doc, None, "posted vehicle")
    summary = vehicle.summary() | {"source": "stored"}
    svc.store.save_vehicle(vehicle_id, vehicle_document(vehicle), summary, api_key)
    return summary | {"links": _links(vehicle_id)}


@router.post(
    "/vehicles",
    status_code=201,
    response_model=VehicleCreated,
    summary="Store a vehicle",
    responses={
        507: ERRORS[500]
        | {"description": "The key (or, without keys, the store) holds PHEV_MAX_STORED_VEHICLES"},
        415: ERRORS[415],
    },
    openapi_extra=OPENAPI_BODY,
)
async def create_vehicle(
    request: Request, svc: ServicesDep, response: Response, api_key: ApiKeyDep
) -> dict[str, Any]:
    """Validate a vehicle and store it under a new id: a whole document (JSON, or the TOML
    file as ``application/toml``), or ``{"base": ID, "set": {KEY: VALUE}}`` (the changes of
    ``phev-planner vehicles new --set``, ``battery.capacity_kwh`` included; in TOML:
    ``base = ...`` and a ``[set]`` table). Maps are bundled map names
    (``GET /v1/vehicles/challenge_x_phev`` shows them) or inline arrays with units, never
    paths; every problem is listed in ``errors`` with its key. A posted ``id`` is not used
    (``notes`` says so): use the answer's id as ``vehicle`` in plans and simulations."""
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    is_json = ctype in JSON_MEDIA_TYPES or ctype.endswith("+json")
    if ctype not in TOML_MEDIA_TYPES and not is_json:
        raise ApiProblem(
            415,
            "unsupported-media-type",
            "Unsupported media type",
            "send the vehicle as application/json or application/toml, not "
            f"{ctype or 'without a Content-Type'!r}",
        )
    raw = await request.body()  # bounded in size and time by the middleware
    body, notes = await run_in_threadpool(
        parse_vehicle_body, raw, ctype, lambda vehicle_id: _document(svc, vehicle_id, api_key)
    )
    out = await run_in_threadpool(_create, svc, body, api_key)
    out["notes"] = notes
    response.headers["Location"] = out["links"]["self"]
    return out


def _summaries(svc: Services, api_key: str | None) -> list[dict[str, Any]]:
    bundled = [v | {"source": "bundled"} for v in svc.catalogue["vehicles"].values()]
    return bundled + svc.store.list_vehicles(api_key)


@router.get("/vehicles", response_model=list[VehicleInfo], summary="Bundled and stored vehicles")
async def list_vehicles(svc: ServicesDep, api_key: ApiKeyDep) -> list[dict[str, Any]]:
    """The bundled vehicles and the stored ones (with API keys: the caller's key's own)."""
    return await run_in_threadpool(_summaries, svc, api_key)


def _document(svc: Services, vehicle_id: str, api_key: str | None) -> dict[str, Any] | None:
    from simcore.vehicle import load_vehicle, vehicle_document

    if vehicle_id in svc.catalogue["vehicles"]:
        return vehicle_document(load_vehicle(vehicle_id))
    found = svc.store.get_vehicle(vehicle_id, api_key)
    return None if found is None else found[1]


@router.get("/vehicles/{vehicle_id}", summary="One vehicle as a document (the schema POST takes)")
async def get_vehicle(vehicle_id: str, svc: ServicesDep, api_key: ApiKeyDep) -> dict[str, Any]:
    """The vehicle document: change a value and ``POST /v1/vehicles`` it to make a variant."""
    doc = await run_in_threadpool(_document, svc, vehicle_id, api_key)
    if doc is None:
        raise _not_found(vehicle_id)
    return doc


@router.get(
    "/vehicles/{vehicle_id}/summary",
    response_model=VehicleInfo,
    summary="One vehicle's headline numbers",
)
async def get_vehicle_summary(
    vehicle_id: str, svc: ServicesDep, api_key: ApiKeyDep
) -> dict[str, Any]:
    if vehicle_id in svc.catalogue["vehicles"]:
        return svc.catalogue["vehicles"][vehicle_id] | {"source": "bundled"}
    from app.services.user_vehicles import stored_vehicle

    if await run_in_threadpool(svc.store.get_vehicle, vehicle_id, api_key) is None:
        raise _not_found(vehicle_id)
    vehicle = await run_in_threadpool(stored_vehicle, vehicle_id)
    if vehicle is None:
        raise _not_found(vehicle_id)
    return vehicle.summary() | {"source": "stored"}


@router.delete(
    "/vehicles/{vehicle_id}",
    status_code=204,
    summary="Delete a stored vehicle",
    responses={409: ERRORS[422] | {"description": "A bundled vehicle (cannot be deleted)"}},
)
async def delete_vehicle(vehicle_id: str, svc: ServicesDep, api_key: ApiKeyDep) -> Response:
    if vehicle_id in svc.catalogue["vehicles"]:
        raise ApiProblem(
            409,
            "bundled-vehicle",
            "Bundled vehicle",
            f"{vehicle_id!r} is bundled and cannot be deleted",
        )
    if not await run_in_threadpool(svc.store.delete_vehicle, vehicle_id, api_key):
        raise _not_found(vehicle_id)
    return Response(status_code=204)
