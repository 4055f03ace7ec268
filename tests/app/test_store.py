"""The store on both backends (SQLite file, real PostgreSQL): plans read back byte-identical,
migrations from the first release, job claims that never hand one job to two owners, leases
that retry or interrupt (never both), deletion and retention, and store faults as one line."""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

from app.store import Store, StoreError
from tests.app.conftest import ROOT


@pytest.fixture(params=["sqlite", "postgresql"])
def store(request, tmp_path):
    if request.param == "sqlite":
        s = Store(tmp_path / "plans.sqlite")
    else:
        s = Store(request.getfixturevalue("postgres_url"))
    yield s
    s.close()


def head() -> str:
    """The newest revision among the migration scripts (read by Alembic from the files)."""
    from alembic.config import Config
    from alembic.script import ScriptDirectory

    from app.store import MIGRATIONS

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    return ScriptDirectory.from_config(cfg).get_current_head()


PLAN = {
    "route": {
        "length_m": 4901.25,
        "geojson": {"type": "Feature", "coordinates": [[-83.04, 39.9981]]},
    },
    "strategies": {"dp": {"co2_g_per_mi": 174.31234567890123, "soc": [0.9, 0.312]}},
    "note": "é ✓",
}
#: PLAN as the store keeps it: stamped with the plan document's version (app.documents; the
#: store versions what it writes since #22 item 3), every other field as written
STORED = {"schema_version": 1, **PLAN}


def test_plan_reads_back_identical_and_deletes(store):
    t0 = time.time()
    created = store.save_plan("p1", {"origin": [1, 2]}, PLAN)
    assert t0 <= created <= time.time()
    got_created, got = store.get_plan("p1")
    assert json.dumps(got) == json.dumps(STORED) and got_created == created
    assert store.count_plans() == 1
    assert store.delete_plan("p1") and store.get_plan("p1") is None
    assert not store.delete_plan("p1")


def test_retention_deletes_only_old_plans_and_finished_jobs(store):
    store.save_plan("old", {}, PLAN)
    store.create_job("oldjob", "plan", {})
    store.fail_job("oldjob", {"detail": "x"})
    cut = time.time()
    time.sleep(0.01)
    store.save_plan("new", {}, PLAN)
    store.create_job("running", "plan", {}, owner="me")
    assert store.purge_before(cut) == 1
    assert store.get_plan("old") is None and store.get_job("oldjob") is None
    assert store.get_plan("new") is not None and store.get_job("running")["status"] == "queued"


def test_concurrent_claims_hand_each_job_to_exactly_one_owner(store):
    ids = [f"j{i:02d}" for i in range(40)]
    for i in ids:
        store.create_job(i, "plan", {"n": i})
    got: dict[str, list[str]] = {f"o{k}": [] for k in range(4)}
    barrier = threading.Barrier(4)

    def worker(owner: str) -> None:
        barrier.wait()
        while claimed := store.claim_jobs(owner, 3, 30.0):
            got[owner] += [job_id for job_id, _, attempt in claimed if attempt == 1]

    threads = [threading.Thread(target=worker, args=(o,)) for o in got]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    flat = [j for js in got.values() for j in js]
    assert sorted(flat) == ids  # every job claimed, none twice
    for owner, js in got.items():
        assert all(store.get_job(j)["owner"] == owner for j in js)


def test_lease_rule_retries_then_interrupts_and_never_both(store):
    store.create_job("a", "plan", {"x": 1}, owner="server-a", lease_s=30.0)
    store.job_progress("a", "strategy dp", 0.5, attempt=1)
    # the owner is alive (lease in the future): nobody touches its job
    assert store.recover_expired(2) == (0, 0)
    assert store.get_job("a")["status"] == "running"
    # the owner died: after its lease the job goes back to the queue (attempt 2 of 2)
    assert store.recover_expired(2, now=time.time() + 31) == (1, 0)
    assert store.get_job("a")["status"] == "queued"
    [(job_id, request, attempt)] = store.claim_jobs("server-b", 5, 30.0)
    assert (job_id, request, attempt) == ("a", {"x": 1}, 2)
    # the first attempt's late answer is ignored; the second attempt's is kept
    assert not store.finish_job("a", {}, {"from": "attempt 1"}, attempt=1)
    assert not store.fail_job("a", {"detail": "late"}, attempt=1)
    assert store.get_plan("a") is None
    assert store.finish_job("a", {}, {"from": "attempt 2"}, attempt=2)
    assert store.get_plan("a")[1] == {"schema_version": 1, "from": "attempt 2"}
    # with no attempts left an expired job fails as interrupted, and stays failed
    store.create_job("b", "plan", {}, owner="server-a", lease_s=30.0)
    assert store.recover_expired(1, now=time.time() + 31) == (0, 1)
    job = store.get_job("b")
    assert job["status"] == "failed" and job["error"]["type"].endswith("job-interrupted")
    assert not store.finish_job("b", {}, PLAN, attempt=1) and store.get_plan("b") is None


