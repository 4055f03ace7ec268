"""Jobs: a queue with leases (see :mod:`app.store` for the rule on expired leases)."""

from __future__ import annotations

import json
import time
from typing import TYPE_CHECKING, Any

from sqlalchemy import (
    and_,
    delete,
    func,
    or_,
    select,
    update,
)

from app.store.base import UNFINISHED, StoreBase
from app.store.plans import _plan_row
from app.store.tables import jobs, plans

if TYPE_CHECKING:
    from sqlalchemy import ColumnElement

RESTART_REASON = "the server running this job stopped before it finished; submit the plan again"


def interrupted_problem(reason: str = RESTART_REASON) -> dict[str, Any]:
    """The problem a job reads as when its server stopped and no attempt is left."""
    return {
        "type": "urn:phev-planner:problem:job-interrupted",
        "title": "Job interrupted",
        "status": 503,
        "detail": reason,
    }


def failed_values(problem: dict[str, Any], now: float | None = None) -> dict[str, Any]:
    """The columns of a job that ends failed with ``problem``: its lease and owner released."""
    return {
        "status": "failed",
        "updated_at": time.time() if now is None else now,
        "error_json": json.dumps(problem),
        "owner": None,
        "lease_expires_at": None,
    }


class JobStore(StoreBase):
    """The jobs and their leases of a :class:`app.store.Store`."""

    def create_job(
        self,
        job_id: str,
        kind: str,
        request: dict[str, Any],
        *,
        owner: str | None = None,
        lease_s: float = 30.0,
        api_key_id: str | None = None,
    ) -> None:
        """A new job: claimed by ``owner`` at once (attempt 1, leased), or queued for any replica.
        ``api_key_id``: the API key that asked for it (its plan is stored with the same id)."""
        now = time.time()
        with self._tx() as db:
            db.execute(
                jobs.insert().values(
                    id=job_id,
                    kind=kind,
                    status="queued",
                    stage="queued",
                    progress=0.0,
                    created_at=now,
                    updated_at=now,
                    request_json=json.dumps(request),
                    owner=owner,
                    api_key_id=api_key_id,
                    lease_expires_at=None if owner is None else now + lease_s,
                    attempts=0 if owner is None else 1,
                )
            )

    def _fence(self, job_id: str, attempt: int | None) -> ColumnElement[bool]:
        cond = and_(jobs.c.id == job_id, jobs.c.status.in_(UNFINISHED))
        return cond if attempt is None else and_(cond, jobs.c.attempts == attempt)

    def job_progress(
        self,
        job_id: str,
        stage: str,
        progress: float,
        attempt: int | None = None,
        worker: str | None = None,
    ) -> bool:
        values: dict[str, Any] = {
            "status": "running",
            "stage": stage[:200],
            "progress": float(progress),
            "updated_at": time.time(),
        }
        if worker is not None:
            values["worker"] = worker[:200]
        with self._tx() as db:
            cur = db.execute(
                update(jobs)
                .where(self._fence(job_id, attempt), jobs.c.owner.is_not(None))
                .values(**values)
            )
        return cur.rowcount > 0

    def finish_job(
        self, job_id: str, request: dict[str, Any], plan: dict[str, Any], attempt: int | None = None
    ) -> bool:
        """Store the plan (same id as the job) and mark the job succeeded, atomically. False (and
        nothing stored) if the job is no longer this attempt's: failed, or retried elsewhere."""
        now = time.time()
        with self._tx() as db:
            cur = db.execute(
                update(jobs)
                .where(self._fence(job_id, attempt))
                .values(
                    status="succeeded",
                    stage="done",
                    progress=1.0,
                    updated_at=now,
                    plan_id=job_id,
                    owner=None,
                    lease_expires_at=None,
                )
            )
            if cur.rowcount == 0:
                return False
            key = db.execute(
                select(jobs.c.api_key_id).where(jobs.c.id == job_id)
            ).scalar_one_or_none()
            db.execute(delete(plans).where(plans.c.id == job_id))
            db.execute(plans.insert().values(**_plan_row(job_id, now, request, plan, key)))
        return True

    def fail_job(self, job_id: str, problem: dict[str, Any], attempt: int | None = None) -> bool:
        with self._tx() as db:
            cur = db.execute(
                update(jobs).where(self._fence(job_id, attempt)).values(**failed_values(problem))
            )
        return cur.rowcount > 0

    def get_job(self, job_id: str, api_key_id: str | None = None) -> dict[str, Any] | None:
        """The job, or None; with ``api_key_id`` only a job that key made (else None)."""
        with self._tx() as db:
            row = db.execute(select(jobs).where(jobs.c.id == job_id)).mappings().first()
        if row is None or (api_key_id is not None and row["api_key_id"] != api_key_id):
            return None
        job = dict(row)
        job["request"] = json.loads(job.pop("request_json"))
        err = job.pop("error_json")
        job["error"] = json.loads(err) if err else None
        return job

    def job_request(self, job_id: str) -> dict[str, Any] | None:
        with self._tx() as db:
            raw = db.execute(
                select(jobs.c.request_json).where(jobs.c.id == job_id)
            ).scalar_one_or_none()
        return None if raw is None else json.loads(raw)

    def job_counts(self) -> dict[str, int]:
        with self._tx() as db:
            rows = db.execute(select(jobs.c.status, func.count()).group_by(jobs.c.status)).all()
        return {r[0]: int(r[1]) for r in rows}

    # ---- leases ------------------------------------------------------------------------
    def renew_leases(self, owner: str, lease_s: float, job_ids: list[str] | None = None) -> int:
        """The owner's heartbeat: extend the lease of its unfinished jobs (or of ``job_ids``)."""
        cond = and_(jobs.c.owner == owner, jobs.c.status.in_(UNFINISHED))
        if job_ids is not None:
            if not job_ids:
                return 0
            cond = and_(cond, jobs.c.id.in_(job_ids))
        with self._tx() as db:
            return int(
                db.execute(
                    update(jobs).where(cond).values(lease_expires_at=time.time() + lease_s)
                ).rowcount
            )

    def release_jobs(self, owner: str, job_ids: list[str] | None = None) -> int:
        """Give up the owner's claims now (a server stopping): their leases expire at once, and
        the next :meth:`recover_expired` (here or on another replica) applies the usual rule."""
        cond = and_(jobs.c.owner == owner, jobs.c.status.in_(UNFINISHED))
        if job_ids is not None:
            cond = and_(cond, jobs.c.id.in_(job_ids))
        with self._tx() as db:
            return int(db.execute(update(jobs).where(cond).values(lease_expires_at=0.0)).rowcount)

    def recover_expired(
        self, max_attempts: int, reason: str = RESTART_REASON, now: float | None = None
    ) -> tuple[int, int]:
        """Jobs whose owner's lease expired: back to the queue if they have attempts left, else
        failed as interrupted. Returns (requeued, interrupted). Safe to run on every replica at
        once: each row changes under its own row lock and the WHERE is re-checked."""
        now = time.time() if now is None else now
        expired = and_(
            jobs.c.status.in_(UNFINISHED),
            jobs.c.owner.is_not(None),
            or_(jobs.c.lease_expires_at.is_(None), jobs.c.lease_expires_at < now),
        )
        with self._tx() as db:
            requeued = db.execute(
                update(jobs)
                .where(expired, jobs.c.attempts < max_attempts)
                .values(
                    status="queued",
                    stage="queued",
                    progress=0.0,
                    owner=None,
                    lease_expires_at=None,
                    worker=None,
                    updated_at=now,
                )
            ).rowcount
            failed = db.execute(
                update(jobs)
                .where(expired)
                .values(**failed_values(interrupted_problem(reason), now))
            ).rowcount
        return int(requeued), int(failed)

    def claim_jobs(
        self, owner: str, limit: int, lease_s: float, kind: str = "plan"
    ) -> list[tuple[str, dict[str, Any], int]]:
        """Claim up to ``limit`` queued jobs, oldest first: [(job id, request, attempt)].

        On PostgreSQL the candidates are locked with ``FOR UPDATE SKIP LOCKED``, so replicas
        claiming at the same moment take different jobs and never wait on each other; SQLite
        runs the one statement under its database write lock.
        """
        if limit <= 0:
            return []
        now = time.time()
        candidates = (
            select(jobs.c.id)
            .where(jobs.c.status == "queued", jobs.c.owner.is_(None), jobs.c.kind == kind)
            .order_by(jobs.c.created_at)
            .limit(limit)
            .with_for_update(skip_locked=True)
        )
        stmt = (
            update(jobs)
            .where(
                jobs.c.id.in_(candidates.scalar_subquery()),
                jobs.c.status == "queued",
                jobs.c.owner.is_(None),
            )
            .values(
                owner=owner,
                lease_expires_at=now + lease_s,
                attempts=jobs.c.attempts + 1,
                updated_at=now,
            )
            .returning(jobs.c.id, jobs.c.request_json, jobs.c.attempts)
        )
        with self._tx() as db:
            rows = db.execute(stmt).all()
        return [(r.id, json.loads(r.request_json), int(r.attempts)) for r in rows]
