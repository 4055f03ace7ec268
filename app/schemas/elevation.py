"""Elevation along a polyline (``POST /v1/elevation``)."""

from __future__ import annotations

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
)

from app.schemas.common import LatLon, RegionId, SBool, SFloat, Strict


class ElevationPolyline(Strict):
    """A polyline to profile; elevation is sampled every ``spacing_m`` along it."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "region": "portland",
                    "spacing_m": 10,
                    "points": [
                        {"lat_deg": 45.5155, "lon_deg": -122.6793},
                        {"lat_deg": 45.5122, "lon_deg": -122.6587},
                    ],
                }
            ]
        },
    )

    region: str = RegionId(None, "region with a DEM (portland, andorra)")
    points: list[LatLon] = Field(
        min_length=2,
        max_length=100_000,
        description="polyline vertices (at most PHEV_MAX_POLYLINE_POINTS, default 5000)",
    )
    spacing_m: SFloat = Field(
        10.0, ge=1, le=1000, allow_inf_nan=False, description="sample spacing [m]"
    )
    allow_gaps: SBool = Field(
        False, description="hold the nearest value where the DEM has no data (else 422)"
    )


class PointElevation(BaseModel):
    lat_deg: float
    lon_deg: float
    elevation_m: float | None


class ElevationOut(BaseModel):
    region: str
    grade_source: str = Field(description='"dem:<file>" (grade from the DEM)')
    ascent_m: float
    descent_m: float
    distance_m: list[float]
    elevation_m: list[float | None]
    grade: list[float | None] = Field(description="rise/run")
    points: list[PointElevation] | None = None
    attribution: str
