"""RFC 9457 problem details: every error the API returns is ``application/problem+json``.

:func:`problem_for` maps the domain exceptions of :mod:`gis`, :mod:`simcore` and the planner
to a status and a problem type; anything it does not know is a bug (500). Worker processes
use it too, so a job's error reads the same as a synchronous one.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

PROBLEM_MEDIA_TYPE = "application/problem+json"
TYPE_PREFIX = "urn:phev-planner:problem:"
log = logging.getLogger("phev_planner.api")


class ApiProblem(Exception):
    """Raise to answer with a problem document."""

    def __init__(self, status: int, slug: str, title: str, detail: str,
                 headers: dict[str, str] | None = None, **extra: Any) -> None:
        super().__init__(detail)
        self.status, self.slug, self.title, self.detail = status, slug, title, detail
        self.headers = headers or {}
        self.extra = extra

    def to_dict(self, instance: str | None = None) -> dict[str, Any]:
        return problem(self.status, self.slug, self.title, self.detail, instance, **self.extra)


def problem(status: int, slug: str, title: str, detail: str, instance: str | None = None,
            **extra: Any) -> dict[str, Any]:
    doc: dict[str, Any] = {"type": TYPE_PREFIX + slug, "title": title, "status": status, "detail": detail}
    if instance:
        doc["instance"] = instance
    doc.update(extra)
    return doc


def _exception_table() -> list[tuple[type[BaseException], int, str, str]]:
    from app.services.planner import PlanOptionError
    from gis import errors as ge
    from simcore.cycles import CycleError, CycleFileError, UnknownCycleError
    from simcore.problem import InvalidOptionError
    from simcore.strategies import UnknownStrategyError
    from simcore.vehicle import UnknownVehicleError, VehicleFileError

    # order matters: subclasses first
    return [
        (ge.OutsideRegionError, 422, "outside-region", "Point outside the region"),
        (ge.SnapDistanceError, 422, "too-far-from-road", "Point too far from a road"),
        (ge.NoRouteError, 422, "no-route", "No route"),
        (ge.DemCoverageError, 422, "no-elevation", "Elevation not available"),
        (ge.UnknownRegionError, 422, "unknown-region", "Unknown region"),
        (UnknownStrategyError, 422, "unknown-strategy", "Unknown strategy"),
        (UnknownVehicleError, 422, "unknown-vehicle", "Unknown vehicle"),
        (UnknownCycleError, 422, "unknown-cycle", "Unknown drive cycle"),
        (VehicleFileError, 422, "invalid-vehicle", "Invalid vehicle"),
        (CycleFileError, 422, "invalid-profile-csv", "Invalid speed profile CSV"),
        (CycleError, 422, "invalid-profile", "Invalid speed profile"),
        (PlanOptionError, 422, "invalid-option", "Invalid option"),
        (InvalidOptionError, 422, "invalid-option", "Invalid option"),
        (ge.GisError, 422, "invalid-gis-request", "Invalid request"),
    ]


def problem_for(exc: BaseException) -> ApiProblem | None:
    """The problem for a user's error, or None when ``exc`` is a bug."""
    if isinstance(exc, ApiProblem):
        return exc
    for cls, status, slug, title in _exception_table():
        if isinstance(exc, cls):
            return ApiProblem(status, slug, title, str(exc))
    from app.errors import is_user_error

    if is_user_error(exc):
        return ApiProblem(422, "invalid-request", "Invalid request", str(exc))
    return None


def internal_problem() -> ApiProblem:
    return ApiProblem(500, "internal-error", "Internal error",
                      "the server failed unexpectedly (a bug); the error was logged")


def problem_response(p: ApiProblem, request: Request | None = None) -> JSONResponse:
    instance = request.url.path if request is not None else None
    return JSONResponse(p.to_dict(instance), status_code=p.status, media_type=PROBLEM_MEDIA_TYPE,
                        headers=p.headers)


def _field(loc: tuple[Any, ...]) -> str:
    parts = [str(x) for x in loc]
    if parts and parts[0] in ("body", "query", "path", "header", "cookie"):
        parts = parts[1:]
    return ".".join(parts) or "(body)"


def validation_problem(exc: RequestValidationError) -> ApiProblem:
    errors = []
    for e in exc.errors():
        loc = tuple(e.get("loc", ()))
        if e.get("type") == "json_invalid":
            ctx = e.get("ctx") or {}
            return ApiProblem(400, "malformed-json", "Malformed JSON",
                              f"the request body is not valid JSON: {ctx.get('error', e.get('msg'))} "
                              f"(at character {loc[-1] if len(loc) > 1 else '?'})")
        errors.append({"field": _field(loc), "in": str(loc[0]) if loc else "body",
                       "message": e.get("msg", ""), "type": e.get("type", "")})
    detail = "; ".join(f"{x['field']}: {x['message']}" for x in errors) or "invalid request"
    return ApiProblem(422, "validation-error", "Invalid request", detail, errors=errors)


def install(app) -> None:
    """Exception handlers that turn every error into problem+json."""

    @app.exception_handler(ApiProblem)
    async def _api_problem(request: Request, exc: ApiProblem):
        return problem_response(exc, request)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        return problem_response(validation_problem(exc), request)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        titles = {404: "Not found", 405: "Method not allowed", 413: "Content too large",
                  415: "Unsupported media type"}
        slug = {404: "not-found", 405: "method-not-allowed", 413: "body-too-large"}.get(exc.status_code, "http-error")
        detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        if exc.status_code == 404 and detail == "Not Found":
            detail = f"no such resource: {request.url.path} (see /docs for the endpoints)"
        p = ApiProblem(exc.status_code, slug, titles.get(exc.status_code, "HTTP error"), detail,
                       headers=dict(exc.headers or {}))
        return problem_response(p, request)

    async def _domain(request: Request, exc: Exception):
        p = problem_for(exc)
        if p is None:
            log.error("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
            p = internal_problem()
        return problem_response(p, request)

    # domain errors (ValueError / LookupError subclasses): 4xx from the exception middleware
    for cls in (ValueError, LookupError, FileNotFoundError):
        app.add_exception_handler(cls, _domain)

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception):  # a 500 is a bug; Starlette re-raises it to the log
        return problem_response(internal_problem(), request)
