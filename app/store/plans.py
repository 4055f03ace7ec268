"""Plans: save, read, list, count, delete, and retention (purge by age or by size)."""

from __future__ import annotations

import json
import time
from typing import Any

from sqlalchemy import (
    Connection,
    and_,
    cast,
    delete,
    func,
    or_,
    select,
)

from app.documents import stamp_plan, upgrade_plan
from app.store.base import UNFINISHED, StoreBase
from app.store.packing import pack_plan, unpack_plan
from app.store.tables import jobs, plans, purged_plans, revisions

#: How long the id of a plan removed by retention answers 410 (then 404) [s]: 90 days.
PURGED_KEEP_S = 90 * 86400.0


def _plan_row(
    plan_id: str,
    now: float,
    request: dict[str, Any],
    plan: dict[str, Any],
    api_key_id: str | None,
) -> dict[str, Any]:
    request_json = json.dumps(request)
    plan_z = pack_plan(stamp_plan(plan))  # the document's version (app.documents)
    trip = plan.get("trip") or {}
    return {
        "id": plan_id,
        "created_at": now,
        "request_json": request_json,
        "plan_json": "",  # the plan is in plan_z
        "plan_z": plan_z,
        "distance_m": _number(trip.get("distance_m")),
        "duration_s": _number(trip.get("duration_s")),
        "api_key_id": api_key_id,
        "size_bytes": len(request_json) + len(plan_z),
    }


