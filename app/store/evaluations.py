"""Evaluation jobs (``POST /v1/evaluations``, issue #24) in the store's ``jobs`` table, with no
table or column of their own (no migration).

A job of kind ``evaluation`` keeps one JSON document in ``request_json``: ``{"request": the
request as posted, "result": null}`` while it is queued or running, and the same document
with ``"result"`` set to the evaluation's JSON when it succeeded (written with the status, in
one fenced update, as :meth:`app.store.Store.finish_job` stores a plan). Progress, failures,
leases and attempts are the plan jobs' (:meth:`~app.store.Store.job_progress`,
:meth:`~app.store.Store.fail_job`, the runner's heartbeat). A result column of its own would
be a migration; then only these functions change.
"""

from __future__ import annotations

import json
import time
from typing import Any

from sqlalchemy import and_, delete, func, select, update

from app.store.tables import jobs

KIND = "evaluation"
UNFINISHED = ("queued", "running")


def create_evaluation_job(
    store: Any,
    job_id: str,
    request: dict[str, Any],
    *,
    owner: str | None,
    lease_s: float,
    api_key_id: str | None,
) -> None:
    """A new evaluation job, claimed by ``owner`` (attempt 1), or queued for any server
    (``owner=None``: :func:`app.services.evaluation.claim_jobs` takes it)."""
    store.create_job(
        job_id,
        KIND,
        {"request": request, "result": None},
        owner=owner,
        lease_s=lease_s,
        api_key_id=api_key_id,
    )


def finish_evaluation_job(
    store: Any,
    job_id: str,
    request: dict[str, Any],
    result: dict[str, Any],
    attempt: int | None,
) -> bool:
    """Mark the job succeeded with its result; False (nothing written) if the job is no longer
    this attempt's (failed meanwhile, or retried elsewhere)."""
    doc = json.dumps({"request": request, "result": result})
    with store._tx() as db:
        cur = db.execute(
            update(jobs)
            .where(store._fence(job_id, attempt), jobs.c.kind == KIND)
            .values(
                status="succeeded",
                stage="done",
                progress=1.0,
                updated_at=time.time(),
                request_json=doc,
                owner=None,
                lease_expires_at=None,
            )
        )
    return cur.rowcount > 0


def get_evaluation_job(
    store: Any, job_id: str, api_key_id: str | None = None
) -> dict[str, Any] | None:
    """The evaluation job (``request`` and ``result`` split out of the document), or None for
    an unknown id, a job of another kind, or (with ``api_key_id``) another key's job."""
    job = store.get_job(job_id, api_key_id)
    if job is None or job["kind"] != KIND:
        return None
    doc = job.pop("request") or {}
    job["request"] = doc.get("request")
    job["result"] = doc.get("result")
    return job


def count_unfinished_evaluations(store: Any, api_key_id: str | None) -> int:
    """Evaluation jobs queued or running (of one key; of everyone with ``None``)."""
    cond = and_(jobs.c.kind == KIND, jobs.c.status.in_(UNFINISHED))
    if api_key_id is not None:
        cond = and_(cond, jobs.c.api_key_id == api_key_id)
    with store._tx() as db:
        return int(db.execute(select(func.count()).select_from(jobs).where(cond)).scalar_one())


def count_evaluations(store: Any, api_key_id: str | None) -> int:
    """Evaluation jobs of every status (of one key; of everyone with ``None``)."""
    cond = jobs.c.kind == KIND
    if api_key_id is not None:
        cond = and_(cond, jobs.c.api_key_id == api_key_id)
    with store._tx() as db:
        return int(db.execute(select(func.count()).select_from(jobs).where(cond)).scalar_one())


def delete_evaluation_job(store: Any, job_id: str, api_key_id: str | None = None) -> bool:
    """Delete a finished evaluation job (with ``api_key_id`` only that key's); False if there
    is no such finished job (the caller tells an unfinished one from an unknown id)."""
    cond = and_(jobs.c.id == job_id, jobs.c.kind == KIND, jobs.c.status.notin_(UNFINISHED))
    if api_key_id is not None:
        cond = and_(cond, jobs.c.api_key_id == api_key_id)
    with store._tx() as db:
        return db.execute(delete(jobs).where(cond)).rowcount > 0
