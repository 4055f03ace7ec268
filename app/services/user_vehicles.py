"""Stored vehicles: documents posted to ``POST /v1/vehicles``, kept in the plan store.

A stored vehicle is a document of the vehicle schema (:mod:`simcore.vehicle_schema`) whose
maps are bundled map names or inline arrays -- never paths (:mod:`simcore.vehicle_maps`
resolves only inside the bundled folder when there is no TOML file). Ids are assigned by the
server (``v-`` + 12 hex digits), so a document fetched with ``GET /v1/vehicles/{id}`` and
posted back is a new vehicle, never an overwrite.

Every process that computes (the API process and each worker) points this module at the
store once (:func:`configure`); :func:`stored_vehicle` then builds the :class:`Vehicle` from
the document, cached per id.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pathlib import Path

    from app.store import Store
    from simcore.vehicle import Vehicle

_STORE_PATH: list[str | None] = [None]
_CACHE: dict[tuple[str, str, float], Any] = {}
ID_PREFIX = "v-"


def new_vehicle_id() -> str:
    import uuid  # (not at import: a cold command-line query need not pay for it)

    return ID_PREFIX + uuid.uuid4().hex[:12]


def configure(store_path: str | None) -> None:
    """Where stored vehicles live (the plan store: an SQLite file or a PostgreSQL URL); None:
    no stored vehicles."""
    _STORE_PATH[0] = str(store_path) if store_path is not None else None


def configure_process(store_path: str | Path | None, regions_dir: str | Path | None) -> None:
    """Point this process's catalogue at the user's sources: stored vehicles (the plan store)
    and registered regions (the regions folder). Called by the CLI, ``create_app`` and each
    worker process at start."""
    from gis.regions import set_user_regions_dir

    configure(str(store_path) if store_path is not None else None)
    set_user_regions_dir(regions_dir)


_STORES: dict[str, Any] = {}


def _store() -> Store | None:
    """The store (opened once per process and target: opening runs the migrations)."""
    from app.store import Store

    target = _STORE_PATH[0]
    if target is None:
        return None
    if target not in _STORES:
        _STORES[target] = Store(target, pool_size=1)
    return _STORES[target]


def stored_vehicle_ids() -> list[str]:
    store = _store()
    return store.vehicle_ids() if store is not None else []


def stored_vehicle(vehicle_id: str) -> Vehicle | None:
    """The :class:`simcore.vehicle.Vehicle` stored under ``vehicle_id``, or None."""
    from simcore.vehicle import vehicle_from_document

    if not vehicle_id.startswith(ID_PREFIX):
        return None
    store = _store()
    found = store.get_vehicle(vehicle_id) if store is not None else None
    if found is None:
        return None
    created, doc = found
    key = (str(_STORE_PATH[0]), vehicle_id, created)
    if key not in _CACHE:
        _CACHE[key] = vehicle_from_document(doc, None, f"stored vehicle {vehicle_id!r}")
    return _CACHE[key]


def check_owner(store: Store, vehicle_id: str, api_key_id: str | None) -> None:
    """With API keys, a request may name only the stored vehicles of its own key: another key's
    vehicle is unknown to it (the same 404 ``unknown-vehicle`` as a vehicle that does not
    exist, so it learns nothing of other keys). Bundled vehicles are everyone's."""
    from simcore.vehicle import UnknownVehicleError, list_vehicles

    if api_key_id is None or vehicle_id in list_vehicles():
        return
    if store.get_vehicle(vehicle_id, api_key_id) is None:
        raise UnknownVehicleError(
            f"unknown vehicle {vehicle_id!r}; bundled: {', '.join(list_vehicles())}; "
            "stored vehicles: GET /v1/vehicles"
        )


def lookup_vehicle(vehicle_id: str) -> Vehicle:
    """A bundled vehicle by id, else a stored one; raises ``UnknownVehicleError`` (listing ids)."""
    from simcore.vehicle import UnknownVehicleError, list_vehicles, load_vehicle

    if vehicle_id in list_vehicles():
        return load_vehicle(vehicle_id)
    found = stored_vehicle(vehicle_id) if isinstance(vehicle_id, str) else None
    if found is not None:
        return found
    raise UnknownVehicleError(
        f"unknown vehicle {vehicle_id!r}; bundled: {', '.join(list_vehicles())}; "
        "stored vehicles: GET /v1/vehicles"
    )
