"""The store's tables in SQLAlchemy Core: the schema the migrations build, one definition for
SQLite and PostgreSQL.

Documents (requests, problems) are JSON text; a plan is packed (``app/store/packing.py``,
lossless: it reads back the same on either database). Times are seconds since the Unix epoch (``time.time()`` of the writer).
"""

from __future__ import annotations

from sqlalchemy import Column, Float, Index, Integer, LargeBinary, MetaData, String, Table, Text

metadata = MetaData()

plans = Table(
    "plans",
    metadata,
    Column("id", String(64), primary_key=True),
    Column("created_at", Float, nullable=False),
    Column("request_json", Text, nullable=False),
    Column("plan_json", Text, nullable=False),
    Column("api_key_id", String(64)),  # the API key that made it (NULL: no keys configured)
    Column("size_bytes", Integer),  # the stored request and plan [bytes] (retention)
    # the plan, packed (app/store/packing.py; plan_json is then ""; rows before revision 0008 keep
    # plan_json and no plan_z); the trip's distance and duration for the listing
    Column("plan_z", LargeBinary),
    Column("distance_m", Float),
    Column("duration_s", Float),
    Index("ix_plans_created", "created_at"),
    Index("ix_plans_owner_created", "api_key_id", "created_at"),
)

# plans removed by retention: their ids answer 410 with the reason (kept PURGED_KEEP_S)
purged_plans = Table(
    "purged_plans",
    metadata,
    Column("id", String(64), primary_key=True),
    Column("purged_at", Float, nullable=False),
    Column("reason", String(500), nullable=False),
    Column("api_key_id", String(64)),
    Index("ix_purged_plans_purged_at", "purged_at"),
)

jobs = Table(
    "jobs",
    metadata,
    Column("id", String(64), primary_key=True),
    Column("kind", String(32), nullable=False),
    # queued -> running -> succeeded | failed; a queued job with no owner waits to be claimed
    Column("status", String(16), nullable=False),
    Column("stage", String(200), nullable=False, server_default=""),
    Column("progress", Float, nullable=False, server_default="0"),
    Column("created_at", Float, nullable=False),
    Column("updated_at", Float, nullable=False),
    Column("request_json", Text, nullable=False),
    Column("error_json", Text),
    Column("plan_id", String(64)),
    # the server instance that runs the job, and until when its claim holds (renewed by its
    # heartbeat); an expired lease means the owner died: the job is retried or interrupted
    Column("owner", String(64)),
    Column("lease_expires_at", Float),
    Column("attempts", Integer, nullable=False, server_default="0"),
    Column("worker", String(200)),  # where the current attempt runs (pid@host or a Dask worker)
    Column("api_key_id", String(64)),  # the API key that made it (NULL: no keys configured)
    Index("ix_jobs_status_created", "status", "created_at"),
)

# user vehicle documents (POST /v1/vehicles): the document and its summary as JSON text
vehicles = Table(
    "vehicles",
    metadata,
    Column("id", String(64), primary_key=True),
    Column("created_at", Float, nullable=False),
    Column("name", String(200), nullable=False),
    Column("document_json", Text, nullable=False),
    Column("summary_json", Text, nullable=False),
    Column("api_key_id", String(64)),  # the API key that stored it (NULL: no keys configured)
    Index("ix_vehicles_owner_created", "api_key_id", "created_at"),
)

# re-plans of a plan from the vehicle's progress (POST /v1/plans/{id}/progress), 1, 2, ...
revisions = Table(
    "revisions",
    metadata,
    Column("plan_id", String(64), primary_key=True),
    Column("revision", Integer, primary_key=True),
    Column("created_at", Float, nullable=False),
    Column("request_json", Text, nullable=False),
    Column("revision_json", Text, nullable=False),  # compact from revision 0009 on
    Index("ix_revisions_created", "created_at"),  # revision retention
)

# per-trip rows of a batch job (POST /v1/batches; app/store/batches.py): the trip's index in
# the request, ok/error, and the row as JSON text
batch_rows = Table(
    "batch_rows",
    metadata,
    Column("batch_id", String(64), primary_key=True),
    Column("idx", Integer, primary_key=True, autoincrement=False),
    Column("status", String(16), nullable=False),
    Column("row_json", Text, nullable=False),
)
