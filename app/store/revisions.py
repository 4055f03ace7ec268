"""Revisions of a plan: the re-plans from the vehicle's progress."""

from __future__ import annotations

import json
import time
from typing import Any

from sqlalchemy import (
    func,
    select,
)

from app.store.base import StoreBase, StoreError
from app.store.tables import revisions


class RevisionStore(StoreBase):
    """The plan revisions of a :class:`app.store.Store`."""

    def add_revision(
        self, plan_id: str, request: dict[str, Any], revision: dict[str, Any]
    ) -> tuple[int, float]:
        """Store the next revision of a plan; returns its number (1, 2, ...) and time. Two
        writers racing for the same number: the loser retries with the next."""
        from sqlalchemy.exc import IntegrityError

        for _ in range(5):
            now = time.time()
            try:
                with self._tx() as db:
                    n = (
                        int(
                            db.execute(
                                select(func.coalesce(func.max(revisions.c.revision), 0)).where(
                                    revisions.c.plan_id == plan_id
                                )
                            ).scalar_one()
                        )
                        + 1
                    )
                    db.execute(
                        revisions.insert().values(
                            plan_id=plan_id,
                            revision=n,
                            created_at=now,
                            request_json=json.dumps(request),
                            revision_json=json.dumps(revision),
                        )
                    )
                return n, now
            except IntegrityError:
                continue
        raise StoreError(
            f"could not number a new revision of plan {plan_id!r} (too many concurrent writers)"
        )

    def list_revisions(self, plan_id: str) -> list[dict[str, Any]]:
        """Every revision of a plan, oldest first: ``revision``, ``created_at``, ``request`` and the
        revision's own fields."""
        with self._tx() as db:
            rows = db.execute(
                select(revisions)
                .where(revisions.c.plan_id == plan_id)
                .order_by(revisions.c.revision)
            ).all()
        return [
            {
                "revision": r.revision,
                "created_at": r.created_at,
                "request": json.loads(r.request_json),
                **json.loads(r.revision_json),
            }
            for r in rows
        ]

    def last_revision(self, plan_id: str) -> dict[str, Any] | None:
        with self._tx() as db:
            r = db.execute(
                select(revisions)
                .where(revisions.c.plan_id == plan_id)
                .order_by(revisions.c.revision.desc())
                .limit(1)
            ).first()
        return None if r is None else {"revision": r.revision, **json.loads(r.revision_json)}
