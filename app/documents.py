"""Versions of the plan document the store keeps, and the one upgrade of older ones.

The plan document (typed: :class:`app.schemas.PlanDocument`) carries ``schema_version``. The
store stamps it when a plan is written (:mod:`app.store.plans`) and upgrades a plan stored by
an earlier version when it is read (:func:`upgrade_plan`, called by ``Store.get_plan`` only):
every reader -- the API, the report and its charts, the re-plan, the trace CSV -- sees the
current shape and reads typed fields, with no fallback for older shapes of its own.

Versions:

* **0** -- no ``schema_version``: every plan stored up to main c99bedf (2026-12-22), including
  plans from before the CO2 basis (2026-12-15: no ``co2`` or ``charge_depletion`` section) and
  before the 315 North comparison, the eco velocity or the route comparison (no ``preset``,
  ``eco`` or ``route_comparison``). ``tests/app/data/plan_c99bedf.*`` is such a plan, written
  by that main.
* **1** -- ``schema_version: 1``: the same fields, every section present (null when the plan
  has none), plus ``schema_version``. Upgrading 0 -> 1 adds the sections an older plan lacks
  as null, reads a ``charge_depletion`` stored as plain text as that block's ``note`` and a
  lone top-level ``co2_basis`` as the ``co2`` section's basis (two shapes the report used to
  accept at every read); nothing else changes: the served JSON of a version-0 plan written by
  c99bedf gains only ``schema_version`` (tests/app/test_plan_document.py).

This module has no dependency (the store and the schemas both import it); a new version adds
its step to :data:`_STEPS` and raises :data:`PLAN_SCHEMA_VERSION`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["PLAN_SCHEMA_VERSION", "stamp_plan", "upgrade_plan"]

#: The version of the plan document this code writes.
PLAN_SCHEMA_VERSION = 1

#: The top-level sections of a plan that may be null (a plan without an eco velocity ...);
#: a version-0 plan written before a section existed lacks its key.
OPTIONAL_SECTIONS = ("co2", "preset", "charge_depletion", "eco", "route_comparison")


def _is_plan(doc: dict[str, Any]) -> bool:
    """A plan document the planner wrote (not a fragment: a test's ``{"trip": {}}``)."""
    return "route" in doc and "strategies" in doc


def _v0_to_v1(doc: dict[str, Any]) -> dict[str, Any]:
    if not _is_plan(doc):
        return doc
    for key in OPTIONAL_SECTIONS:
        doc.setdefault(key, None)
    # shapes the report used to accept besides the planner's own (kept readable, in one place)
    if isinstance(doc["charge_depletion"], str):  # a plain sentence: its note
        doc["charge_depletion"] = {"note": doc["charge_depletion"]}
    if doc["co2"] is None and isinstance(doc.get("co2_basis"), str):  # the basis alone
        doc["co2"] = {
            "basis": doc["co2_basis"],
            "charger_efficiency": None,
            "grid_co2_g_per_kwh": None,
            "caption": None,
        }
    return doc


#: version n -> the step that makes a version-n document a version-(n + 1) one
_STEPS: dict[int, Callable[[dict[str, Any]], dict[str, Any]]] = {0: _v0_to_v1}


def stamp_plan(doc: dict[str, Any]) -> dict[str, Any]:
    """The plan as the store writes it: with ``schema_version`` (the current one unless the
    document states its own, e.g. one read back and stored again)."""
    if "schema_version" in doc:
        return doc
    return {"schema_version": PLAN_SCHEMA_VERSION, **doc}


def upgrade_plan(doc: dict[str, Any]) -> dict[str, Any]:
    """A stored plan in the current shape (``doc`` is changed in place and returned).

    Raises ValueError for a version newer than this code (a store written by a newer
    server): it is not guessed at."""
    version = doc.get("schema_version", 0)
    if not isinstance(version, int) or version > PLAN_SCHEMA_VERSION or version < 0:
        raise ValueError(
            f"plan document version {version!r}: this server reads versions 0 to "
            f"{PLAN_SCHEMA_VERSION} (upgrade the server)"
        )
    while version < PLAN_SCHEMA_VERSION:
        doc = _STEPS[version](doc)
        version += 1
    doc["schema_version"] = version
    return doc
