"""Vehicles of the catalogue and stored ones (``GET /v1/vehicles``)."""

from __future__ import annotations

from pydantic import (
    BaseModel,
    ConfigDict,
)


class VehicleInfo(BaseModel):
    model_config = ConfigDict(extra="allow")
    id: str
    name: str