def test_heartbeat_and_release(store):
    store.create_job("a", "plan", {}, owner="me", lease_s=0.5)
    store.create_job("b", "plan", {}, owner="other", lease_s=30.0)
    assert store.renew_leases("me", 30.0, ["a", "b"]) == 1  # only its own job
    assert store.get_job("a")["lease_expires_at"] > time.time() + 29
    assert store.release_jobs("me") == 1
    assert store.recover_expired(2) == (1, 0)
    assert store.get_job("b")["status"] == "queued" and store.get_job("b")["owner"] == "other"


def test_plans_and_jobs_are_read_back_only_by_their_api_key(store):
    store.create_job("k", "plan", {}, owner="me", lease_s=30.0, api_key_id="alice")
    assert store.get_job("k", "bob") is None and store.get_job("k", "alice")["id"] == "k"
    assert store.finish_job("k", {}, PLAN, attempt=1)
    assert store.get_plan("k", "bob") is None and store.get_plan("k", "alice")[1] == STORED
    assert store.get_plan("k")[1] == STORED  # without keys (None) every plan is readable
    assert not store.delete_plan("k", "bob") and store.get_plan("k") is not None
    assert store.delete_plan("k", "alice") and store.get_plan("k") is None


def test_schema_matches_the_migrations(store):
    """The tables the code uses are exactly what the migrations build (alembic autogenerate diff)."""
    from alembic.autogenerate import compare_metadata
    from alembic.migration import MigrationContext

    from app.store.tables import metadata

    assert store.revision() == head()
    with store.engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), metadata)
    assert diff == []


FIRST_RELEASE_SCHEMA = """
CREATE TABLE plans (id TEXT PRIMARY KEY, created_at REAL NOT NULL, request_json TEXT NOT NULL,
                    plan_json TEXT NOT NULL);
CREATE TABLE jobs (id TEXT PRIMARY KEY, kind TEXT NOT NULL, status TEXT NOT NULL,
                   stage TEXT NOT NULL DEFAULT '', progress REAL NOT NULL DEFAULT 0,
                   created_at REAL NOT NULL, updated_at REAL NOT NULL, request_json TEXT NOT NULL,
                   error_json TEXT, plan_id TEXT);
"""


def test_a_store_of_the_first_release_is_migrated_in_place(tmp_path):
    path = tmp_path / "plans.sqlite"
    with sqlite3.connect(path) as db:
        db.executescript(FIRST_RELEASE_SCHEMA)
        db.execute("INSERT INTO plans VALUES ('old', 1700000000.5, '{}', ?)", (json.dumps(PLAN),))
        db.execute(
            "INSERT INTO jobs VALUES ('run', 'plan', 'running', 'strategy dp', 0.5, 1, 2, '{}', NULL, NULL)"
        )
    s = Store(path)
    assert s.revision() == head()
    # a plan of the first release (no schema_version) reads upgraded: the sections it predates
    # are null, every field it has is unchanged (app.documents, version 0 -> 1)
    upgraded = STORED | dict.fromkeys(
        ("co2", "preset", "charge_depletion", "eco", "route_comparison")
    )
    assert s.get_plan("old") == (1700000000.5, upgraded)
    assert s.recover_expired(1) == (0, 1)  # a job the old server left running reads interrupted
    assert s.get_job("run")["error"]["type"].endswith("job-interrupted")
    s.close()


# ---- store faults: one clear line, non-zero exit -----------------------------------------------
def _as_unprivileged() -> dict:
    """Run as ``nobody`` when the tests run as root (root writes through read-only modes)."""
    if os.geteuid() != 0:
        return {}
    import pwd

    pw = pwd.getpwnam("nobody")
    return {"user": pw.pw_uid, "group": pw.pw_gid, "extra_groups": []}


