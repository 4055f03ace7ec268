"""The catalogue: what a request may name, looked up by id -- never by path.

One lookup function per kind; the API calls these before any work is queued, so a request
field can only ever select an entry of the catalogue. Ids follow :data:`ID_PATTERN` (the same
pattern is in the OpenAPI schema), so ``/etc/shadow``, ``../x`` or ``C:\\x`` fail validation
before any lookup, and no lookup ever touches a path built from a request.

Sources, in order: the bundled entries (package data), then the user's (stored vehicle
documents, registered region folders). A user source is a function ``id -> entry or None``
appended to :data:`VEHICLE_SOURCES` / :data:`REGION_SOURCES` with its id listing in
:data:`VEHICLE_LISTINGS` / :data:`REGION_LISTINGS`; nothing else changes.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gis.regions import Region
    from simcore.vehicle import Vehicle

#: Vehicle and region ids: lowercase letters, digits, ``_`` and ``-``; 1-64 characters,
#: starting with a letter or digit.
ID_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,63}$"
#: Cycle names: a bundled cycle (``udds``, case-insensitive, hyphens ignored) or ``trace:<stem>``.
CYCLE_PATTERN = r"^(?:trace:)?[A-Za-z0-9][A-Za-z0-9_-]{0,63}$"

_ID = re.compile(ID_PATTERN)
_CYCLE = re.compile(CYCLE_PATTERN)

VEHICLE_SOURCES: list[Callable[[str], Any]] = []
VEHICLE_LISTINGS: list[Callable[[], list[str]]] = []
REGION_SOURCES: list[Callable[[str], Any]] = []
REGION_LISTINGS: list[Callable[[], list[str]]] = []


def vehicle_ids() -> list[str]:
    """Every vehicle id a request may name (bundled first)."""
    from app.services.user_vehicles import stored_vehicle_ids
    from simcore.vehicle import list_vehicles

    ids = list(list_vehicles()) + [i for i in stored_vehicle_ids() if i not in list_vehicles()]
    for listing in VEHICLE_LISTINGS:
        ids += [i for i in listing() if i not in ids]
    return ids


def region_ids() -> list[str]:
    """Every region name a request may name (bundled first)."""
    from gis.regions import list_regions

    ids = list(list_regions())
    for listing in REGION_LISTINGS:
        ids += [i for i in listing() if i not in ids]
    return ids


def get_vehicle(vehicle_id: str) -> Vehicle:
    """The vehicle ``vehicle_id`` (a :class:`simcore.vehicle.Vehicle`).

    Raises
    ------
    simcore.errors.UnknownVehicleError
        Not an id (a path, say) or not in the catalogue; the message lists the valid ids.
    """
    from simcore.errors import UnknownVehicleError
    from simcore.vehicle import list_vehicles, load_vehicle

    if not isinstance(vehicle_id, str) or not _ID.fullmatch(vehicle_id):
        raise UnknownVehicleError(
            f"{vehicle_id!r} is not a vehicle id (lowercase letters, digits, '_' and '-', "
            "at most 64 characters)"
        )
    if vehicle_id in list_vehicles():
        return load_vehicle(vehicle_id)
    from app.services.user_vehicles import stored_vehicle

    found = stored_vehicle(vehicle_id)  # a document posted to POST /v1/vehicles
    if found is not None:
        return found
    for source in VEHICLE_SOURCES:
        found = source(vehicle_id)
        if found is not None:
            return found
    # the bundled ids only: stored vehicles belong to API keys, and a message must not name
    # another key's (GET /v1/vehicles lists the caller's own)
    raise UnknownVehicleError(
        f"unknown vehicle {vehicle_id!r}; bundled: {', '.join(list_vehicles())}; "
        "stored vehicles: GET /v1/vehicles"
    )


def get_region(region_id: str) -> Region:
    """The region ``region_id`` (a :class:`gis.regions.Region`, loaded once per process).

    Raises
    ------
    gis.errors.UnknownRegionError
        Not an id or not in the catalogue; the message lists the valid names.
    """
    from gis.errors import UnknownRegionError
    from gis.regions import list_regions, load_region

    if not isinstance(region_id, str) or not _ID.fullmatch(region_id):
        raise UnknownRegionError(
            f"{region_id!r} is not a region name (lowercase letters, digits, '_' and '-', "
            "at most 64 characters)",
            remedy="list_regions",
        )
    if region_id in list_regions():
        return load_region(region_id)
    for source in REGION_SOURCES:
        found = source(region_id)
        if found is not None:
            return found
    raise UnknownRegionError(
        f"unknown region {region_id!r}; valid names: {', '.join(region_ids())}",
        remedy="list_regions",
    )


def check_cycle(name: str) -> None:
    """Raise :class:`simcore.errors.UnknownCycleError` unless ``name`` is a bundled cycle or trace."""
    from simcore.cycles import list_cycles
    from simcore.errors import UnknownCycleError

    if not isinstance(name, str) or not _CYCLE.fullmatch(name):
        raise UnknownCycleError(str(name), [c["name"] for c in list_cycles()])
