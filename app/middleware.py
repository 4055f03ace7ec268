"""ASGI middleware: what every request passes before a route sees it, and every response after.

In order: the load the server sheds (a connection the server refused, ``app/server.py``, or more
than ``PHEV_LIMIT_CONCURRENCY`` requests in progress: 503 with ``Retry-After``; the probes
``/healthz`` and ``/readyz`` are never shed); API key and per-key rate limit (401/429, only
with ``PHEV_API_KEYS``); the content
type of a body (only the documented types: 415 otherwise, so a cross-origin "simple" POST with
``text/plain`` is never parsed); the body size (413, also for chunked bodies, which have no
Content-Length) and the body deadline (408 when the body does not arrive within
``PHEV_BODY_TIMEOUT_S``); security headers on every response (``nosniff``, no referrer, no
framing, a Content-Security-Policy); any exception no handler took is a bug: logged with an
error id and its traceback, answered 500 ``internal-error`` with that id; request metrics.
"""

from __future__ import annotations

import asyncio
import json
import time
from typing import TYPE_CHECKING

from starlette.exceptions import HTTPException

from app.problems import PROBLEM_MEDIA_TYPE, ApiProblem, log_bug, problem
from app.security import (
    API_CSP,
    COMMON_HEADERS,
    DOCS_CSP,
    DOCS_PREFIXES,
    PROBE_PATHS,
    KeyRing,
    needs_key,
)

if TYPE_CHECKING:
    from starlette.types import ASGIApp, Message, Receive, Scope, Send

    from app.services.metrics import Metrics

#: Media types of request bodies, by path (default: JSON only).
BODY_TYPES: dict[str, tuple[str, ...]] = {
    "/v1/simulations": ("application/json", "text/csv", "application/csv"),
    "/v1/vehicles": ("application/json", "application/toml"),
}
JSON_TYPES = ("application/json",)
BODY_METHODS = ("POST", "PUT", "PATCH")


class BodyTooLarge(HTTPException):
    """Raised from ``receive`` when the body outgrows the limit (FastAPI re-raises HTTPExceptions
    met while reading a body, so this reaches the 413 handler instead of becoming a 400)."""

    def __init__(self, limit: int) -> None:
        super().__init__(
            413,
            f"the request body is over the limit of {limit} bytes (PHEV_MAX_BODY_BYTES)",
            headers={"Connection": "close"},
        )


class BodyTimeout(HTTPException):
    def __init__(self, timeout_s: float) -> None:
        super().__init__(
            408,
            f"the request body did not arrive within {timeout_s:g} s (PHEV_BODY_TIMEOUT_S)",
            headers={"Connection": "close"},
        )


def _media_type(headers: dict[str, str]) -> str:
    return headers.get("content-type", "").split(";")[0].strip().lower()


def _has_body(headers: dict[str, str]) -> bool:
    if "transfer-encoding" in headers:
        return True
    try:
        return int(headers.get("content-length", "0")) > 0
    except ValueError:
        return True