@pytest.fixture
def fault_dir():
    d = Path(tempfile.mkdtemp(prefix="phev-fault-"))
    os.chmod(d, 0o755)
    yield d
    import shutil

    shutil.rmtree(d, ignore_errors=True)


def _faults(d: Path) -> dict[str, tuple[Path, str]]:
    user = _as_unprivileged()
    (d / "afile").write_text("x")
    ro_dir = d / "ro"
    ro_dir.mkdir()
    ro_file_dir = d / "rofile"
    ro_file_dir.mkdir()
    Store(ro_file_dir / "plans.sqlite").close()
    if user:
        os.chown(ro_file_dir, user["user"], user["group"])
        for f in ro_file_dir.iterdir():
            os.chown(f, user["user"], user["group"])
    os.chmod(ro_file_dir / "plans.sqlite", 0o444)
    os.chmod(ro_dir, 0o555)
    return {
        "under a regular file": (d / "afile" / "plans.sqlite", "is a file, not a folder"),
        "unwritable folder": (ro_dir / "plans.sqlite", "is not writable"),
        "read-only file": (ro_file_dir / "plans.sqlite", "read-only"),
    }


def _serve(env: dict[str, str]) -> tuple[int, str]:
    """``phev-planner serve`` in a new process as an unprivileged user: (exit code, stderr).

    As root (containers) the interpreter under /root is not executable by ``nobody``, so the
    child is forked, drops to ``nobody`` and runs the CLI's ``main`` itself."""
    user = _as_unprivileged()
    if not user:
        r = subprocess.run(
            [sys.executable, "-m", "app.cli", "serve", "--port", "0"],
            cwd=ROOT,
            env={**os.environ, **env},
            capture_output=True,
            text=True,
            timeout=120,
        )
        return r.returncode, r.stderr
    import logging.config  # noqa: F401 -- the child cannot read the interpreter's files as nobody

    import uvicorn  # noqa: F401

    import app.cli  # noqa: F401
    import app.commands.serve  # noqa: F401
    import app.main  # noqa: F401
    import app.services.executors  # noqa: F401

    rfd, wfd = os.pipe()
    pid = os.fork()
    if pid == 0:  # child
        rc = 99
        try:
            os.close(rfd)
            os.dup2(wfd, 2)
            sys.stderr = os.fdopen(wfd, "w")
            os.setgroups([])
            os.setgid(user["group"])
            os.setuid(user["user"])
            os.environ.update(env)
            from app.cli import main

            rc = main(["serve", "--port", "0"])
        except SystemExit as exc:
            rc = int(exc.code or 0)
        except BaseException:  # noqa: BLE001
            import traceback

            traceback.print_exc()
        finally:
            sys.stderr.flush()
            os._exit(rc)
    os.close(wfd)
    with os.fdopen(rfd) as fh:
        err = fh.read()
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status), err


def test_store_faults_stop_serve_with_one_line(fault_dir):
    for case, (path, words) in _faults(fault_dir).items():
        rc, err = _serve({"PHEV_STORE_PATH": str(path)})
        assert rc != 0, case
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: cannot") and words in lines[0], (
            case,
            err,
        )
        assert str(path.parent) in lines[0], case


