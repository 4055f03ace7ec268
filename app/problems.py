"""RFC 9457 problem details: every error the API returns is ``application/problem+json``.

:func:`problem_for` maps a user's error (:mod:`app.errors`: the one base class of :mod:`gis`,
of :mod:`simcore` and of the app, each subclass with its problem type and status) to its
problem; anything else is a bug: 500 ``internal-error`` carrying an ``error_id`` that is logged
with the traceback. Worker processes use it too, so a job's error reads the same as a
synchronous one.
"""

from __future__ import annotations

import logging
import uuid
from typing import TYPE_CHECKING, Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

if TYPE_CHECKING:
    from fastapi import FastAPI
    from starlette.applications import Starlette
    from starlette.types import Scope

PROBLEM_MEDIA_TYPE = "application/problem+json"
TYPE_PREFIX = "urn:phev-planner:problem:"
log = logging.getLogger("phev_planner.api")


class ApiProblem(Exception):
    """Raise to answer with a problem document."""

    def __init__(
        self,
        status: int,
        slug: str,
        title: str,
        detail: str,
        headers: dict[str, str] | None = None,
        **extra: Any,
    ) -> None:
        super().__init__(detail)
        self.status, self.slug, self.title, self.detail = status, slug, title, detail
        self.headers = headers or {}
        self.extra = extra

    def to_dict(self, instance: str | None = None) -> dict[str, Any]:
        return problem(self.status, self.slug, self.title, self.detail, instance, **self.extra)


def problem(
    status: int, slug: str, title: str, detail: str, instance: str | None = None, **extra: Any
) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "type": TYPE_PREFIX + slug,
        "title": title,
        "status": status,
        "detail": detail,
    }
    if instance:
        doc["instance"] = instance
    doc.update(extra)
    return doc


def problem_for(exc: BaseException) -> ApiProblem | None:
    """The problem for a user's error, or None when ``exc`` is a bug (answer 500, log it).

    A user's error is an :class:`ApiProblem` or an instance of the user-error base classes of
    :mod:`app.errors` (``GisError``, ``SimcoreError``, ``UserError``); its class gives the
    status and the problem type, :func:`app.errors.user_message` words the hint for HTTP.
    """
    if isinstance(exc, ApiProblem):
        return exc
    from app.errors import is_user_error, user_message

    if not is_user_error(exc, "http"):
        return None
    return ApiProblem(
        int(getattr(exc, "status", 422)),
        str(getattr(exc, "problem_type", "invalid-request")),
        str(getattr(exc, "title", "Invalid request")),
        user_message(exc, "http"),
    )


def new_error_id() -> str:
    return uuid.uuid4().hex[:12]


def internal_problem(error_id: str | None = None) -> ApiProblem:
    """The 500 of a bug; ``error_id`` is the id logged with the traceback."""
    error_id = error_id or new_error_id()
    return ApiProblem(
        500,
        "internal-error",
        "Internal error",
        f"the server failed unexpectedly (a bug); the error was logged with id {error_id}: "
        "quote it when you report the problem",
        error_id=error_id,
    )


def log_bug(exc: BaseException, where: str) -> ApiProblem:
    """Log ``exc`` with its traceback and a new error id; the 500 problem that carries the id."""
    p = internal_problem()
    log.error("internal error %s on %s", p.extra["error_id"], where, exc_info=exc)
    return p


def problem_response(p: ApiProblem, request: Request | None = None) -> JSONResponse:
    instance = request.url.path if request is not None else None
    return JSONResponse(
        p.to_dict(instance), status_code=p.status, media_type=PROBLEM_MEDIA_TYPE, headers=p.headers
    )


def _field(loc: tuple[Any, ...]) -> str:
    parts = [str(x) for x in loc]
    if parts and parts[0] in ("body", "query", "path", "header", "cookie"):
        parts = parts[1:]
    return ".".join(parts) or "(body)"


def error_message(e: Any) -> str:
    """A pydantic error's message, with the value given when it is short."""
    msg = str(e.get("msg", ""))
    given = e.get("input")
    if isinstance(given, (str, int, float, bool)) and len(repr(given)) <= 80:
        msg = f"{msg} (got {given!r})"
    return msg


