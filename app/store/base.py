"""The store's connection: the engine (SQLite or PostgreSQL), the Alembic upgrade, one short
transaction per call (:meth:`StoreBase._tx`). Each resource's calls are a mixin on
:class:`StoreBase` in a module of its own (:mod:`app.store.plans`, ...); :class:`app.store.Store`
combines them."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sqlalchemy import (
    Connection,
    Engine,
    create_engine,
    event,
    select,
    text,
)
from sqlalchemy.exc import SQLAlchemyError

#: Job statuses that are not finished (a plan purge or delete leaves such jobs alone).
UNFINISHED = ("queued", "running")
MIGRATIONS = Path(__file__).with_name("migrations")
_MIGRATION_LOCK = 7_304_211  # PostgreSQL advisory lock id held while migrating


class StoreError(RuntimeError):
    """The store cannot be opened or written (a message an operator can act on)."""


def new_id() -> str:
    return uuid.uuid4().hex[:16]


def database_url(target: str | Path) -> str:
    """An SQLAlchemy URL: ``postgresql://`` gets the psycopg 3 driver; anything else is a path."""
    s = str(target)
    for prefix in ("postgresql://", "postgres://"):
        if s.startswith(prefix):
            return "postgresql+psycopg://" + s[len(prefix) :]
    if "://" in s:
        return s
    return f"sqlite:///{Path(s)}"


def _check_sqlite_path(path: Path) -> None:
    """Fail with one sentence for the faults an operator makes (seen as raw tracebacks before)."""
    for parent in (path.parent, *path.parent.parents):
        if parent.exists() and not parent.is_dir():
            raise StoreError(
                f"cannot open the plan store {path}: {parent} is a file, not a folder "
                "(set PHEV_STORE_PATH or PHEV_DATA_DIR to a folder path)"
            )
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StoreError(
            f"cannot create the plan store folder {path.parent}: {exc.strerror}"
        ) from None
    if path.exists() and not path.is_file():
        raise StoreError(f"cannot open the plan store {path}: it is not a file")
    # SQLite in WAL mode writes <file>-wal and <file>-shm beside the file: the folder must be writable
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise StoreError(
            f"cannot open the plan store {path}: the folder {path.parent} is not writable "
            "by this user (fix its permissions or set PHEV_STORE_PATH)"
        )
    if path.exists() and not os.access(path, os.R_OK | os.W_OK):
        raise StoreError(
            f"cannot open the plan store {path}: the file is read-only for this user "
            "(fix its permissions or set PHEV_STORE_PATH)"
        )


class StoreBase:
    """The engine and its transactions (see :mod:`app.store`)."""

    def __init__(self, target: str | Path, *, pool_size: int = 5, migrate: bool = True) -> None:
        self.url = database_url(target)
        self.dialect = self.url.split(":", 1)[0].split("+", 1)[0]
        self.path = Path(self.url.removeprefix("sqlite:///")) if self.dialect == "sqlite" else None
        if self.path is not None:
            _check_sqlite_path(self.path)
            self.engine: Engine = create_engine(self.url, connect_args={"timeout": 30.0})
            event.listen(self.engine, "connect", _sqlite_on_connect)
        else:
            self.engine = create_engine(
                self.url, pool_size=pool_size, max_overflow=pool_size, pool_pre_ping=True
            )
        try:
            if migrate:
                self.migrate()
            else:
                with self.engine.connect() as conn:
                    conn.execute(select(1))
        except SQLAlchemyError as exc:
            self.engine.dispose()
            raise StoreError(
                f"cannot open the plan store {self.describe()}: {_reason(exc)}"
            ) from None

    def describe(self) -> str:
        """The store's location, without a password."""
        return (
            str(self.path)
            if self.path is not None
            else self.engine.url.render_as_string(hide_password=True)
        )

    def migrate(self) -> None:
        """Upgrade the schema to the newest revision (once, even with replicas starting together)."""
        from alembic import command
        from alembic.config import Config

        cfg = Config()
        cfg.set_main_option("script_location", str(MIGRATIONS))
        with self.engine.begin() as conn:
            if self.dialect == "postgresql":
                conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _MIGRATION_LOCK})
            else:
                conn.exec_driver_sql("PRAGMA journal_mode=WAL")
            cfg.attributes["connection"] = conn
            command.upgrade(cfg, "head")

    def revision(self) -> str | None:
        """The schema revision the store is at."""
        from alembic.runtime.migration import MigrationContext

        with self.engine.connect() as conn:
            return MigrationContext.configure(conn).get_current_revision()

    def close(self) -> None:
        self.engine.dispose()

    @contextmanager
    def _tx(self) -> Iterator[Connection]:
        with self.engine.begin() as conn:
            yield conn


def _sqlite_on_connect(dbapi_conn: Any, _record: Any) -> None:
    dbapi_conn.execute("PRAGMA busy_timeout=30000")


def _reason(exc: SQLAlchemyError) -> str:
    orig = getattr(exc, "orig", None)
    msg = str(orig if orig is not None else exc).strip().splitlines()
    return msg[0] if msg else type(exc).__name__