def test_dask_executor_without_a_scheduler_is_one_line(tmp_path):
    env = {**os.environ, "PHEV_STORE_PATH": str(tmp_path / "plans.sqlite"), "PHEV_EXECUTOR": "dask"}
    r = subprocess.run(
        [sys.executable, "-m", "app.cli", "serve", "--port", "0"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1
    assert r.stderr.strip().splitlines() == [
        "error: PHEV_EXECUTOR=dask needs PHEV_DASK_SCHEDULER (e.g. tcp://127.0.0.1:8786)"
    ]


def test_postgres_that_does_not_answer_is_one_line():
    with pytest.raises(
        StoreError, match=r"cannot open the plan store postgresql\+psycopg://u:\*\*\*@127.0.0.1:9/"
    ):
        Store("postgresql://u:secret@127.0.0.1:9/db?connect_timeout=2")


# ---- over HTTP: DELETE and retention ---------------------------------------------------------
def _app(tmp_path, **kw):
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.settings import Settings

    settings = Settings(
        store_path=tmp_path / "plans.sqlite", executor="thread", warmup=False, workers=1, **kw
    )
    return TestClient(create_app(settings), raise_server_exceptions=False)


def test_delete_plan(tmp_path):
    from tests.app.conftest import SHORT_PLAN

    hold = tmp_path / "hold"
    with _app(tmp_path, test_hold_file=hold) as c:
        r = c.post("/v1/plans", json=SHORT_PLAN)
        assert r.status_code == 201
        pid = r.json()["id"]
        assert c.get(f"/v1/plans/{pid}/plots/soc.svg").status_code == 200
        assert c.delete(f"/v1/plans/{pid}").status_code == 204
        for path in (f"/v1/plans/{pid}", f"/v1/plans/{pid}/plots/soc.svg", f"/v1/jobs/{pid}"):
            assert c.get(path).status_code == 404, path
        r = c.delete(f"/v1/plans/{pid}")
        assert r.status_code == 404 and r.json()["type"].endswith("unknown-plan")
        # a job still running cannot be deleted (its worker would store the plan again)
        hold.touch()
        jid = c.post("/v1/plans", json=SHORT_PLAN, headers={"Prefer": "respond-async"}).json()["id"]
        r = c.delete(f"/v1/plans/{jid}")
        assert r.status_code == 409 and r.json()["type"].endswith("job-unfinished")
        hold.unlink()
        for _ in range(600):
            if c.get(f"/v1/jobs/{jid}").json()["status"] == "succeeded":
                break
            time.sleep(0.05)
        assert c.delete(f"/v1/plans/{jid}").status_code == 204
        assert c.app.state.services.store.count_plans() == 0


def test_retention_setting_deletes_old_plans_at_start(tmp_path):
    from sqlalchemy import update

    from app.store.tables import plans
    from tests.app.conftest import SHORT_PLAN

    with _app(tmp_path) as c:
        old, recent = (c.post("/v1/plans", json=SHORT_PLAN).json()["id"] for _ in range(2))
    s = Store(tmp_path / "plans.sqlite")
    with s.engine.begin() as conn:  # "old" was made 10 days ago, "recent" 12 hours ago
        conn.execute(
            update(plans).where(plans.c.id == old).values(created_at=time.time() - 10 * 86400)
        )
        conn.execute(
            update(plans).where(plans.c.id == recent).values(created_at=time.time() - 12 * 3600)
        )
    s.close()
    with _app(tmp_path) as c:  # default: 30 days
        assert c.get(f"/v1/plans/{old}").status_code == 200
    with _app(tmp_path, plan_retention_days=1) as c:
        assert c.get(f"/v1/plans/{old}").status_code == 410  # removed, with the reason (#27)
        assert c.get(f"/v1/plans/{recent}").status_code == 200


def test_replicas_starting_together_migrate_once(postgres_url):
    """Four stores open one fresh PostgreSQL database at the same moment (the advisory lock)."""
    errors: list[BaseException] = []
    barrier = threading.Barrier(4)

    def open_store() -> None:
        barrier.wait()
        try:
            Store(postgres_url).close()
        except BaseException as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=open_store) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not any(t.is_alive() for t in threads), (
        "migrations deadlocked"
    )  # what they do without the lock
    assert errors == []
    s = Store(postgres_url)
    assert s.revision() == head()
    s.close()


def test_list_plans_keyset_pages_and_region(store):
    """Newest first, no plan on two pages, the region filter and the trip's numbers read by the
    database's own JSON functions (SQLite json_extract, PostgreSQL jsonb)."""
    for i in range(5):
        region = "portland" if i % 2 else "columbus"
        store.save_plan(
            f"p{i}",
            {"region": region},
            {"trip": {"distance_m": 1000.5 + i, "duration_s": 60.0 * i}},
        )
    seen, before = [], None
    while True:
        page = store.list_plans(2, before)
        if not page:
            break
        seen += page
        before = (page[-1]["created_at"], page[-1]["id"])
    assert [p["id"] for p in seen] == ["p4", "p3", "p2", "p1", "p0"]
    assert [p["distance_m"] for p in seen] == [1004.5, 1003.5, 1002.5, 1001.5, 1000.5]
    assert [p["id"] for p in store.list_plans(10, region="portland")] == ["p3", "p1"]
    assert store.list_plans(10, region="andorra") == []
