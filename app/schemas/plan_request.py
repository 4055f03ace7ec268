"""What a client sends about a trip: the plan request and a progress report (re-plan)."""

from __future__ import annotations

from typing import Any

from pydantic import (
    ConfigDict,
    Field,
    model_validator,
)

from app.schemas.common import LatLon, SFloat, Strict
from app.schemas.options import PlanFields, PlanOptions
from app.services.presets import KINNEAR_RD, NORTH_BROADWAY


class EcoVelocityRequest(Strict):
    """Plan an eco-driving velocity too (DP over distance, simcore.eco_velocity)."""

    time_slack: SFloat = Field(
        0.0,
        ge=0,
        le=1,
        allow_inf_nan=False,
        description="arrive no later than the predicted drive x (1 + time_slack) [-]",
    )


class PlanRequest(PlanFields):
    """A trip: origin, destination and the plan options."""

    # the options are PlanOptions' fields, flat (PlanFields); options() is the typed options

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "origin": {"lat_deg": KINNEAR_RD[0], "lon_deg": KINNEAR_RD[1]},
                    "destination": {"lat_deg": NORTH_BROADWAY[0], "lon_deg": NORTH_BROADWAY[1]},
                    "region": "columbus",
                    "strategies": ["ev_cs", "aecms"],
                }
            ]
        },
    )

    origin: LatLon
    destination: LatLon
    via: list[LatLon] = Field(
        default_factory=list, max_length=10, description="waypoints, in order"
    )
    eco_velocity: EcoVelocityRequest | None = Field(
        None,
        description="also plan the CO2-optimal velocity within a time budget and run every strategy on it "
        '(e.g. {"time_slack": 0.05}); the plan gains an "eco" section',
    )

    def options(self) -> PlanOptions:
        """The plan's typed options."""
        return PlanOptions.from_request(self)

    def options_dict(self) -> dict[str, Any]:
        """The plan options as plain JSON data (:meth:`PlanOptions.as_dict`)."""
        return self.options().as_dict()


class ProgressRequest(Strict):
    """Where the vehicle is, its SOC and the time since it set off: re-plan the rest."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            # the position: lat_deg and lon_deg, or distance_m (exactly one of them), as the
            # validator below requires -- stated so a generated client cannot send both
            "oneOf": [
                {
                    "required": ["lat_deg", "lon_deg"],
                    "properties": {
                        "lat_deg": {"not": {"type": "null"}},
                        "lon_deg": {"not": {"type": "null"}},
                        "distance_m": {"type": "null"},
                    },
                },
                {
                    "required": ["distance_m"],
                    "properties": {
                        "distance_m": {"not": {"type": "null"}},
                        "lat_deg": {"type": "null"},
                        "lon_deg": {"type": "null"},
                    },
                },
            ],
            "examples": [
                {"lat_deg": 40.0114, "lon_deg": -83.0364, "soc": 0.8, "time_s": 240},
                {"distance_m": 12000, "soc": 0.6, "time_s": 1500},
            ],
        },
    )

    lat_deg: SFloat | None = Field(
        None, ge=-90, le=90, allow_inf_nan=False, description="latitude [deg]"
    )
    lon_deg: SFloat | None = Field(
        None, ge=-180, le=180, allow_inf_nan=False, description="longitude [deg]"
    )
    distance_m: SFloat | None = Field(
        None,
        ge=0,
        le=2_000_000,
        allow_inf_nan=False,
        description="distance driven along the trip [m] (instead of lat/lon)",
    )
    soc: SFloat = Field(
        ge=0, le=1, allow_inf_nan=False, description="battery state of charge now [-]"
    )
    time_s: SFloat = Field(
        ge=0, le=7 * 86400, allow_inf_nan=False, description="time since the trip started [s]"
    )
    speed_mps: SFloat | None = Field(
        None,
        ge=0,
        le=70,
        allow_inf_nan=False,
        description="speed now [m/s] (default: the plan's eco speed there)",
    )
    horizon_m: SFloat = Field(
        5000.0,
        ge=200,
        le=100_000,
        allow_inf_nan=False,
        description="re-plan the eco velocity this far ahead [m]",
    )

    @model_validator(mode="after")
    def _one_position(self) -> ProgressRequest:
        has_ll = self.lat_deg is not None or self.lon_deg is not None
        if has_ll and (self.lat_deg is None or self.lon_deg is None):
            raise ValueError("give both lat_deg and lon_deg (or distance_m instead)")
        if has_ll == (self.distance_m is not None):
            raise ValueError(
                "give the position as lat_deg/lon_deg or as distance_m (exactly one of them)"
            )
        return self
