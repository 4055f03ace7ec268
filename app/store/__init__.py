"""The store of plans and jobs: one interface, SQLite (default) or PostgreSQL, via SQLAlchemy Core.

``Store(path)`` opens an SQLite file (``PHEV_STORE_PATH``, one file a user can back up);
``Store("postgresql://…")`` a PostgreSQL database (``PHEV_DATABASE_URL``) that several API
replicas share. The schema is versioned by Alembic (:mod:`app.store.migrations`) and upgraded
when a store opens, under a lock so replicas starting together migrate once.

Jobs are a queue with leases. A job is owned by the server instance that runs it and holds a
lease that the owner's heartbeat renews (:meth:`Store.renew_leases`). When an owner dies its
leases expire; any replica then applies one rule (:meth:`Store.recover_expired`): a job with
attempts left goes back to the queue, where a replica claims it with a row lock
(``SELECT … FOR UPDATE SKIP LOCKED`` on PostgreSQL; SQLite serialises writers), otherwise it
fails as interrupted. Workers write progress and results with the attempt they run, so a late
answer from a superseded attempt is ignored: a job is retried or interrupted, never both, and
never lost.

Every call opens its own short transaction from the engine's pool, so the store is safe
across threads, worker processes and replicas.
"""

from __future__ import annotations

from app.store.base import MIGRATIONS, UNFINISHED, StoreBase, StoreError, database_url, new_id
from app.store.jobs import RESTART_REASON, JobStore, interrupted_problem
from app.store.plans import PURGED_KEEP_S, PlanStore
from app.store.revisions import RevisionStore
from app.store.tables import metadata
from app.store.vehicles import VehicleStore

__all__ = [
    "MIGRATIONS",
    "PURGED_KEEP_S",
    "RESTART_REASON",
    "UNFINISHED",
    "Store",
    "StoreError",
    "database_url",
    "interrupted_problem",
    "metadata",
    "new_id",
]


class Store(PlanStore, JobStore, RevisionStore, VehicleStore, StoreBase):
    """Plans, jobs, revisions and user vehicles in SQLite or PostgreSQL (see the module
    docstring). One mixin per resource (app/store/<resource>.py); the connection, migration and
    transactions are :class:`app.store.base.StoreBase`'s."""
