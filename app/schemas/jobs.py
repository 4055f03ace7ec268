"""A plan computed in the background (``/v1/jobs``)."""

from __future__ import annotations

from typing import Literal

from pydantic import (
    BaseModel,
    Field,
)

from app.schemas.common import Links
from app.schemas.errors import ProblemModel


class JobOut(BaseModel):
    """A plan computed in the background."""

    id: str
    kind: str
    status: Literal["queued", "running", "succeeded", "failed"]
    stage: str = Field(
        description="the planner stage running now (route, profile, velocity, strategy <name>, done)"
    )
    progress: float = Field(ge=0, le=1, description="fraction of the stages done [-]")
    created_at: str = Field(description="ISO 8601, UTC", json_schema_extra={"format": "date-time"})
    updated_at: str = Field(description="ISO 8601, UTC", json_schema_extra={"format": "date-time"})
    error: ProblemModel | None = None
    links: Links
