"""Request and response models of batch planning (``POST /v1/batches``, issue #29 item 3).

A batch is many trips of a fleet planned in one request: each trip has its origin,
destination, optional via points, vehicle and initial SOC, and the batch (or the trip) names
the strategies. The request's *shape* is checked here (a malformed batch is a 4xx); what
depends on the data -- a point off every region's map, an unknown vehicle, an SOC outside the
vehicle's window, no road between the points -- is found per trip while the batch runs and
comes back as that trip's error row (:mod:`app.services.fleet_batch`), never failing the batch.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from app.schemas import (
    LatLon,
    Links,
    ProblemModel,
    SBool,
    SFloat,
    StrategyName,
    Strict,
    VehicleId,
)
from app.services.catalogue import ID_PATTERN
from app.services.presets import KINNEAR_RD, NORTH_BROADWAY

#: Most trips in one batch.
MAX_TRIPS = 1000
#: Most via points of one trip (as a single plan).
MAX_VIAS = 10
#: Most strategies of a batch or a trip (as a single plan).
MAX_STRATEGIES = 8
#: The strategies of a batch that names none: the baseline, the real-time one and the optimum.
BATCH_STRATEGIES = ("ev_cs", "aecms", "dp")

PORTLAND_A = (45.5189, -122.6780)
PORTLAND_B = (45.4986, -122.7083)


def _unique(v: list | None) -> list | None:
    if v is not None and len(set(v)) != len(v):
        raise ValueError("each strategy at most once")
    return v


class BatchTrip(Strict):
    """One trip of a batch. Only the shape is checked here; a trip whose points, vehicle or
    SOC do not fit comes back as an error row with a problem type."""

    trip_id: str | None = Field(
        None,
        max_length=100,
        description="your label for the trip (echoed in its row; default its index)",
    )
    origin: LatLon
    destination: LatLon
    via: list[LatLon] = Field(
        default_factory=list, max_length=MAX_VIAS, description="waypoints, in order"
    )
    vehicle: str = VehicleId()
    soc_init: SFloat | None = Field(
        None,
        ge=-100,
        le=100,
        allow_inf_nan=False,
        description="initial SOC [-] (a fraction); outside the vehicle's SOC window the trip "
        "is an error row `soc-out-of-range` (default the window's upper bound)",
    )
    strategies: list[StrategyName] | None = Field(  # type: ignore[valid-type]
        None,
        min_length=1,
        max_length=MAX_STRATEGIES,
        json_schema_extra={"uniqueItems": True},
        description="this trip's strategies (default the batch's)",
    )

    @field_validator("strategies")
    @classmethod
    def _once(cls, v: list | None) -> list | None:
        return _unique(v)


class BatchRequest(Strict):
    """Up to 1,000 trips planned as one job."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "strategies": ["ev_cs", "aecms"],
                    "trips": [
                        {
                            "trip_id": "van-7 morning",
                            "origin": {"lat_deg": KINNEAR_RD[0], "lon_deg": KINNEAR_RD[1]},
                            "destination": {
                                "lat_deg": NORTH_BROADWAY[0],
                                "lon_deg": NORTH_BROADWAY[1],
                            },
                            "vehicle": "challenge_x_phev",
                            "soc_init": 0.9,
                        },
                        {
                            "trip_id": "van-12",
                            "origin": {"lat_deg": PORTLAND_A[0], "lon_deg": PORTLAND_A[1]},
                            "destination": {"lat_deg": PORTLAND_B[0], "lon_deg": PORTLAND_B[1]},
                            "soc_init": 0.6,
                        },
                    ],
                }
            ]
        },
    )

    trips: list[BatchTrip] = Field(
        min_length=1, max_length=MAX_TRIPS, description=f"the trips (at most {MAX_TRIPS})"
    )
    strategies: list[StrategyName] = Field(  # type: ignore[valid-type]
        default_factory=lambda: [StrategyName(n) for n in BATCH_STRATEGIES],
        min_length=1,
        max_length=MAX_STRATEGIES,
        json_schema_extra={"uniqueItems": True},
        description="strategies of every trip that names none (default ev_cs, aecms, dp)",
    )
    region: str | None = Field(
        None,
        pattern=ID_PATTERN,
        max_length=64,
        description="region of every trip (default: each trip's points choose theirs, bundled "
        "regions first)",
    )
    use_grade: SBool = Field(True, description="use the regions' DEM grade (false: flat)")

    @field_validator("strategies")
    @classmethod
    def _once(cls, v: list | None) -> list | None:
        return _unique(v)


class StrategyRow(BaseModel):
    """One strategy's headline on one trip (edge units: g, gal, kWh)."""

    co2_g: float | None
    co2_g_per_mi: float | None
    fuel_g: float | None
    fuel_gal: float | None
    grid_energy_kwh: float | None = Field(description="energy the grid term prices [kWh]")
    battery_energy_kwh: float | None
    soc_final: float | None = Field(description="SOC at the end of the trip [-]")
    engine_starts: int | None = None
    compute_time_s: float | None = Field(None, description="the strategy's run time [s]")


class BatchRow(BaseModel):
    """One trip's result (``status: ok``) or its error (``status: error`` with ``problem``)."""

    index: int = Field(ge=0, description="the trip's position in the request, from 0")
    trip_id: str | None
    status: Literal["ok", "error"]
    region: str | None = None
    vehicle: str | None = None
    soc_init: float | None = Field(None, description="the initial SOC the trip ran with [-]")
    distance_m: float | None = None
    duration_s: float | None = None
    results: dict[str, StrategyRow] = Field(
        default_factory=dict, description="per strategy, in the order asked"
    )
    problem: ProblemModel | None = Field(
        None, description="why the trip has no result (its type names the cause)"
    )
    timings_s: dict[str, float] = Field(
        default_factory=dict,
        description="wall time of the trip's stages in the worker (`route_profile_velocity`, "
        "`strategies`) and its CPU time (`cpu`) [s]",
    )


class BatchOut(BaseModel):
    """A batch job: its progress, its counts and links to the results."""

    id: str
    status: Literal["queued", "running", "succeeded", "failed"]
    stage: str
    progress: float = Field(ge=0, le=1, description="fraction of the trips done [-]")
    trips: int = Field(description="trips in the batch")
    done: int = Field(description="trips finished (results and error rows)")
    errors: int = Field(description="trips that came back as error rows")
    created_at: str = Field(description="ISO 8601, UTC", json_schema_extra={"format": "date-time"})
    updated_at: str = Field(description="ISO 8601, UTC", json_schema_extra={"format": "date-time"})
    error: ProblemModel | None = Field(
        None, description="why the batch itself failed (its trips' errors are rows)"
    )
    links: Links


class BatchPage(BaseModel):
    """One page of a batch's rows, in the order of the trips."""

    items: list[BatchRow]
    complete: bool = Field(description="false while the batch runs: later pages may still grow")
    next_cursor: str | None
    links: dict[str, Any]
