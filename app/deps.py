"""What the routes need, as FastAPI dependencies (``Annotated`` aliases, as in the template)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Any

from fastapi import Depends, Request

from app.services.jobs import JobRunner
from app.services.metrics import Metrics
from app.settings import Settings
from app.store import Store


@dataclass
class Services:
    settings: Settings
    store: Store
    runner: JobRunner
    metrics: Metrics
    catalogue: dict[str, Any] = field(default_factory=dict)
    svg_cache: dict[tuple[str, ...], str] = field(default_factory=dict)
    ready: bool = False


def get_services(request: Request) -> Services:
    return request.app.state.services


ServicesDep = Annotated[Services, Depends(get_services)]
