"""Request and response models of the HTTP API (units in field names, examples that run).

Points are ``{lat_deg, lon_deg}`` objects (WGS84 degrees). Non-SI units (``kwh``, ``gal``,
``g_per_mi``) appear only here, at the edge, and their suffix says which.

The schema says what is valid: names of catalogue entries are ids with a pattern
(:data:`app.services.catalogue.ID_PATTERN`) -- never paths --, strategies an enum generated
from the strategy registry, numbers and booleans strict JSON types (``"39.9"``, ``true`` or
``0`` are not numbers or booleans here), every string and list bounded.

One module per seam, every public name re-exported here (``from app.schemas import X``):

- :mod:`~app.schemas.common`: strict scalar types, the strategy enum, id fields, points, links;
- :mod:`~app.schemas.options`: the plan options (:class:`PlanFields`, :class:`PlanOptions`);
- :mod:`~app.schemas.plan_request`: the plan request and a progress report;
- :mod:`~app.schemas.plan_document`: the versioned plan document the store keeps and the API
  serves (:class:`PlanDocument`, :class:`PlanOut`);
- :mod:`~app.schemas.plan`: strategy summaries, the plan listing, route GeoJSON;
- :mod:`~app.schemas.simulation`: simulations and the bounds of a profile;
- :mod:`~app.schemas.jobs`, :mod:`~app.schemas.errors` (problem details),
  :mod:`~app.schemas.elevation`, :mod:`~app.schemas.catalogue`, :mod:`~app.schemas.vehicles`.

New models of another area go in a module of their own here, re-exported below.
"""

from __future__ import annotations

from app.schemas.catalogue import (
    CycleDetail,
    CycleInfo,
    DemCoverage,
    Health,
    RegionInfo,
    StrategyInfo,
    StrategyOptionInfo,
)
from app.schemas.common import (
    LatLon,
    Links,
    RegionId,
    SBool,
    SFloat,
    SInt,
    StrategyName,
    Strict,
    VehicleId,
)
from app.schemas.elevation import ElevationOut, ElevationPolyline, PointElevation
from app.schemas.errors import ProblemModel
from app.schemas.jobs import JobOut
from app.schemas.options import PlanFields, PlanOptionError, PlanOptions, StrategyOptions
from app.schemas.plan import (
    EnergyAuditKwh,
    EnergyAuditOut,
    EnergyAuditWhPerMi,
    PlanList,
    PlanListItem,
    RouteFeature,
    RouteProperties,
    StrategySummary,
)
from app.schemas.plan_document import (
    PLAN_SCHEMA_VERSION,
    ChargeDepletion,
    EcoChart,
    EcoSaved,
    EcoSection,
    EcoStrategy,
    EcoVelocity,
    ItineraryItem,
    LineString,
    PlanCo2,
    PlanDocument,
    PlanElevation,
    PlanOptionsDoc,
    PlanOut,
    PlanPreset,
    PlanRoute,
    PlanRouteFeature,
    PlanStrategy,
    PlanTrip,
    PlanVelocity,
    Series,
    SocTrace,
    WgsPoint,
)
from app.schemas.plan_request import EcoVelocityRequest, PlanRequest, ProgressRequest
from app.schemas.simulation import (
    PROFILE_BOUNDS,
    Profile,
    SimulationOut,
    SimulationRequest,
    profile_bounds_error,
)
from app.schemas.vehicles import VehicleInfo
from app.vocabulary import DRIVERS, ROUTE_COSTS  # re-exported (app.routes.pages)

__all__ = [
    "SFloat",
    "SInt",
    "SBool",
    "StrategyName",
    "VehicleId",
    "RegionId",
    "Strict",
    "LatLon",
    "Links",
    "StrategyOptions",
    "PlanOptionError",
    "PlanFields",
    "PlanOptions",
    "EcoVelocityRequest",
    "PlanRequest",
    "ProgressRequest",
    "EnergyAuditKwh",
    "EnergyAuditWhPerMi",
    "EnergyAuditOut",
    "StrategySummary",
    "PlanOut",
    "PlanListItem",
    "PLAN_SCHEMA_VERSION",
    "ChargeDepletion",
    "EcoChart",
    "EcoSaved",
    "EcoSection",
    "EcoStrategy",
    "EcoVelocity",
    "ItineraryItem",
    "LineString",
    "PlanCo2",
    "PlanDocument",
    "PlanElevation",
    "PlanOptionsDoc",
    "PlanPreset",
    "PlanRoute",
    "PlanRouteFeature",
    "PlanStrategy",
    "PlanTrip",
    "PlanVelocity",
    "Series",
    "SocTrace",
    "WgsPoint",
    "PlanList",
    "RouteProperties",
    "RouteFeature",
    "PROFILE_BOUNDS",
    "profile_bounds_error",
    "Profile",
    "SimulationRequest",
    "SimulationOut",
    "JobOut",
    "ProblemModel",
    "ElevationPolyline",
    "PointElevation",
    "ElevationOut",
    "CycleInfo",
    "CycleDetail",
    "DemCoverage",
    "RegionInfo",
    "StrategyOptionInfo",
    "StrategyInfo",
    "Health",
    "VehicleInfo",
    "DRIVERS",
    "ROUTE_COSTS",
]
