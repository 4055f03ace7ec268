"""schemathesis hooks of tests/app/test_api_schema.py (loaded with ``SCHEMATHESIS_HOOKS``).

``semantic_refusals_only``: a request generated from the schema (positive mode) that the
server refuses with 400 or 422 must be refused for a reason the schema cannot state (see
tests/app/schemathesis.toml), named by its problem type; a ``validation-error`` counts only
for the query values that depend on stored data (a listing's cursor, a plan's strategies).
Any other refusal means the schema lets through what the server refuses (issue #27 item 7).
"""

from __future__ import annotations

import re

import schemathesis

TYPE_PREFIX = "urn:phev-planner:problem:"

#: Problem types of refusals no schema can express: geography, stored data, cross-field
#: physics and the server's own limits.
SEMANTIC_TYPES = {
    "outside-region",  # a point outside the region's extract
    "too-far-from-road",  # a point too far from any road
    "disconnected-road",  # snapped onto a road not connected to the rest
    "same-origin-destination",
    "no-route",
    "no-elevation",  # a region without a DEM
    "unknown-vehicle",  # a vehicle id that is not stored (ids are free-form by design)
    "invalid-vehicle",  # a vehicle whose values do not fit together (e.g. its SOC window)
    "invalid-progress",  # a progress report the plan cannot have come from
    "invalid-profile",  # a speed profile that cannot be driven (time not increasing, ...)
    "invalid-profile-csv",  # the CSV text of a profile: a document inside a string field
    "profile-cannot-be-followed",
    "profile-too-long",  # the server's configured limits
    "too-many-points",
    "dp-grid-too-large",
}

#: Model validators' checks that JSON Schema cannot state, by path: a ``validation-error``
#: there carrying a validator's ``value_error`` whose message contains one of the fragments
#: ("" = any). A vehicle's inline maps must have one value per point of their axes; SOC bounds
#: must be ordered and lie in the vehicle's window (the vehicle is any stored id); a profile's
#: time, speed and grade arrays must be equally long.
VALUE_ERRORS = {
    "/v1/vehicles": ("",),
    "/v1/plans": ("SOC bounds",),
    "/v1/evaluations": ("SOC bounds",),  # the trip fields of a plan
    # soc_min < soc_init <= soc_max, the vehicle's window; a profile's arrays of one length
    # and the `strategies` query of a CSV body, a comma-separated list: no pattern says "unique"
    "/v1/simulations": ("SOC bounds", "must have the same length", "each strategy at most once"),
}

#: (path, query field) whose valid values depend on stored data.
SEMANTIC_FIELDS = {
    ("/v1/plans", "cursor"),  # a cursor from this listing
    ("/v1/batches/{batch_id}/results", "cursor"),  # a cursor from this batch's results
    ("/v1/plans/{plan_id}/trace.csv", "strategy"),  # one of the plan's strategies
}


#: Open gaps: refusals the schema could state but does not yet, each with its reason (none
#: now: the DP's ``terminal`` option, the last one, has its pattern in
#: simcore/strategies/dp.py, ``TERMINAL_PATTERN``, which its validator reads too).
KNOWN_GAPS: set[tuple[str, str]] = set()

#: A JSON number like ``3495.0`` is an integer to JSON Schema, but the server's strict types
#: (issue #10) take an integer only as written without a fraction: a difference of the two
#: standards, not of this schema (OpenAPI cannot say "no .0").
INTEGRAL_FLOAT = re.compile(r"Input should be a valid integer \(got -?[0-9]+\.0\)$")


@schemathesis.check
def semantic_refusals_only(ctx, response, case):
    meta = getattr(case, "meta", None)
    if meta is None or not meta.generation.mode.is_positive:
        return None
    if response.status_code not in (400, 422):
        return None
    if any(
        isinstance(v, str) and v.startswith("{") and v.endswith("}")
        for v in (getattr(case, "path_parameters", None) or {}).values()
    ):
        # the stateful phase's inferred link from tiles.json's URL template
        # (.../tiles/{z}/{x}/{y}.pbf) fills the integer path parameters with the template's
        # own "{z}": not a schema-valid request, whatever the generation mode says
        return None
    try:
        body = response.json()
    except ValueError:
        raise AssertionError(
            f"a schema-valid request was refused with {response.status_code} and no problem document"
        ) from None
    slug = str(body.get("type", "")).removeprefix(TYPE_PREFIX)
    if slug in SEMANTIC_TYPES:
        return None
    if any(slug == kind and text in str(body.get("detail")) for kind, text in KNOWN_GAPS):
        return None
    if slug == "invalid-option" and ": options: Value error" in str(body.get("detail")):
        return None  # a strategy's options checked against each other (on <= off fractions ...)
    fields = {(case.operation.path, e.get("field")) for e in body.get("errors") or []}
    if slug == "validation-error" and fields and fields <= SEMANTIC_FIELDS:
        return None
    messages = [str(e.get("message", "")) for e in body.get("errors") or []]
    if slug == "validation-error" and messages and all(INTEGRAL_FLOAT.search(m) for m in messages):
        return None
    fragments = VALUE_ERRORS.get(case.operation.path, ())
    validators = [e for e in body.get("errors") or [] if e.get("type") == "value_error"]
    if slug == "validation-error" and any(
        f in e.get("message", "") for e in validators for f in fragments
    ):
        return None
    raise AssertionError(
        f"a schema-valid request was refused as {slug!r} ({response.status_code}): "
        f"{body.get('detail')}; say in the schema what the server accepts"
    )
