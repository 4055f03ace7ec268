"""How ``phev-planner serve`` runs uvicorn: connection limits and slow-client deadlines.

uvicorn bounds idle keep-alive connections (``timeout_keep_alive``) and the size of a request
head (h11's incomplete-event size), but nothing bounds how long a client may take to *send*
its request head: headers at one byte per 5 s held a connection for as long as the client
liked. :func:`protocol_class` adds that deadline to uvicorn's h11 protocol (a request head not
complete within ``PHEV_HEADER_TIMEOUT_S`` answers 408 and the connection closes), and words
uvicorn's own 400 for an unparsable or oversized head as problem+json like every other error.
The deadline for the *body* is the app's (``app/middleware.py``), so it also holds under any
other ASGI server.

Connections (issue #27): uvicorn's ``limit_concurrency`` counts *open connections* with the
running requests, so ~256 idle sockets made it answer a plain-text 503 to everything,
``/healthz`` included. It is not used. Instead the protocol keeps a table of the server's
connections (:class:`ConnectionTable`):

* one client address holds at most ``PHEV_MAX_CONNECTIONS_PER_CLIENT`` connections (trusted
  proxies, ``PHEV_FORWARDED_ALLOW_IPS``, are not limited); a connection beyond that is
  answered ``503 too-many-connections`` (problem+json, ``Retry-After``, the security headers)
  on its first request and closed, or closed after a short deadline if it sends nothing;
* the server holds at most ``PHEV_MAX_CONNECTIONS``; at the limit a new connection makes room
  by closing the connection idle the longest (refused ones first); with none idle it is
  answered ``503 overloaded``;
* the liveness and readiness probes (``/healthz``, ``/readyz``) are answered on every
  connection, refused or not, so an orchestrator never restarts a server that sheds load.

The running *requests* are bounded by the app (``PHEV_LIMIT_CONCURRENCY``, 503 ``overloaded``
from :class:`app.middleware.LimitsAndMetrics`, probes exempt).

The h11 protocol (pure Python) is used rather than httptools because h11 enforces the head
size limit; the service's time goes to CPU work in worker processes, not to HTTP parsing.
"""

from __future__ import annotations

import asyncio
import ipaddress
import json
import logging
import time
from typing import TYPE_CHECKING, Any

from uvicorn.protocols.http.h11_impl import H11Protocol

from app.problems import PROBLEM_MEDIA_TYPE, problem
from app.security import PROBE_PATHS
from app.settings import Settings

if TYPE_CHECKING:
    import asyncio

    from starlette.types import Message, Receive, Scope, Send


def _raw_problem(status: int, reason: str, slug: str, title: str, detail: str) -> bytes:
    body = json.dumps(problem(status, slug, title, detail)).encode()
    head = (
        f"HTTP/1.1 {status} {reason}\r\ncontent-type: {PROBLEM_MEDIA_TYPE}\r\n"
        f"content-length: {len(body)}\r\nconnection: close\r\nx-content-type-options: nosniff\r\n\r\n"
    )
    return head.encode("ascii") + body


#: How long a refused connection may take to send its request before it is just closed [s].
REFUSED_HEAD_TIMEOUT_S = 2.0


def _trusted_networks(forwarded_allow_ips: str) -> list[Any]:
    """The proxies of ``PHEV_FORWARDED_ALLOW_IPS`` as networks (``*`` trusts no one here: a
    per-client limit that exempts everyone would be none)."""
    nets = []
    for entry in forwarded_allow_ips.split(","):
        entry = entry.strip()
        if not entry or entry == "*":
            continue
        try:
            nets.append(ipaddress.ip_network(entry, strict=False))
        except ValueError:
            continue  # a unix socket path or a name: uvicorn's business, not a TCP peer
    return nets


