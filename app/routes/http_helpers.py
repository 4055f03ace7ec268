"""HTTP helpers of the plan routes (issue #22 item 5): ISO timestamps, the links of a plan, the
opaque keyset cursor of the plan listing, and ``Accept`` parsing (CSV or JSON)."""

from __future__ import annotations

import base64
import binascii
import datetime as dt
from typing import Any

from app.problems import ApiProblem

__all__ = ["encode_cursor", "iso", "parse_cursor", "plan_links", "wants_csv"]


def iso(ts: float | None) -> str | None:
    """Seconds since the epoch -> ISO 8601 in UTC with milliseconds (``...Z``)."""
    if ts is None:
        return None
    return (
        dt.datetime.fromtimestamp(ts, dt.UTC)
        .isoformat(timespec="milliseconds")
        .replace("+00:00", "Z")
    )


def plan_links(
    plan_id: str, strategies: list[str] | tuple[str, ...] = (), eco: bool = False
) -> dict[str, Any]:
    base = f"/v1/plans/{plan_id}"
    traces = {s: f"{base}/trace.csv?strategy={s}" for s in strategies}
    links: dict[str, Any] = {
        "self": base,
        "plan": base,
        "report": f"{base}/report",
        "route": f"{base}/route.geojson",
        "route_geojson": f"{base}/route.geojson",
        "job": f"/v1/jobs/{plan_id}",
        "progress": f"{base}/progress",
        "revisions": f"{base}/revisions",
    }
    if traces:
        links["trace"] = next(iter(traces.values()))
        links["traces"] = traces
    if eco:  # the eco velocity at 1 Hz
        links["eco_trace"] = f"{base}/trace.csv?strategy=eco"
    return links


def encode_cursor(created_at: float, plan_id: str) -> str:
    return base64.urlsafe_b64encode(f"{created_at!r}|{plan_id}".encode()).decode().rstrip("=")


def parse_cursor(cursor: str) -> tuple[float, str]:
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)).decode()
        ts, pid = raw.split("|", 1)
        return float(ts), pid
    except (ValueError, binascii.Error, UnicodeDecodeError):
        msg = "not a cursor from this listing; use the `next` link of a previous page, or omit it"
        raise ApiProblem(
            422,
            "validation-error",
            "Invalid request",
            f"cursor: {msg}",
            errors=[{"field": "cursor", "in": "query", "message": msg, "type": "cursor"}],
        ) from None


def wants_csv(accept: str | None) -> bool:
    """``Accept`` prefers text/csv over JSON (q-values honoured; no header: JSON)."""
    if not accept:
        return False
    best: dict[str, float] = {}
    for part in accept.split(","):
        fields = [f.strip() for f in part.split(";")]
        media, q = fields[0].lower(), 1.0
        for f in fields[1:]:
            if f.startswith("q="):
                try:
                    q = float(f[2:])
                except ValueError:
                    q = 0.0
        best[media] = max(q, best.get(media, 0.0))
    csv_q = best.get("text/csv", 0.0)
    json_q = max(
        best.get("application/json", 0.0),
        best.get("*/*", 0.0) * 0.999,
        best.get("application/*", 0.0),
    )
    return csv_q > 0 and csv_q >= json_q
