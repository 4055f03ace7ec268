"""The plan document: one typed model for what the store keeps and the API serves.

A plan is written once by the planner (:meth:`app.services.planner.Plan.to_dict`), stored
(:mod:`app.store.plans`, with ``schema_version``), served by ``GET /v1/plans/{id}``
(:class:`app.schemas.PlanOut` = this document + ``id``, ``created_at``, ``links``) and read by
the report and its charts (:mod:`app.services.reports`, :mod:`app.services.charts`) through
these typed fields, with no fallbacks for older shapes: a plan stored by an earlier version is
upgraded once, on read, by :func:`app.store.documents.upgrade_plan` (the store calls it; see
that module for what each version changed).

Every section is typed and open (``extra="allow"``): the fields the report reads are declared,
further fields a newer planner writes are kept and served as they are. No declared field has a
default a current plan lacks, so the served JSON is the stored JSON plus ``schema_version``.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from app.documents import PLAN_SCHEMA_VERSION
from app.schemas.common import Links
from app.schemas.plan import EnergyAuditOut, RouteFeature, StrategySummary

__all__ = [
    "PLAN_SCHEMA_VERSION",
    "ChargeDepletion",
    "EcoSaved",
    "EcoChart",
    "EcoSection",
    "EcoStrategy",
    "EcoVelocity",
    "ItineraryItem",
    "LineString",
    "PlanCo2",
    "PlanDocument",
    "PlanElevation",
    "PlanOptionsDoc",
    "PlanOut",
    "PlanPreset",
    "PlanRoute",
    "PlanRouteFeature",
    "PlanStrategy",
    "PlanTrip",
    "PlanVelocity",
    "Series",
    "SocTrace",
    "WgsPoint",
]


class Open(BaseModel):
    """A section of the plan: declared fields typed, others kept (a newer planner's)."""

    model_config = ConfigDict(extra="allow")


class WgsPoint(Open):
    """A point [deg], WGS84 (as served: the plan's origin and destination)."""

    lat_deg: float
    lon_deg: float


class LineString(Open):
    """RFC 7946 LineString: [lon_deg, lat_deg] positions."""

    type: Literal["LineString"]
    coordinates: list[list[float]]


class PlanRouteFeature(RouteFeature):
    """The route as a GeoJSON Feature, its geometry typed."""

    geometry: LineString  # type: ignore[assignment]  # narrows RouteFeature's dict


class ItineraryItem(Open):
    """One road of the route, consecutive legs of the same road joined."""

    name: str | None = Field(description="the road's name (null: unnamed)")
    ref: str | None = Field(description="the road's reference number (null: none)")
    highway: str | None = Field(description="OSM highway class")
    length_m: float


class PlanRoute(Open):
    """The route: GeoJSON, length, time and the roads it takes."""

    geojson: PlanRouteFeature
    length_m: float
    eta_s: float = Field(description="the route's travel time by the graph's speeds [s]")
    free_flow_time_s: float | None = None
    itinerary: list[ItineraryItem]
    attribution: str
    cost: str = Field(description="what the route minimised (distance, time, co2)")


class PlanElevation(Open):
    """The road's elevation and grade along the route (down-sampled to <= 1500 points)."""

    grade_source: str = Field(description='"dem:<file>", or "none" (flat road)')
    ascent_m: float
    descent_m: float
    length_without_dem_m: float | None = Field(
        None, description="route length where the DEM had no data [m] (null: not recorded)"
    )
    distance_m: list[float | None]
    elevation_m: list[float | None]
    grade: list[float | None] = Field(description="rise/run")
    speed_limit_mps: list[float | None] | None = None


class PlanVelocity(Open):
    """The predicted velocity at 1 Hz (down-sampled to 1500 points unless full_velocity)."""

    name: str
    duration_s: float
    distance_m: float
    downsampled: bool
    time_s: list[float | None]
    speed_mps: list[float | None]
    statistics: dict[str, Any] = Field(description="the cycle's statistics (simcore)")


class PlanTrip(Open):
    distance_m: float
    distance_mi: float
    duration_s: float
    round_trips: int | None


class PlanCo2(Open):
    """What every CO2 of the plan means."""

    basis: str = Field(description="battery or wall (simcore.co2)")
    charger_efficiency: float | None
    grid_co2_g_per_kwh: float | None
    caption: str | None


class ChargeDepletion(Open):
    """What the charge-depletion plan means on this trip (Plan.charge_depletion_json)."""

    within_all_electric_range: bool | None = None
    all_electric_end_soc: float | None = None
    soc_ref_end: float | None = None
    dp_terminal: str | None = None
    dp_terminal_reached: bool | None = None
    equivalence_factor: float | None = None
    note: str | None = None


class SocTrace(Open):
    """A strategy's SOC against distance, down-sampled to <= 600 points."""

    distance_m: list[float | None]
    soc: list[float | None]
    soc_ref: list[float | None]


class PlanStrategy(StrategySummary):
    """One strategy's results in a plan (the simulation summary plus its SOC trace)."""

    fuel_co2_g: float | None = None
    grid_co2_g: float | None = None
    soc_trace: SocTrace | None = None
    energy_audit: EnergyAuditOut | None = None


class Series(Open):
    distance_m: list[float | None]
    speed_mps: list[float | None]


class EcoChart(Open):
    """The eco chart's series, on the first lap."""

    laps: int
    lap_m: float | None
    predicted: Series
    eco: Series
    speed_limit: Series
    stop_distance_m: list[float | None]


class EcoVelocity(Open):
    time_s: list[float | None]
    speed_mps: list[float | None]


class EcoSaved(Open):
    """CO2 saved by the eco velocity, against the same strategy on the predicted one."""

    percent: float | None


class EcoStrategy(Open):
    """A strategy's results on the eco velocity (the simulation summary, no energy audit)."""

    co2_g: float | None
    co2_g_per_mi: float | None
    soc_final: float | None


class EcoSection(Open):
    """The eco velocity of the plan and every strategy on it (app.services.eco)."""

    time_slack: float
    predicted_time_s: float
    eco_time_s: float
    velocity: EcoVelocity
    strategies: dict[str, EcoStrategy]
    co2_saved: dict[str, EcoSaved]
    chart: EcoChart


class PlanOptionsDoc(Open):
    """The plan's options as stored (:meth:`app.schemas.PlanOptions.as_dict`; read them back
    with ``PlanOptions.model_validate``). The report reads the two declared here."""

    via: list[tuple[float, float]]
    vehicle: str


class PlanPreset(Open):
    note: str


class PlanDocument(Open):
    """A plan: route, elevation, velocity, each strategy's results, and the version of this
    shape (``schema_version``)."""

    schema_version: int = Field(
        PLAN_SCHEMA_VERSION,
        description="version of the plan document (plans stored before are upgraded on read)",
    )
    origin: WgsPoint
    destination: WgsPoint
    region: str
    options: PlanOptionsDoc
    route: PlanRoute
    elevation: PlanElevation
    velocity: PlanVelocity
    trip: PlanTrip
    co2: PlanCo2 | None
    preset: PlanPreset | None
    charge_depletion: ChargeDepletion | None
    strategies: dict[str, PlanStrategy]
    eco: EcoSection | None
    route_comparison: list[dict[str, Any]] | None
    timings_s: dict[str, float | None]
    attribution: str


class PlanOut(PlanDocument):
    """A stored plan as served: the plan document, its id, when it was stored, and links."""

    id: str
    created_at: str = Field(
        description="when the plan was stored (ISO 8601, UTC)",
        examples=["2026-12-14T23:40:00.000Z"],
        json_schema_extra={"format": "date-time"},
    )
    links: Links
