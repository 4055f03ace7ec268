"""HTTP caching of resources that never change once created (RFC 9110 §8.8.3, §13.1.2;
RFC 9111 §5.2.2): a stored plan, its GeoJSON, traces, report and charts; a region's roads.

The entity tag is a hash of what identifies the representation (the plan id, the resource,
its query variant) and of the code that renders it (:data:`RENDER_VERSION`), so an upgrade
that changes a report changes its tag. ``If-None-Match`` with a matching tag (or ``*``)
answers ``304 Not Modified`` with the tag and the cache headers, and no body.
"""

from __future__ import annotations

import hashlib

from fastapi import Request, Response

#: bump when a stored resource's rendering changes (report layout, CSV columns, links)
RENDER_VERSION = "2"
#: stored data: the same bytes forever (a new version changes the tag, not the data)
IMMUTABLE = "public, max-age=86400, immutable"
#: rendered pages and charts: revalidate after an hour (a newer release may draw them better)
RENDERED = "public, max-age=3600"


def etag(*parts: object) -> str:
    """A strong entity tag over ``parts`` and :data:`RENDER_VERSION`."""
    h = hashlib.sha256("\x1f".join(map(str, ("phev-planner", RENDER_VERSION, *parts))).encode())
    return f'"{h.hexdigest()[:32]}"'


def matches(request: Request, tag: str) -> bool:
    """Whether ``If-None-Match`` names ``tag`` (weak comparison, RFC 9110 §13.1.2)."""
    header = request.headers.get("if-none-match")
    if not header:
        return False
    if header.strip() == "*":
        return True
    bare = tag.removeprefix("W/")
    return any(t.strip().removeprefix("W/") == bare for t in header.split(","))


def cache_headers(tag: str, cache_control: str, vary: str | None = None) -> dict[str, str]:
    headers = {"ETag": tag, "Cache-Control": cache_control}
    if vary:
        headers["Vary"] = vary
    return headers


def not_modified(tag: str, cache_control: str, vary: str | None = None) -> Response:
    return Response(status_code=304, headers=cache_headers(tag, cache_control, vary))