def validation_problem(exc: RequestValidationError) -> ApiProblem:
    errors = []
    for e in exc.errors():
        loc = tuple(e.get("loc", ()))
        if e.get("type") == "json_invalid":
            ctx = e.get("ctx") or {}
            return ApiProblem(
                400,
                "malformed-json",
                "Malformed JSON",
                f"the request body is not valid JSON: {ctx.get('error', e.get('msg'))} "
                f"(at character {loc[-1] if len(loc) > 1 else '?'})",
            )
        errors.append(
            {
                "field": _field(loc),
                "in": str(loc[0]) if loc else "body",
                "message": error_message(e),
                "type": e.get("type", ""),
            }
        )
    detail = "; ".join(f"{x['field']}: {x['message']}" for x in errors) or "invalid request"
    return ApiProblem(422, "validation-error", "Invalid request", detail, errors=errors)


#: FastAPI's 400 detail when parsing a JSON body raised (RecursionError, ValueError, ...).
BODY_PARSE_ERROR = "There was an error parsing the body"


def malformed_json(cause: BaseException | None) -> ApiProblem:
    """The 400 ``malformed-json`` for a body the JSON parser refused for its size or depth."""
    if isinstance(cause, RecursionError):
        why = "it is nested too deeply"
    elif isinstance(cause, ValueError) and "digits" in str(cause):
        why = "a number has too many digits"
    else:
        why = "it could not be parsed"
    return ApiProblem(
        400,
        "malformed-json",
        "Malformed JSON",
        f"the request body is not valid JSON for this API: {why} (send plain numbers and "
        "objects nested at most a few levels)",
    )


HTTP_METHODS = ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE")


def allowed_methods(app: Starlette, scope: Scope) -> list[str]:
    """Every method some route of this path answers (Starlette's own 405 names only the first
    matching route's, e.g. GET of ``/v1/elevation`` but not its POST)."""
    from starlette.routing import Match

    allowed = []
    for m in HTTP_METHODS:
        probe = dict(scope, method=m)
        if any(route.matches(probe)[0] == Match.FULL for route in app.router.routes):
            allowed.append(m)
    return allowed


def install(app: FastAPI) -> None:
    """Exception handlers that turn every error into problem+json."""

    @app.exception_handler(ApiProblem)
    async def _api_problem(request: Request, exc: ApiProblem) -> JSONResponse:
        return problem_response(exc, request)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        return problem_response(validation_problem(exc), request)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        titles = {
            404: "Not found",
            405: "Method not allowed",
            408: "Request body too slow",
            413: "Request body too large",
            415: "Unsupported media type",
        }
        slug = {
            404: "not-found",
            405: "method-not-allowed",
            408: "body-timeout",
            413: "body-too-large",
        }.get(exc.status_code, "http-error")
        detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        headers = dict(exc.headers or {})
        if exc.status_code == 400 and detail == BODY_PARSE_ERROR:
            # FastAPI's own words when its JSON parser gives up (nesting too deep, a number with
            # thousands of digits): the body is malformed JSON, the documented problem type
            return problem_response(malformed_json(exc.__cause__), request)
        if exc.status_code == 404 and detail == "Not Found":
            detail = f"no such resource: {request.url.path} (see /docs for the endpoints)"
        if exc.status_code == 405:
            allowed = allowed_methods(request.app, request.scope)
            headers["Allow"] = ", ".join(allowed)
            detail = f"{request.method} is not allowed on {request.url.path}; allowed: {', '.join(allowed)}"
        p = ApiProblem(
            exc.status_code,
            slug,
            titles.get(exc.status_code, "HTTP error"),
            detail,
            headers=headers,
        )
        return problem_response(p, request)

    async def _domain(request: Request, exc: Exception) -> JSONResponse:
        p = problem_for(exc)
        if p is None:
            p = log_bug(exc, f"{request.method} {request.url.path}")
        return problem_response(p, request)

    from app.errors import UserError
    from gis.errors import GisError
    from simcore.errors import SimcoreError

    # users' errors: 4xx from the exception middleware (a base class whose status is 5xx,
    # e.g. unusable region files, is logged as a bug by _domain)
    for cls in (GisError, SimcoreError, UserError):
        app.add_exception_handler(cls, _domain)
    # Anything else is a bug: LimitsAndMetrics (app/middleware.py) logs it with an error id and
    # answers 500 problem+json; this handler is the last resort behind it.

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception) -> JSONResponse:
        return problem_response(log_bug(exc, f"{request.method} {request.url.path}"), request)
