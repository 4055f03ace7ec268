"""The body of ``POST /v1/vehicles``: a vehicle document or a base and changes, as JSON or
TOML, parsed and checked into the document to store (:mod:`app.routes.vehicles` stores it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict, Field, JsonValue, ValidationError

from app.problems import ApiProblem, malformed_json
from app.services.catalogue import ID_PATTERN
from simcore.vehicle_schema import VehicleSpec

if TYPE_CHECKING:
    from collections.abc import Iterable


class VehicleDocument(VehicleSpec):
    """A vehicle document (the schema of ``template.toml``; docs/VEHICLE.md). On POST ``id`` is
    optional and ignored: the server assigns one."""

    id: str | None = Field(
        None, max_length=100, description="ignored on POST (the server assigns the id)"
    )  # type: ignore[assignment]


class VehicleVariant(BaseModel):
    """A stored or bundled vehicle and changes to it: ``vehicles new --from BASE --set KEY=VALUE``
    over HTTP (:mod:`app.services.vehicle_edits`)."""

    model_config = ConfigDict(extra="forbid")
    base: str = Field(
        max_length=64,
        pattern=ID_PATTERN,
        description="id of a bundled or stored vehicle (GET /v1/vehicles)",
        examples=["challenge_x_phev"],
    )
    set: dict[str, JsonValue] = Field(
        default_factory=dict,
        max_length=100,
        description="changes: `section.key` (or a key unique across sections) -> value; "
        "`battery.capacity_kwh` resizes the pack with whole strings",
        examples=[{"body.mass_kg": 2390, "battery.capacity_kwh": 15}],
    )
    id: str | None = Field(None, max_length=100, description="ignored (the server assigns the id)")
    name: str | None = Field(
        None,
        min_length=1,
        max_length=200,
        description="the new vehicle's name (default: the base's, with the changes)",
    )


#: The document of a vehicle id (bundled or stored), or None.
Lookup = Callable[[str], "dict[str, Any] | None"]
TOML_MEDIA_TYPES = ("application/toml",)


def _invalid(problems: Iterable[Any], prefix: str = "") -> ApiProblem:
    """422 invalid-vehicle listing every problem with its key."""
    errors = [
        {
            "field": prefix + p.key if p.key else (prefix.rstrip(".") or "body"),
            "in": "body",
            "message": p.message,
            "type": "invalid-vehicle",
        }
        for p in problems
    ]
    return ApiProblem(
        422,
        "invalid-vehicle",
        "Invalid vehicle",
        "; ".join(f"{e['field']}: {e['message']}" for e in errors),
        errors=errors,
    )


def _read_body(raw: bytes, ctype: str) -> Any:
    """The posted JSON or TOML as plain data (400 when it does not parse)."""
    import json
    import tomllib

    if ctype in TOML_MEDIA_TYPES:
        try:
            return tomllib.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError) as exc:
            raise ApiProblem(
                400, "malformed-toml", "Malformed TOML", f"the body is not valid TOML: {exc}"
            ) from None
    try:
        return json.loads(raw or b"null")
    except RecursionError as exc:  # nested too deeply: the documented problem, not a 500
        raise malformed_json(exc) from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise ApiProblem(
            400, "malformed-json", "Malformed JSON", f"the request body is not valid JSON: {exc}"
        ) from None


def _validated(model: type[BaseModel], data: Any) -> Any:
    from fastapi.exceptions import RequestValidationError

    from app.problems import validation_problem

    try:
        return model.model_validate(data)
    except ValidationError as exc:
        errors = [dict(e) | {"loc": ("body", *e["loc"])} for e in exc.errors()]
        raise validation_problem(RequestValidationError(errors)) from None


def _variant_document(variant: VehicleVariant, lookup: Lookup) -> VehicleDocument:
    """The document of ``base`` with the changes applied (:mod:`app.services.vehicle_edits`)."""
    from app.services import vehicle_edits as edits
    from simcore.vehicle import VehicleFileError, vehicle_from_document

    base = lookup(variant.base)
    if base is None:
        raise ApiProblem(
            422,
            "unknown-vehicle",
            "Unknown vehicle",
            f"unknown base vehicle {variant.base!r}; GET /v1/vehicles lists the bundled and "
            "stored ones",
        )
    import json

    doc = json.loads(json.dumps(base))  # a copy to change
    changes = [(k, v, json.dumps(v)) for k, v in variant.set.items()]
    try:
        listed = edits.apply_changes(doc, changes, None, why="POST /v1/vehicles", label="set")
    except VehicleFileError as exc:
        raise _invalid(exc.problems, "set.") from None
    if variant.name:
        doc["name"] = variant.name
    elif listed:
        try:
            before = vehicle_from_document(base, None, f"vehicle {variant.base!r}")
            after = vehicle_from_document(doc, None, "the changed vehicle")
        except VehicleFileError as exc:
            raise _invalid(exc.problems) from None
        doc["name"] = edits.generated_name(str(base.get("name", "vehicle")), before, after, listed)
    return _validated(VehicleDocument, doc)


def parse_vehicle_body(raw: bytes, ctype: str, lookup: Lookup) -> tuple[VehicleDocument, list[str]]:
    """A posted vehicle (a document, or a base and changes; JSON or TOML) as the document to
    store, and the notes for the answer (a posted id is never used: the server assigns ids).

    ``lookup(id)`` is the document of a bundled or stored vehicle the caller may use as a
    base (None: unknown)."""

    data = _read_body(raw, ctype)
    if isinstance(data, dict) and "base" in data:
        posted_id = data.get("id")
        body = _variant_document(_validated(VehicleVariant, data), lookup)
    else:
        body = _validated(VehicleDocument, data)
        posted_id = body.id
    notes = []
    if posted_id:
        notes.append(
            f"the posted id {posted_id!r} is not used: stored vehicles get an id the server "
            "assigns (the id of this answer); use that id as `vehicle`"
        )
    return body, notes


def map_reference_enums(components: dict[str, Any]) -> None:
    """In the OpenAPI components of the vehicle document, a map given by reference (the string
    branch of every ``*_csv`` field) as an enum of the bundled maps: over HTTP a reference is
    a bundled map's name (with or without ``.csv``) or its path in the bundled vehicles folder,
    never a file of the client's (issue #27 item 7: the schema says what the server accepts)."""
    from simcore.vehicle_maps import bundled_maps

    names = sorted(
        {ref for name, path in bundled_maps().items() for ref in (name, f"{name}.csv", path)}
    )
    for comp in components.values():
        for key, prop in (comp.get("properties") or {}).items():
            if not key.endswith("_csv"):
                continue
            for branch in prop.get("anyOf", [prop]):
                if branch.get("type") == "string":
                    branch["enum"] = names