class ConnectionTable:
    """The open connections of one server: per client address, and in total."""

    def __init__(self, max_connections: int, per_client: int, trusted: list[Any]) -> None:
        self.max_connections, self.per_client, self.trusted = max_connections, per_client, trusted
        self.by_client: dict[str, int] = {}
        self.open: set[GuardedH11Protocol] = set()
        self.evicted = 0
        self.refused = 0

    def exempt(self, host: str) -> bool:
        try:
            ip = ipaddress.ip_address(host)
        except ValueError:
            return False
        return any(ip in net for net in self.trusted)

    def evict_idle(self) -> bool:
        """Close the connection idle the longest (refused ones first); False if none is idle."""
        idle = [c for c in self.open if c.idle_since is not None and not c.transport.is_closing()]
        if not idle:
            return False
        oldest = min(idle, key=lambda c: (c.refusal is None, c.idle_since))
        oldest.transport.close()
        self.evicted += 1
        return True


def _refusing(app: Any, slug: str, detail: str) -> Any:
    """An ASGI app that answers probes and marks every other request refused (the middleware
    answers it 503 with the security headers); the connection closes after the response."""

    async def refuse(scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            return await app(scope, receive, send)

        async def closing_send(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = [
                    (k, v) for k, v in message.get("headers", []) if k.lower() != b"connection"
                ]
                message = dict(message, headers=[*headers, (b"connection", b"close")])
            await send(message)

        if scope.get("path") not in PROBE_PATHS:
            scope.setdefault("state", {})["refused"] = (slug, detail)
        return await app(scope, receive, closing_send)

    return refuse


class GuardedH11Protocol(H11Protocol):
    """uvicorn's h11 protocol with a deadline on each request head and the connection table
    (see the module docstring)."""

    head_timeout_s: float = 10.0
    max_head_bytes: int = 65536
    table: ConnectionTable = ConnectionTable(1000, 32, [])
    _head_timer: asyncio.TimerHandle | None = None
    _head_cycle: Any = None
    _head_bytes: int = 0
    _client_host: str | None = None
    #: when the connection became idle (monotonic s; None while a request arrives or runs)
    idle_since: float | None = None
    #: (problem slug, detail) when the connection was refused for overload
    refusal: tuple[str, str] | None = None

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self.idle_since = time.monotonic()
        self._admit_connection()
        self._arm_head_deadline()

    def _admit_connection(self) -> None:
        tab = self.table
        host = self.client[0] if self.client else ""
        n = tab.by_client.get(host, 0)
        if tab.per_client and n >= tab.per_client and not tab.exempt(host):
            self.refusal = (
                "too-many-connections",
                f"this client address has {n} connections open, the most one address may hold "
                f"(PHEV_MAX_CONNECTIONS_PER_CLIENT); close idle connections or reuse one "
                "(keep-alive), and retry after the time in Retry-After",
            )
        else:
            tab.by_client[host] = n + 1
            self._client_host = host
        if len(tab.open) >= tab.max_connections and not tab.evict_idle() and self.refusal is None:
            self.refusal = (
                "overloaded",
                f"the server holds {len(tab.open)} connections, all busy (PHEV_MAX_CONNECTIONS); "
                "retry after the time in Retry-After",
            )
        tab.open.add(self)
        if self.refusal is not None:
            tab.refused += 1
            self.app = _refusing(self.app, *self.refusal)

    def _arm_head_deadline(self) -> None:
        self._disarm_head_deadline()
        self._head_cycle = self.cycle
        self._head_bytes = 0
        timeout_s = self.head_timeout_s
        if self.refusal is not None:
            timeout_s = min(timeout_s, REFUSED_HEAD_TIMEOUT_S)
        self._head_timer = self.loop.call_later(timeout_s, self._head_timed_out)

    def _disarm_head_deadline(self) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None

    def _head_timed_out(self) -> None:
        self._head_timer = None
        busy = (
            self.cycle is not None and not self.cycle.response_complete
        )  # a request being answered
        if self.transport.is_closing() or busy or self.cycle is not self._head_cycle:
            return
        if self._head_bytes == 0:  # an idle connection: nothing to answer, just close it
            self.transport.close()
            return
        self.logger.warning(
            "request head not complete within %.1f s: connection closed", self.head_timeout_s
        )
        self.transport.write(
            _raw_problem(
                408,
                "Request Timeout",
                "request-timeout",
                "Request head too slow",
                f"the request line and headers did not arrive within {self.head_timeout_s:g} s "
                "(PHEV_HEADER_TIMEOUT_S)",
            )
        )
        self.transport.close()

    def data_received(self, data: bytes) -> None:
        self._head_bytes += len(data)
        self.idle_since = None
        super().data_received(data)
        if self._head_timer is not None and self.cycle is not self._head_cycle:
            self._disarm_head_deadline()  # a new request's head is complete

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing():
            self.idle_since = time.monotonic()
            self._arm_head_deadline()  # the next request on this connection gets its own deadline

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm_head_deadline()
        tab = self.table
        tab.open.discard(self)
        if self._client_host is not None:
            left = tab.by_client.get(self._client_host, 1) - 1
            if left > 0:
                tab.by_client[self._client_host] = left
            else:
                tab.by_client.pop(self._client_host, None)
            self._client_host = None
        super().connection_lost(exc)

    def send_400_response(self, msg: str) -> None:
        self._disarm_head_deadline()
        self.transport.write(
            _raw_problem(
                400,
                "Bad Request",
                "malformed-request",
                "Malformed HTTP request",
                "the request is not valid HTTP/1.1, or its request line and headers are over "
                f"{self.max_head_bytes} bytes (PHEV_MAX_HEADER_BYTES); send long inputs in a POST body",
            )
        )
        self.transport.close()


def protocol_class(settings: Settings) -> type[GuardedH11Protocol]:
    """The protocol class for ``uvicorn.run(http=...)`` with the deadlines and connection limits
    of ``settings`` (one connection table per class: per server)."""
    table = ConnectionTable(
        settings.max_connections,
        settings.max_connections_per_client,
        _trusted_networks(settings.forwarded_allow_ips),
    )
    return type(
        "GuardedH11Protocol",
        (GuardedH11Protocol,),
        {
            "head_timeout_s": settings.header_timeout_s,
            "max_head_bytes": settings.max_header_bytes,
            "table": table,
        },
    )


#: File descriptors kept free for the store, the worker pipes, logs and the listening socket.
SPARE_FDS = 256


def fit_to_fd_limit(max_connections: int) -> int:
    """``max_connections``, raising this process's open-file limit toward its hard limit when the
    soft one is too low (a server out of descriptors cannot accept a probe), else lowered to
    what the limit allows (with a warning)."""
    try:
        import resource
    except ImportError:  # not on POSIX
        return max_connections
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    need = max_connections + SPARE_FDS
    if soft != resource.RLIM_INFINITY and soft < need:
        target = need if hard == resource.RLIM_INFINITY else min(need, hard)
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
            soft = target
        except (ValueError, OSError):
            pass
        if soft < need:
            fitted = max(16, soft - SPARE_FDS)
            logging.getLogger("phev_planner.api").warning(
                "PHEV_MAX_CONNECTIONS %d lowered to %d: the open-file limit is %d (ulimit -n)",
                max_connections,
                fitted,
                soft,
            )
            return fitted
    return max_connections


def uvicorn_options(settings: Settings) -> dict[str, Any]:
    """Keyword arguments of ``uvicorn.run`` for ``settings`` (docs/API.md, "Slow clients")."""
    fitted = fit_to_fd_limit(settings.max_connections)
    if fitted != settings.max_connections:
        settings = settings.model_copy(update={"max_connections": fitted})
    return {
        "host": settings.host,
        "port": settings.port,
        "http": protocol_class(settings),
        "timeout_keep_alive": settings.keep_alive_timeout_s,
        # not uvicorn's limit_concurrency: it counts idle connections and answers plain text
        # (see the module docstring); the connection table and the app bound them instead
        "limit_concurrency": None,
        "h11_max_incomplete_event_size": settings.max_header_bytes,
        "backlog": settings.backlog,
        "timeout_graceful_shutdown": 5,
        "proxy_headers": bool(settings.forwarded_allow_ips),
        "forwarded_allow_ips": settings.forwarded_allow_ips,
        "server_header": False,
    }
