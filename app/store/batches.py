"""Batch jobs in the store (``POST /v1/batches``, :mod:`app.services.fleet_batch`).

A batch is a row of ``jobs`` (kind ``batch``: plan replicas never claim it) whose request is
the batch, plus one row of ``batch_rows`` per finished trip. The server that accepted the
batch owns it and renews its lease while its trips run; a batch is never retried as a whole
(it is created at its last attempt), so when its server dies the usual lease rule
(:meth:`app.store.Store.recover_expired`) fails it as interrupted, with the rows done so far
kept readable.

The functions take the :class:`~app.store.Store` and use its short transactions, so they are
safe across threads and replicas like the store's own methods.
"""

from __future__ import annotations

import json
import time
from typing import TYPE_CHECKING, Any

from sqlalchemy import and_, delete, func, select, update

from app.store.jobs import failed_values
from app.store.tables import batch_rows, jobs

if TYPE_CHECKING:
    from sqlalchemy import ColumnElement

    from app.store import Store

__all__ = [
    "KIND",
    "add_rows",
    "create_batch",
    "fail_batch",
    "finish_batch",
    "get_batch",
    "list_rows",
    "purge_batches_before",
    "release_batch",
    "renew_batch",
]

KIND = "batch"
_UNFINISHED = ("queued", "running")


def create_batch(
    store: Store,
    batch_id: str,
    request: dict[str, Any],
    *,
    owner: str,
    lease_s: float,
    attempts: int,
    api_key_id: str | None = None,
) -> None:
    """A new batch job owned by ``owner`` (leased), at attempt ``attempts``: the job
    machinery's ``PHEV_JOB_MAX_ATTEMPTS``, so a lost lease fails it instead of queueing it."""
    now = time.time()
    with store._tx() as db:
        db.execute(
            jobs.insert().values(
                id=batch_id,
                kind=KIND,
                status="running",
                stage=f"0 of {len(request.get('trips', []))} trips",
                progress=0.0,
                created_at=now,
                updated_at=now,
                request_json=json.dumps(request),
                owner=owner,
                api_key_id=api_key_id,
                lease_expires_at=now + lease_s,
                attempts=attempts,
            )
        )


def _live(batch_id: str) -> ColumnElement[bool]:
    return and_(jobs.c.id == batch_id, jobs.c.kind == KIND, jobs.c.status.in_(_UNFINISHED))


def add_rows(
    store: Store, batch_id: str, rows: list[dict[str, Any]], done: int, total: int, lease_s: float
) -> bool:
    """Store finished trips' rows and the batch's progress (and renew its lease), atomically.
    False (nothing stored) when the batch is no longer running (failed as interrupted)."""
    now = time.time()
    with store._tx() as db:
        cur = db.execute(
            update(jobs)
            .where(_live(batch_id))
            .values(
                status="running",
                stage=f"{done} of {total} trips",
                progress=done / total if total else 1.0,
                updated_at=now,
                lease_expires_at=now + lease_s,
            )
        )
        if cur.rowcount == 0:
            return False
        if rows:
            db.execute(
                batch_rows.insert(),
                [
                    {
                        "batch_id": batch_id,
                        "idx": int(r["index"]),
                        "status": r["status"],
                        "row_json": json.dumps(r),
                    }
                    for r in rows
                ],
            )
    return True


def renew_batch(store: Store, batch_id: str, lease_s: float) -> bool:
    with store._tx() as db:
        cur = db.execute(
            update(jobs).where(_live(batch_id)).values(lease_expires_at=time.time() + lease_s)
        )
    return cur.rowcount > 0


def release_batch(store: Store, batch_id: str) -> bool:
    """Give the batch up now (its server is stopping): the lease expires at once."""
    with store._tx() as db:
        cur = db.execute(update(jobs).where(_live(batch_id)).values(lease_expires_at=0.0))
    return cur.rowcount > 0


def finish_batch(store: Store, batch_id: str, total: int) -> bool:
    with store._tx() as db:
        cur = db.execute(
            update(jobs)
            .where(_live(batch_id))
            .values(
                status="succeeded",
                stage=f"{total} of {total} trips",
                progress=1.0,
                updated_at=time.time(),
                owner=None,
                lease_expires_at=None,
            )
        )
    return cur.rowcount > 0


def fail_batch(store: Store, batch_id: str, problem: dict[str, Any]) -> bool:
    with store._tx() as db:
        cur = db.execute(update(jobs).where(_live(batch_id)).values(**failed_values(problem)))
    return cur.rowcount > 0


def get_batch(store: Store, batch_id: str, api_key_id: str | None = None) -> dict[str, Any] | None:
    """The batch job with its row counts (``done``, ``errors``), or None (unknown, not a
    batch, or with API keys another key's)."""
    job = store.get_job(batch_id, api_key_id)
    if job is None or job["kind"] != KIND:
        return None
    with store._tx() as db:
        counts: dict[str, int] = dict(
            db.execute(
                select(batch_rows.c.status, func.count())
                .where(batch_rows.c.batch_id == batch_id)
                .group_by(batch_rows.c.status)
            ).all()
        )
    job["done"] = int(sum(counts.values()))
    job["errors"] = int(counts.get("error", 0))
    job["trips"] = len(job["request"].get("trips", []))
    return job


def list_rows(
    store: Store, batch_id: str, after: int = -1, limit: int | None = None
) -> list[dict[str, Any]]:
    """Rows of trips with an index above ``after``, in index order (at most ``limit``)."""
    q = (
        select(batch_rows.c.row_json)
        .where(batch_rows.c.batch_id == batch_id, batch_rows.c.idx > after)
        .order_by(batch_rows.c.idx)
    )
    if limit is not None:
        q = q.limit(limit)
    with store._tx() as db:
        return [json.loads(r[0]) for r in db.execute(q).all()]


def purge_batches_before(store: Store, created_before: float) -> int:
    """Delete finished batches created before ``created_before`` (their rows and job)."""
    old = select(jobs.c.id).where(
        jobs.c.kind == KIND,
        jobs.c.created_at < created_before,
        jobs.c.status.not_in(_UNFINISHED),
    )
    with store._tx() as db:
        ids = [r[0] for r in db.execute(old).all()]
        if ids:
            db.execute(delete(batch_rows).where(batch_rows.c.batch_id.in_(ids)))
            db.execute(delete(jobs).where(jobs.c.id.in_(ids)))
    return len(ids)
