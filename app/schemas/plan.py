"""What the API serves about a plan: each strategy's summary with its energy audit, the plan,
the plan listing, and the route as GeoJSON."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    create_model,
)

from app.schemas.common import Links


def _audit_terms_model(unit: str) -> type[BaseModel]:

    from simcore.audit import TERM_DESCRIPTIONS, TERMS

    fields: dict[str, Any] = {
        t: (float, Field(description=f"{TERM_DESCRIPTIONS[t]} [{unit}]")) for t in TERMS
    }
    name = "EnergyAuditKwh" if unit == "kWh" else "EnergyAuditWhPerMi"
    return create_model(name, **fields)


EnergyAuditKwh = _audit_terms_model("kWh")
EnergyAuditWhPerMi = _audit_terms_model("Wh/mi")


class EnergyAuditOut(BaseModel):
    """Where the energy went (simcore.audit): every term in kWh and per mile, and the closure
    `fuel + battery = sinks - shortfall + residual` with its relative residual."""

    kwh: EnergyAuditKwh  # type: ignore[valid-type]
    wh_per_mi: EnergyAuditWhPerMi  # type: ignore[valid-type]
    distance_m: float
    residual_relative: float = Field(
        description="residual over the energy supplied (|fuel| + |battery|) [-]"
    )
    closure: str = Field(description="the equation the terms satisfy")


class StrategySummary(BaseModel):
    model_config = ConfigDict(extra="allow")
    strategy: str
    distance_m: float | None = None
    duration_s: float | None = None
    fuel_g: float | None = None
    fuel_gal: float | None = None
    grid_energy_kwh: float | None = None
    co2_g: float | None = None
    co2_g_per_mi: float | None = None
    co2_g_per_km: float | None = None
    soc_initial: float | None = None
    soc_final: float | None = None
    soc_ref_mse: float | None = None
    shortfall_steps: int | None = None
    energy_audit: EnergyAuditOut | None = Field(
        None, description="where the energy went: wheel, braking, losses, closure (kWh, Wh/mi)"
    )


class PlanListItem(BaseModel):
    """A stored plan in a listing: what was asked, and links to the rest."""

    id: str
    created_at: str = Field(description="ISO 8601, UTC", json_schema_extra={"format": "date-time"})
    region: str | None
    origin: dict[str, float] | None
    destination: dict[str, float] | None
    via: list[dict[str, float]]
    strategies: list[str]
    round_trips: int | None
    distance_m: float | None
    duration_s: float | None
    links: Links


class PlanList(BaseModel):
    """One page of plans, newest first; follow `links.next` for the next page."""

    items: list[PlanListItem]
    next_cursor: str | None = Field(
        description="pass as `cursor` for the next page; null on the last page"
    )
    links: dict[str, str]


class RouteProperties(BaseModel):
    model_config = ConfigDict(extra="allow")
    region: str
    cost: str
    length_m: float
    time_s: float
    itinerary: list[dict[str, Any]]
    attribution: str


class RouteFeature(BaseModel):
    """RFC 7946 GeoJSON Feature (a LineString) with length, time, itinerary, attribution."""

    model_config = ConfigDict(extra="allow")
    type: Literal["Feature"]
    geometry: dict[str, Any]
    properties: RouteProperties