def _number(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def _plan_doc(plan_json: str, plan_z: bytes | None) -> dict[str, Any]:
    """A stored plan in the current document version: compressed (revision 0008 on) or JSON
    text (rows from before), upgraded from the version it was stored in
    (:func:`app.documents.upgrade_plan`)."""
    doc = unpack_plan(bytes(plan_z)) if plan_z is not None else json.loads(plan_json)
    return upgrade_plan(doc)


class PlanStore(StoreBase):
    """The plans of a :class:`app.store.Store`."""

    def save_plan(
        self,
        plan_id: str,
        request: dict[str, Any],
        plan: dict[str, Any],
        api_key_id: str | None = None,
    ) -> float:
        now = time.time()
        with self._tx() as db:
            db.execute(delete(plans).where(plans.c.id == plan_id))
            db.execute(plans.insert().values(**_plan_row(plan_id, now, request, plan, api_key_id)))
        return now

    def get_plan(
        self, plan_id: str, api_key_id: str | None = None
    ) -> tuple[float, dict[str, Any]] | None:
        """The plan, or None; with ``api_key_id`` only a plan that key made (else None). The
        plan is in the current document version (``schema_version``, :mod:`app.documents`),
        whichever version stored it."""
        q = select(plans.c.created_at, plans.c.plan_json, plans.c.plan_z).where(
            plans.c.id == plan_id
        )
        if api_key_id is not None:
            q = q.where(plans.c.api_key_id == api_key_id)
        with self._tx() as db:
            row = db.execute(q).first()
        return None if row is None else (row.created_at, _plan_doc(row.plan_json, row.plan_z))

    def plan_created_at(self, plan_id: str, api_key_id: str | None = None) -> float | None:
        """When the plan was stored, or None (as :meth:`get_plan`, without reading the plan)."""
        q = select(plans.c.created_at).where(plans.c.id == plan_id)
        if api_key_id is not None:
            q = q.where(plans.c.api_key_id == api_key_id)
        with self._tx() as db:
            row = db.execute(q).first()
        return None if row is None else float(row.created_at)

    def _json_value(self, column: Any, *path: str) -> Any:
        """One value inside a JSON text column, in SQL: SQLite ``json_extract``, PostgreSQL
        ``#>>`` on the text cast to ``jsonb``."""
        if self.dialect == "postgresql":
            from sqlalchemy.dialects.postgresql import JSONB

            return cast(column, JSONB)[path].astext
        return func.json_extract(column, "$." + ".".join(path))

    def list_plans(
        self,
        limit: int,
        before: tuple[float, str] | None = None,
        region: str | None = None,
        api_key_id: str | None = None,
    ) -> list[dict[str, Any]]:
        """Plans newest first (``created_at``, then ``id``, descending), at most ``limit``,
        strictly after the ``before`` = ``(created_at, id)`` position (keyset paging), of one
        region or all. Each item: id, created_at, the request, and the trip's distance and
        duration (columns of their own since store revision 0008)."""
        query = select(
            plans.c.id,
            plans.c.created_at,
            plans.c.request_json,
            plans.c.distance_m,
            plans.c.duration_s,
        )
        if before is not None:
            query = query.where(
                or_(
                    plans.c.created_at < before[0],
                    and_(plans.c.created_at == before[0], plans.c.id < before[1]),
                )
            )
        if region is not None:
            query = query.where(self._json_value(plans.c.request_json, "region") == region)
        if api_key_id is not None:  # with API keys, a key lists only its own plans
            query = query.where(plans.c.api_key_id == api_key_id)
        query = query.order_by(plans.c.created_at.desc(), plans.c.id.desc()).limit(int(limit))
        with self._tx() as db:
            rows = db.execute(query).all()
        return [
            {
                "id": r.id,
                "created_at": r.created_at,
                "request": json.loads(r.request_json),
                "distance_m": r.distance_m,
                "duration_s": r.duration_s,
            }
            for r in rows
        ]

    def count_plans(self, api_key_id: str | None = None) -> int:
        """Stored plans (of one key)."""
        q = select(func.count()).select_from(plans)
        if api_key_id is not None:
            q = q.where(plans.c.api_key_id == api_key_id)
        with self._tx() as db:
            return int(db.execute(q).scalar_one())

    def plan_bytes(self) -> int:
        """The stored size of every plan (request and plan text) [bytes]."""
        with self._tx() as db:
            return int(
                db.execute(select(func.coalesce(func.sum(plans.c.size_bytes), 0))).scalar_one()
            )

    def purged(self, plan_id: str, api_key_id: str | None = None) -> tuple[float, str] | None:
        """(when, why) a plan was removed by retention, or None (with ``api_key_id``: only a
        plan of that key, so another key learns nothing)."""
        q = select(purged_plans.c.purged_at, purged_plans.c.reason).where(
            purged_plans.c.id == plan_id
        )
        if api_key_id is not None:
            q = q.where(purged_plans.c.api_key_id == api_key_id)
        with self._tx() as db:
            row = db.execute(q).first()
        return None if row is None else (float(row.purged_at), str(row.reason))

    def _purge_ids(self, db: Connection, rows: list[Any], reason: str, now: float) -> int:
        """Delete these plans (rows of id, api_key_id) with their revisions and finished jobs,
        and record each as purged with ``reason``."""
        n = 0
        for k in range(0, len(rows), 500):
            chunk = rows[k : k + 500]
            ids = [r.id for r in chunk]
            n += db.execute(delete(plans).where(plans.c.id.in_(ids))).rowcount
            db.execute(delete(revisions).where(revisions.c.plan_id.in_(ids)))
            db.execute(delete(jobs).where(jobs.c.id.in_(ids), jobs.c.status.notin_(UNFINISHED)))
            db.execute(delete(purged_plans).where(purged_plans.c.id.in_(ids)))
            db.execute(
                purged_plans.insert(),
                [
                    {
                        "id": r.id,
                        "purged_at": now,
                        "reason": reason[:500],
                        "api_key_id": r.api_key_id,
                    }
                    for r in chunk
                ],
            )
        return int(n)

    def purge_to_size(self, max_bytes: int, reason: str, keep_fraction: float = 0.9) -> int:
        """Remove the oldest plans while the plans take more than ``max_bytes``, down to
        ``keep_fraction`` of it (so the next few plans do not purge again at once). Returns the
        number of plans removed."""
        total = self.plan_bytes()
        if total <= max_bytes:
            return 0
        excess = total - int(max_bytes * keep_fraction)
        now = time.time()
        with self._tx() as db:
            picked, freed = [], 0
            q = select(plans.c.id, plans.c.api_key_id, plans.c.size_bytes).order_by(
                plans.c.created_at, plans.c.id
            )
            for r in db.execute(q.limit(100_000)):
                if freed >= excess:
                    break
                picked.append(r)
                freed += int(r.size_bytes or 0)
            return self._purge_ids(db, picked, reason, now)

    def delete_plan(self, plan_id: str, api_key_id: str | None = None) -> bool:
        """Delete a plan and its job; False if there was neither. A job still queued or running
        is not deleted (its worker would write the plan back): the caller says so. With
        ``api_key_id`` only that key's plan and job."""
        pc = [plans.c.id == plan_id] + (
            [plans.c.api_key_id == api_key_id] if api_key_id is not None else []
        )
        jc = [jobs.c.id == plan_id] + (
            [jobs.c.api_key_id == api_key_id] if api_key_id is not None else []
        )
        with self._tx() as db:
            n = db.execute(delete(plans).where(*pc)).rowcount
            if n:  # the plan's re-plans go with it (only when the plan was the caller's to delete)
                db.execute(delete(revisions).where(revisions.c.plan_id == plan_id))
            n += db.execute(delete(jobs).where(*jc, jobs.c.status.notin_(UNFINISHED))).rowcount
        return n > 0

    def purge_before(self, created_before: float, reason: str = "older than the retention") -> int:
        """Delete plans created before ``created_before`` [s since the epoch] (recorded as purged
        with ``reason``), finished jobs last updated before it, and purge records older than
        :data:`PURGED_KEEP_S`. Returns the number of plans deleted."""
        now = time.time()
        with self._tx() as db:
            rows = db.execute(
                select(plans.c.id, plans.c.api_key_id).where(plans.c.created_at < created_before)
            ).all()
            n = self._purge_ids(db, list(rows), reason, now)
            db.execute(
                delete(jobs).where(
                    jobs.c.updated_at < created_before, jobs.c.status.notin_(UNFINISHED)
                )
            )
            db.execute(delete(purged_plans).where(purged_plans.c.purged_at < now - PURGED_KEEP_S))
        return int(n)
