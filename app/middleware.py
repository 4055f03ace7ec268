"""ASGI middleware: the request-body limit (413 problem+json) and request metrics."""

from __future__ import annotations

import json
import time

from app.problems import PROBLEM_MEDIA_TYPE, problem


class BodyTooLarge(Exception):
    pass


class LimitsAndMetrics:
    def __init__(self, app, metrics, max_body_bytes: int) -> None:
        self.app, self.metrics, self.max_body_bytes = app, metrics, max_body_bytes

    async def _reject(self, scope, send, length: int | None) -> None:
        got = f"{length} bytes" if length is not None else "more"
        body = json.dumps(problem(413, "body-too-large", "Request body too large",
                                  f"the request body has {got}; the limit is {self.max_body_bytes} bytes "
                                  "(PHEV_MAX_BODY_BYTES)", scope.get("path"))).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", PROBLEM_MEDIA_TYPE.encode()),
                                (b"content-length", str(len(body)).encode()), (b"connection", b"close")]})
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        t0 = time.perf_counter()
        status = [500]
        started = [False]
        limit = self.max_body_bytes

        async def send_wrapper(message):
            if message["type"] == "http.response.start":
                status[0] = message["status"]
                started[0] = True
            await send(message)

        try:
            length = None
            for k, v in scope.get("headers", ()):
                if k == b"content-length":
                    try:
                        length = int(v)
                    except ValueError:
                        length = None
            if length is not None and length > limit:
                status[0] = 413
                await self._reject(scope, send, length)
                return
            seen = [0]

            async def receive_wrapper():
                message = await receive()
                if message["type"] == "http.request":
                    seen[0] += len(message.get("body", b""))
                    if seen[0] > limit:
                        raise BodyTooLarge()
                return message

            try:
                await self.app(scope, receive_wrapper, send_wrapper)
            except BodyTooLarge:
                if not started[0]:
                    status[0] = 413
                    await self._reject(scope, send, None)
        finally:
            route = scope.get("route")
            path = getattr(route, "path", None) or ("unmatched" if status[0] == 404 else "other")
            method = scope.get("method", "")
            self.metrics.requests.labels(method, path, str(status[0])).inc()
            self.metrics.latency.labels(method, path).observe(time.perf_counter() - t0)
