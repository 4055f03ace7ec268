"""Shared pieces of the API models: strict JSON scalar types, the strategy enum, id fields,
the forbid-extra base, points and links."""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
)
from pydantic import Strict as StrictType

from app.services.catalogue import ID_PATTERN
from app.services.presets import KINNEAR_RD

# JSON numbers and booleans only (FastAPI validates bodies in Python mode, where pydantic
# would otherwise take "39.9" as a float and 0 as a boolean).
SFloat = Annotated[float, StrictType()]
SInt = Annotated[int, StrictType()]
SBool = Annotated[bool, StrictType()]


def _strategy_enum() -> type[StrEnum]:
    from simcore.strategies import list_strategies

    return StrEnum("StrategyName", {n: n for n in list_strategies()})  # type: ignore[return-value]


#: The registered strategies, as the schema's enum (``GET /v1/strategies`` describes them).
StrategyName = _strategy_enum()


def VehicleId(default: str = "challenge_x_phev") -> Any:  # noqa: N802 -- reads as a type in the models
    return Field(
        default,
        pattern=ID_PATTERN,
        max_length=64,
        description="vehicle id (`GET /v1/vehicles`): lowercase letters, digits, `_`, `-`; never a path",
    )


def RegionId(default: str | None = "columbus", what: str = "region") -> Any:  # noqa: N802
    description = f"{what} (`GET /v1/regions`): lowercase letters, digits, `_`, `-`"
    if default is None:
        return Field(pattern=ID_PATTERN, max_length=64, description=description)
    return Field(default, pattern=ID_PATTERN, max_length=64, description=description)


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class LatLon(Strict):
    """A point [deg], WGS84."""

    lat_deg: SFloat = Field(
        ge=-90, le=90, allow_inf_nan=False, description="latitude [deg]", examples=[KINNEAR_RD[0]]
    )
    lon_deg: SFloat = Field(
        ge=-180,
        le=180,
        allow_inf_nan=False,
        description="longitude [deg]",
        examples=[KINNEAR_RD[1]],
    )

    def pair(self) -> tuple[float, float]:
        return (self.lat_deg, self.lon_deg)


class Links(BaseModel):
    """Related resources (paths on this server)."""

    model_config = ConfigDict(extra="allow")
    self: str
    plan: str | None = Field(None, description="the plan (a job: once it succeeded)")
    report: str | None = Field(None, description="the HTML report")
    route: str | None = Field(None, description="the route as GeoJSON")
    route_geojson: str | None = Field(
        None, description="the same as `route` (kept for older clients)"
    )
    trace: str | None = Field(None, description="per-step CSV of the first strategy")
    traces: dict[str, str] | None = Field(None, description="per-step CSV of each strategy")
    eco_trace: str | None = Field(None, description="the eco velocity at 1 Hz (CSV)")
    job: str | None = Field(None, description="the job that computes (computed) the plan")
