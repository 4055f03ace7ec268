"""Compile (or load) every numba kernel once, into the on-disk cache the test workers share.

Every kernel of gis and simcore is ``@njit(cache=True)``: compiled once, its machine code is
kept beside the source (``__pycache__``, or ``$NUMBA_CACHE_DIR``) and any later process (a
test worker, a server a test starts, its worker processes) loads it instead of compiling.
With ``PHEV_TEST_PRECOMPILE=1`` the pytest-xdist controller runs this before it starts the
workers (tests/conftest.py) when the cache is cold, so that no two workers compile the same
kernel at once; ``python -m tests.precompile`` by hand warms the cache the same way (e.g. as
a CI step before the tests, or to build a cache CI keeps between runs). What it runs is the server's own warm-up
(:func:`app.services.jobs.warm_up`: routing and snapping on every bundled region, a tiny plan
with every strategy, the eco-velocity and re-planning kernels).
"""

from __future__ import annotations

import os
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


#: A cached kernel numba compiles on its own (``inline="always"`` ones are compiled into
#: their callers and have no cache entry of their own).
_CACHED = re.compile(r"^@(?:numba\.)?njit\((?![^)]*inline)[^)]*cache=True", re.MULTILINE)


def cached_sources(root: Path = ROOT) -> list[Path]:
    """The gis/simcore source files that hold ``cache=True`` kernels."""
    return [
        p
        for pkg in ("gis", "simcore")
        for p in sorted((root / pkg).rglob("*.py"))
        if _CACHED.search(p.read_text(encoding="utf-8"))
    ]


def cold_sources(root: Path = ROOT) -> list[Path]:
    """The kernel sources with no cache index newer than themselves (numba's own rule for a
    stale entry is the source's modification time and size)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        base = Path(os.environ["NUMBA_CACHE_DIR"])
        index = {p.name: p for p in base.rglob("*.nbi")}
    else:
        index = {p.name: p for pkg in ("gis", "simcore") for p in (root / pkg).rglob("*.nbi")}
    cold = []
    for src in cached_sources(root):
        entries = [p for name, p in index.items() if name.startswith(f"{src.stem}.")]
        if not entries or min(p.stat().st_mtime for p in entries) < src.stat().st_mtime:
            cold.append(src)
    return cold


def cache_is_cold(root: Path = ROOT) -> bool:
    """True when a kernel source has no cache index newer than itself (:func:`cold_sources`)."""
    return bool(cold_sources(root))


def _warm_strategies() -> None:
    """Every registered strategy on one bundled cycle (the simcore kernels, no road)."""
    from simcore.cycles import load_cycle
    from simcore.problem import TripProblem
    from simcore.strategies import get_strategy, list_strategies

    problem = TripProblem.create(load_cycle("udds"))
    for name in list_strategies():
        get_strategy(name, **({"soc_points": 11} if name == "dp" else {})).solve(problem)


def _warm_part(part: str) -> None:
    """One half of the compile, in its own process (:func:`main`)."""
    if part == "road":
        from app.services.jobs import warm_up

        warm_up(strategies=False)  # regions, routing, profile, velocity, eco and re-planning
    else:
        _warm_strategies()


def main() -> int:
    """Compile (or load) every kernel.

    When most of the cache is cold (a fresh clone; ``PHEV_PRECOMPILE_SERIAL=1``: never), the
    road's kernels and the strategies' kernels are first compiled in two processes at once
    (numba compiles on one core per process); then the server's whole warm-up runs here: it
    loads what they compiled and compiles anything they missed, so the cache ends complete
    either way. Measured (bench/bench_cold.py, issue #28): at load 3 on 2 cores 22 s against
    36 s in one process (37 against 33 s of CPU: imports and shared kernels twice); at load
    11-15, when no core is free, 134 s against 75 s.
    """
    from app.services.jobs import warm_up

    t0 = time.perf_counter()
    # in parallel only when most sources are cold (a fresh clone): a cache missing a kernel
    # or two (one the warm-up never runs stays "cold") compiles them faster in one process
    cold = len(cold_sources())
    if 2 * cold >= len(cached_sources()) and os.environ.get("PHEV_PRECOMPILE_SERIAL") != "1":
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        procs = [ctx.Process(target=_warm_part, args=(part,)) for part in ("road", "strategies")]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
    warm_up(strategies=True)
    print(f"[precompile] numba kernels ready in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
