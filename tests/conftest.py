"""Session fixtures shared by every test folder: one real PostgreSQL server per session; the
parallel run (pytest-xdist, ``scripts/test``) and the ``slow`` mark of the landing subset
(``scripts/test-fast``)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from tests.postgres import PostgresServer, find_bin

ROOT = Path(__file__).resolve().parents[1]

#: Whole test modules that take long (measured, issue #22): marked ``slow`` here so that the
#: landing subset (``-m "not slow"``) skips them; CI runs everything. Single slow tests carry
#: ``@pytest.mark.slow`` in their own module.
SLOW_MODULES = {
    "test_api_schema.py": "schemathesis over every operation of a live server",
    "test_reproduce.py": "every figure and the report of reproduce --quick",
    "test_api_faults.py": "real processes killed with real signals, lease takeover",
    "test_scale_out.py": "two replicas on PostgreSQL and a Dask cluster",
    "test_api_server.py": "a real uvicorn server restarted",
    "test_user_region_live.py": "a user region from raw OSM and SRTM files, end to end",
    "test_web_browser.py": "headless Chromium",
    "test_api_browser.py": "headless Chromium",
}


#: Modules (or ``module::Class`` scopes) that take longest, longest first: the parallel run
#: starts them first, so that no worker is left alone with one of them at the end (longest
#: processing time first). pytest-xdist's own ``loadscope`` reorder sorts scopes by their
#: number of tests, which put the two-test schemathesis module, the longest of all, last;
#: scripts/test turns that off (``--no-loadscope-reorder``). The order is the last session's
#: ``--durations`` of main (issue #22: schemathesis 195 s, reproduce 86 s, lease takeover
#: 71 s, ...); README, "Tests".
LONGEST_FIRST = (
    "tests/app/test_api_schema.py::TestPlans",  # schemathesis, plans and jobs (stateful)
    "tests/app/test_api_schema.py::TestTheRest",  # schemathesis, every other operation
    "tests/app/test_reproduce.py",  # reproduce --quick
    "tests/app/test_api_faults.py",  # servers killed, lease takeover
    "tests/app/test_scale_out.py",  # PostgreSQL, Dask, two replicas
    "tests/app/test_web_browser.py",  # headless Chromium
    "tests/app/test_api_browser.py",
    "tests/app/test_api_server.py",
    "tests/app/test_user_region_live.py",
)


def _scope_rank(item: pytest.Item) -> int:
    nodeid = item.nodeid
    for rank, scope in enumerate(LONGEST_FIRST):
        if nodeid.startswith(scope + "::") or nodeid.startswith(scope + "["):
            return rank
    return len(LONGEST_FIRST)


_DATA_HOME: list[str] = []  # this process's temporary user data folder


def _xdist_worker(config: pytest.Config) -> bool:
    return hasattr(config, "workerinput")


def pytest_configure(config: pytest.Config) -> None:
    """Per process: the user's data folder (``XDG_DATA_HOME``) is a fresh temporary one, so
    that parallel workers never share a stored vehicle or plan through ``~/.local/share`` and
    no test writes to the real one (``PHEV_TEST_KEEP_XDG=1`` keeps the caller's). With ``PHEV_TEST_PRECOMPILE=1``, the xdist controller compiles the numba kernels
    once, before the workers start, when the on-disk cache is cold (tests/precompile.py). Off
    by default: on 2 cores the workers compiling the kernels they reach, in parallel, and
    sharing them through numba's cache was faster (a 4-file subset from a cold cache under
    load: 288 s, against 398 s with the serial precompile first)."""
    if "PHEV_TEST_KEEP_XDG" not in os.environ:
        _DATA_HOME.append(tempfile.mkdtemp(prefix="phev-test-data-"))
        os.environ["XDG_DATA_HOME"] = _DATA_HOME[-1]
    numprocesses = getattr(config.option, "numprocesses", None)
    if _xdist_worker(config) or not numprocesses:
        return
    if os.environ.get("PHEV_TEST_PRECOMPILE", "0") != "1":
        return
    from tests.precompile import cache_is_cold

    if cache_is_cold():
        subprocess.run([sys.executable, "-m", "tests.precompile"], cwd=ROOT, check=False)


def pytest_unconfigure(config: pytest.Config) -> None:
    while _DATA_HOME:
        shutil.rmtree(_DATA_HOME.pop(), ignore_errors=True)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.name in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
    # the longest scopes first (a stable sort: the rest keep their order)
    items[:] = sorted(items, key=_scope_rank)


@pytest.fixture(scope="session")
def postgres_server():
    """A throw-away PostgreSQL cluster on a free loopback port (skipped only without the binaries)."""
    bindir = find_bin()
    if bindir is None:
        pytest.skip(
            "PostgreSQL server binaries (initdb, pg_ctl) not found: install Debian's postgresql "
            "package (.ci/run does)"
        )
    server = PostgresServer(bindir).start()
    yield server
    server.stop()


@pytest.fixture
def postgres_url(postgres_server) -> str:
    """A fresh, empty database on the session's server."""
    return postgres_server.create_database()
