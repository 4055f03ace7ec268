"""phev_numba.drop_stale_kernels: a cached kernel follows a change in the file of a function it
calls, which numba's own cache does not see (its index is keyed by the kernel's own file).

The first test is the yardstick: numba itself, in fresh processes, on a two-file package whose
kernel calls a jitted function of the other file; after the callee's file changes, the cached
kernel still returns the old value. The second runs the same with the stamp check first.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from phev_numba import STAMP_NAME, drop_stale_kernels

ROOT = Path(__file__).resolve().parents[1]


def _package(tmp_path: Path, value: int) -> Path:
    pkg = tmp_path / "kpkg"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("", encoding="utf-8")
    (pkg / "callee.py").write_text(
        textwrap.dedent(
            f"""
            from numba import njit

            @njit(cache=True)
            def g():
                return {value}
            """
        ),
        encoding="utf-8",
    )
    (pkg / "caller.py").write_text(
        textwrap.dedent(
            """
            from numba import njit
            from kpkg.callee import g

            @njit(cache=True)
            def f():
                return g() + 1000
            """
        ),
        encoding="utf-8",
    )
    return pkg


def _run(tmp_path: Path, with_check: bool) -> int:
    check = (
        "from phev_numba import drop_stale_kernels; drop_stale_kernels('kpkg'); "
        if with_check
        else ""
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), str(ROOT)])
    out = subprocess.run(
        [sys.executable, "-c", check + "from kpkg.caller import f; print(f())"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return int(out.stdout.strip())


def _change_callee(tmp_path: Path, value: int) -> None:
    callee = tmp_path / "kpkg" / "callee.py"
    before = callee.stat().st_mtime_ns
    _package(tmp_path, value)
    if callee.stat().st_mtime_ns == before:  # a coarse clock: make the change visible
        os.utime(callee, ns=(before + 2_000_000_000, before + 2_000_000_000))
    time.sleep(0.01)


def test_numba_alone_keeps_the_old_callee_in_a_cached_caller(tmp_path):
    _package(tmp_path, 1)
    assert _run(tmp_path, with_check=False) == 1001
    _change_callee(tmp_path, 2)
    # the yardstick of the limitation: numba's cache index of caller.py is still valid
    assert _run(tmp_path, with_check=False) == 1001


def test_the_stamp_check_recompiles_after_a_callee_changes(tmp_path):
    _package(tmp_path, 1)
    assert _run(tmp_path, with_check=True) == 1001
    assert (tmp_path / "kpkg" / "__pycache__" / STAMP_NAME).is_file()
    assert list((tmp_path / "kpkg" / "__pycache__").glob("caller.f-*.nbi"))
    _change_callee(tmp_path, 2)
    assert _run(tmp_path, with_check=True) == 1002


def test_nothing_is_removed_while_the_sources_are_unchanged(tmp_path):
    pkg = _package(tmp_path, 1)
    cache = pkg / "__pycache__"
    cache.mkdir()
    drop_stale_kernels(pkg)  # writes the stamp
    (cache / "caller.f-5.py311.nbi").write_bytes(b"index")
    (cache / "caller.f-5.py311.1.nbc").write_bytes(b"code")
    assert drop_stale_kernels(pkg) == 0
    assert sorted(p.name for p in cache.glob("*.nb?")) == [
        "caller.f-5.py311.1.nbc",
        "caller.f-5.py311.nbi",
    ]
    _change_callee(tmp_path, 3)
    assert drop_stale_kernels(pkg) == 2
    assert not list(cache.glob("*.nb?"))
