"""The catalogue: cycles, regions, strategies and their options, the service's health."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
)


class CycleInfo(BaseModel):
    model_config = ConfigDict(extra="allow")
    name: str
    kind: str
    duration_s: float
    distance_m: float
    max_speed_mps: float
    n_samples: int
    has_grade: bool
    description: str
    source: str


class CycleDetail(CycleInfo):
    time_s: list[float]
    speed_mps: list[float]
    grade: list[float]


class DemCoverage(BaseModel):
    bounds_deg: list[float] = Field(
        description="the DEM's own [min_lon, min_lat, max_lon, max_lat] [deg]"
    )
    node_share: float = Field(
        description="share of the road graph's nodes with a valid elevation [-]"
    )
    nodes_covered: int
    nodes_outside: int
    nodes_void: int


class RegionInfo(BaseModel):
    model_config = ConfigDict(extra="allow")
    name: str
    bounds_deg: list[float] = Field(
        description="the road network's [min_lon, min_lat, max_lon, max_lat] [deg]"
    )
    attribution: str
    has_dem: bool
    dem: DemCoverage | None = Field(None, description="the DEM's coverage (null without a DEM)")
    source: str = Field("bundled", description='"bundled" or "user" (phev-planner regions add)')


class StrategyOptionInfo(BaseModel):
    """One option of a strategy: type, default (null: computed, see the description), bounds."""

    model_config = ConfigDict(extra="allow")
    type: Literal["float", "int", "bool", "str"]
    default: Any = None
    description: str | None = None
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None


class StrategyInfo(BaseModel):
    name: str
    summary: str = Field(description="what the strategy does, in one line")
    options: dict[str, StrategyOptionInfo]


class Health(BaseModel):
    status: str
    detail: dict[str, Any] = {}
