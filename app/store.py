"""SQLite store of plans and jobs: one file a user can back up (``PHEV_STORE_PATH``).

Workers in other processes write job progress and results here too; each call opens its own
connection (WAL mode, a busy timeout), so the store is safe across threads and processes.
A job that was queued or running when the server stopped reads as failed after a restart,
with the reason, never silently gone.
"""

from __future__ import annotations

import json
import sqlite3
import time
import uuid
from contextlib import closing, contextmanager
from pathlib import Path
from typing import Any

SCHEMA = """
CREATE TABLE IF NOT EXISTS plans (
    id TEXT PRIMARY KEY,
    created_at REAL NOT NULL,
    request_json TEXT NOT NULL,
    plan_json TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    status TEXT NOT NULL,
    stage TEXT NOT NULL DEFAULT '',
    progress REAL NOT NULL DEFAULT 0,
    created_at REAL NOT NULL,
    updated_at REAL NOT NULL,
    request_json TEXT NOT NULL,
    error_json TEXT,
    plan_id TEXT
);
CREATE TABLE IF NOT EXISTS vehicles (
    id TEXT PRIMARY KEY,
    created_at REAL NOT NULL,
    name TEXT NOT NULL,
    document_json TEXT NOT NULL,
    summary_json TEXT NOT NULL
);
"""

UNFINISHED = ("queued", "running")
RESTART_REASON = "the server stopped before this job finished; submit the plan again"


def interrupted_problem(reason: str = RESTART_REASON) -> dict[str, Any]:
    """The problem a job reads as when the server stopped while it was queued or running."""
    return {"type": "urn:phev-planner:problem:job-interrupted", "title": "Job interrupted",
            "status": 503, "detail": reason}


def new_id() -> str:
    return uuid.uuid4().hex[:16]


class Store:
    """Plans and jobs in one SQLite file."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._db() as db:
            db.execute("PRAGMA journal_mode=WAL")
            db.executescript(SCHEMA)

    @contextmanager
    def _db(self):
        with closing(sqlite3.connect(self.path, timeout=30.0)) as db:
            db.execute("PRAGMA busy_timeout=30000")
            db.row_factory = sqlite3.Row
            with db:  # one transaction
                yield db

    # ---- plans -------------------------------------------------------------------------
    def save_plan(self, plan_id: str, request: dict[str, Any], plan: dict[str, Any]) -> float:
        now = time.time()
        with self._db() as db:
            db.execute("INSERT OR REPLACE INTO plans VALUES (?, ?, ?, ?)",
                       (plan_id, now, json.dumps(request), json.dumps(plan)))
        return now

    def get_plan(self, plan_id: str) -> tuple[float, dict[str, Any]] | None:
        with self._db() as db:
            row = db.execute("SELECT created_at, plan_json FROM plans WHERE id = ?", (plan_id,)).fetchone()
        return None if row is None else (row["created_at"], json.loads(row["plan_json"]))

    def count_plans(self) -> int:
        with self._db() as db:
            return int(db.execute("SELECT count(*) FROM plans").fetchone()[0])

    # ---- vehicles (user vehicle documents, POST /v1/vehicles) --------------------------
    def save_vehicle(self, vehicle_id: str, document: dict[str, Any], summary: dict[str, Any]) -> float:
        now = time.time()
        with self._db() as db:
            db.execute("INSERT INTO vehicles VALUES (?, ?, ?, ?, ?)",
                       (vehicle_id, now, str(document.get("name", "")), json.dumps(document), json.dumps(summary)))
        return now

    def get_vehicle(self, vehicle_id: str) -> tuple[float, dict[str, Any]] | None:
        """(created_at, document) of a stored vehicle, or None."""
        with self._db() as db:
            row = db.execute("SELECT created_at, document_json FROM vehicles WHERE id = ?", (vehicle_id,)).fetchone()
        return None if row is None else (row["created_at"], json.loads(row["document_json"]))

    def list_vehicles(self) -> list[dict[str, Any]]:
        """Summaries of the stored vehicles, oldest first."""
        with self._db() as db:
            rows = db.execute("SELECT summary_json FROM vehicles ORDER BY created_at, id").fetchall()
        return [json.loads(r["summary_json"]) for r in rows]

    def vehicle_ids(self) -> list[str]:
        with self._db() as db:
            return [r[0] for r in db.execute("SELECT id FROM vehicles ORDER BY created_at, id").fetchall()]

    def count_vehicles(self) -> int:
        with self._db() as db:
            return int(db.execute("SELECT count(*) FROM vehicles").fetchone()[0])

    def delete_vehicle(self, vehicle_id: str) -> bool:
        with self._db() as db:
            return db.execute("DELETE FROM vehicles WHERE id = ?", (vehicle_id,)).rowcount > 0

    # ---- jobs --------------------------------------------------------------------------
    def create_job(self, job_id: str, kind: str, request: dict[str, Any]) -> None:
        now = time.time()
        with self._db() as db:
            db.execute("INSERT INTO jobs (id, kind, status, stage, progress, created_at, updated_at, request_json)"
                       " VALUES (?, ?, 'queued', 'queued', 0, ?, ?, ?)", (job_id, kind, now, now, json.dumps(request)))

    def job_progress(self, job_id: str, stage: str, progress: float) -> None:
        with self._db() as db:
            db.execute("UPDATE jobs SET status = 'running', stage = ?, progress = ?, updated_at = ? "
                       "WHERE id = ? AND status IN ('queued', 'running')",
                       (stage, float(progress), time.time(), job_id))

    def finish_job(self, job_id: str, request: dict[str, Any], plan: dict[str, Any]) -> bool:
        """Store the plan (same id as the job) and mark the job succeeded, atomically."""
        now = time.time()
        with self._db() as db:
            cur = db.execute("UPDATE jobs SET status = 'succeeded', stage = 'done', progress = 1, updated_at = ?, "
                             "plan_id = ? WHERE id = ? AND status IN ('queued', 'running')", (now, job_id, job_id))
            if cur.rowcount == 0:  # already failed (e.g. marked so after a restart): it stays failed
                return False
            db.execute("INSERT OR REPLACE INTO plans VALUES (?, ?, ?, ?)",
                       (job_id, now, json.dumps(request), json.dumps(plan)))
        return True

    def fail_job(self, job_id: str, problem: dict[str, Any]) -> None:
        with self._db() as db:
            db.execute("UPDATE jobs SET status = 'failed', updated_at = ?, error_json = ? "
                       "WHERE id = ? AND status IN ('queued', 'running')",
                       (time.time(), json.dumps(problem), job_id))

    def get_job(self, job_id: str) -> dict[str, Any] | None:
        with self._db() as db:
            row = db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        if row is None:
            return None
        job = dict(row)
        job.pop("request_json")
        err = job.pop("error_json")
        job["error"] = json.loads(err) if err else None
        return job

    def fail_unfinished(self, reason: str = RESTART_REASON) -> int:
        """Mark every queued or running job failed (call once at start-up)."""
        problem = interrupted_problem(reason)
        with self._db() as db:
            cur = db.execute("UPDATE jobs SET status = 'failed', updated_at = ?, error_json = ? "
                             "WHERE status IN ('queued', 'running')", (time.time(), json.dumps(problem)))
            return cur.rowcount

    def job_counts(self) -> dict[str, int]:
        with self._db() as db:
            rows = db.execute("SELECT status, count(*) FROM jobs GROUP BY status").fetchall()
        return {r[0]: int(r[1]) for r in rows}