class LimitsAndMetrics:
    def __init__(
        self,
        app: ASGIApp,
        metrics: Metrics,
        max_body_bytes: int,
        body_timeout_s: float = 30.0,
        keyring: KeyRing | None = None,
        page_csp: str = "default-src 'self'",
        max_header_bytes: int = 65536,
        max_in_progress: int | None = None,
    ) -> None:
        self.app, self.metrics, self.max_body_bytes = app, metrics, max_body_bytes
        self.max_in_progress = max_in_progress
        self.in_progress = 0  # requests being answered now (probes not counted); event loop only
        self.max_header_bytes = max_header_bytes
        self.body_timeout_s = body_timeout_s
        self.keyring = keyring or KeyRing([], 60, 10)
        self.page_csp = page_csp

    async def _send_problem(
        self, scope: Scope, send: Send, p: ApiProblem, close: bool = False
    ) -> None:
        body = json.dumps(
            problem(p.status, p.slug, p.title, p.detail, scope.get("path"), **p.extra)
        ).encode()
        headers = [
            (b"content-type", PROBLEM_MEDIA_TYPE.encode()),
            (b"content-length", str(len(body)).encode()),
        ]
        headers += [(k.lower().encode(), v.encode()) for k, v in p.headers.items()]
        if close:
            headers.append((b"connection", b"close"))
        await send({"type": "http.response.start", "status": p.status, "headers": headers})
        await send({"type": "http.response.body", "body": body})

    def _security_headers(self, path: str, message: Message) -> None:
        headers = list(message.get("headers", []))
        have = {k.lower() for k, _ in headers}
        ctype = (
            next((v for k, v in headers if k.lower() == b"content-type"), b"")
            .decode("latin-1")
            .lower()
        )
        for k, v in COMMON_HEADERS.items():
            if k.encode() not in have:
                headers.append((k.encode(), v.encode()))
        if b"content-security-policy" not in have:
            if ctype.startswith("text/html"):
                csp = DOCS_CSP if path.startswith(DOCS_PREFIXES) else self.page_csp
            else:
                csp = API_CSP
            headers.append((b"content-security-policy", csp.encode()))
        message["headers"] = headers

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        t0 = time.perf_counter()
        status = [500]
        started = [False]
        path = scope.get("path", "")

        async def send_wrapper(message: Message) -> None:
            if message["type"] == "http.response.start":
                status[0] = message["status"]
                started[0] = True
                self._security_headers(path, message)
            await send(message)

        counted = False
        try:
            shed = self._shed(scope, path)
            if shed is not None:
                await self._send_problem(scope, send_wrapper, shed, close=True)
                return
            if path not in PROBE_PATHS:
                self.in_progress += 1
                counted = True
            headers = {
                k.decode("latin-1").lower(): v.decode("latin-1")
                for k, v in scope.get("headers", ())
            }
            try:
                self._admit(scope, headers, path)
            except ApiProblem as p:
                await self._send_problem(scope, send_wrapper, p, close=p.status in (413, 415))
                return
            await self._run(scope, receive, send_wrapper, started)
        finally:
            if counted:
                self.in_progress -= 1
            route = scope.get("route")
            rpath = getattr(route, "path", None) or ("unmatched" if status[0] == 404 else "other")
            method = scope.get("method", "")
            self.metrics.requests.labels(method, rpath, str(status[0])).inc()
            self.metrics.latency.labels(method, rpath).observe(time.perf_counter() - t0)

    def _shed(self, scope: Scope, path: str) -> ApiProblem | None:
        """The 503 of a request the server sheds, or None (probes are never shed)."""
        if path in PROBE_PATHS:
            return None
        refused = (scope.get("state") or {}).get("refused")
        if refused is not None:  # the connection was over a limit (app/server.py)
            slug, detail = refused
            title = (
                "Too many connections from this client"
                if slug == "too-many-connections"
                else "Server overloaded"
            )
            return ApiProblem(503, slug, title, detail, headers={"Retry-After": "1"})
        if self.max_in_progress is not None and self.in_progress >= self.max_in_progress:
            return ApiProblem(
                503,
                "overloaded",
                "Server overloaded",
                f"{self.in_progress} requests are in progress, the most this server answers at "
                "once (PHEV_LIMIT_CONCURRENCY); retry after the time in Retry-After",
                headers={"Retry-After": "1"},
            )
        return None

    def _admit(self, scope: Scope, headers: dict[str, str], path: str) -> None:
        """Head size, key, rate limit, body size by Content-Length and media type; raises ApiProblem.

        The head size is checked here as well as in the protocol (``app/server.py``): h11 bounds
        only a head still *incomplete*, so a long URL that arrives at once would pass it.
        """
        url_bytes = len(scope.get("raw_path") or b"") + len(scope.get("query_string") or b"")
        if url_bytes > self.max_header_bytes:
            raise ApiProblem(
                414,
                "uri-too-long",
                "URI too long",
                f"the URL has {url_bytes} bytes; the limit is {self.max_header_bytes} "
                "(PHEV_MAX_HEADER_BYTES): send long inputs in a POST body (POST /v1/elevation "
                "takes a polyline)",
            )
        head_bytes = url_bytes + sum(len(k) + len(v) + 4 for k, v in scope.get("headers", ()))
        if head_bytes > self.max_header_bytes:
            raise ApiProblem(
                431,
                "headers-too-large",
                "Request headers too large",
                f"the request line and headers have {head_bytes} bytes; the limit is "
                f"{self.max_header_bytes} (PHEV_MAX_HEADER_BYTES)",
            )
        if self.keyring.enabled and needs_key(path) and scope.get("method") != "OPTIONS":
            key_id = self.keyring.identify(headers)
            scope.setdefault("state", {})["api_key_id"] = key_id
            self.keyring.admit(key_id)
        if scope.get("method") in BODY_METHODS and _has_body(headers):
            try:
                length = int(headers["content-length"]) if "content-length" in headers else None
            except ValueError:
                length = None
            if length is not None and length > self.max_body_bytes:
                raise ApiProblem(
                    413,
                    "body-too-large",
                    "Request body too large",
                    f"the request body has {length} bytes; the limit is {self.max_body_bytes} bytes "
                    "(PHEV_MAX_BODY_BYTES)",
                )
            allowed = BODY_TYPES.get(path, JSON_TYPES)
            mt = _media_type(headers)
            if mt not in allowed and not (mt.endswith("+json") and "application/json" in allowed):
                raise ApiProblem(
                    415,
                    "unsupported-media-type",
                    "Unsupported media type",
                    f"send the body as {' or '.join(allowed)}, not "
                    f"{repr(mt) if mt else 'without a Content-Type'}",
                )

    async def _run(self, scope: Scope, receive: Receive, send: Send, started: list[bool]) -> None:
        limit, timeout_s = self.max_body_bytes, self.body_timeout_s
        deadline = time.monotonic() + timeout_s
        seen = [0]
        body_done = [False]

        async def receive_wrapper() -> Message:
            if body_done[0]:
                return await receive()  # after the body: only http.disconnect, no deadline
            remaining = deadline - time.monotonic()
            try:
                message = await asyncio.wait_for(receive(), max(remaining, 0.0))
            except TimeoutError:
                raise BodyTimeout(timeout_s) from None
            if message["type"] == "http.request":
                seen[0] += len(message.get("body", b""))
                if seen[0] > limit:
                    raise BodyTooLarge(limit)
                if not message.get("more_body", False):
                    body_done[0] = True
            return message

        try:
            await self.app(scope, receive_wrapper, send)
        except (BodyTooLarge, BodyTimeout) as exc:  # raised where no handler saw it
            if not started[0]:
                slug = "body-too-large" if exc.status_code == 413 else "body-timeout"
                title = (
                    "Request body too large" if exc.status_code == 413 else "Request body too slow"
                )
                await self._send_problem(
                    scope, send, ApiProblem(exc.status_code, slug, title, exc.detail), close=True
                )
        except Exception as exc:  # noqa: BLE001 -- a bug: logged with an id, answered 500 problem+json
            p = log_bug(exc, f"{scope.get('method')} {scope.get('path')}")
            if not started[0]:
                await self._send_problem(scope, send, p)
