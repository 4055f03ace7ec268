"""Keep numba's on-disk kernel cache in step with the source it was compiled from.

``@njit(cache=True)`` keeps a compiled kernel in ``__pycache__`` beside its source file, keyed
by that one file's modification time and size. A kernel that calls a jitted function of
another file compiles the callee into its own body, so when only the callee's file changes the
caller's cached body still holds the old callee: numba documents this ("Cache invalidation
... changes to functions in other files are not detected", numba user guide, *Notes on
caching*). After a ``git pull`` or a branch switch that touched, say,
``simcore/powertrain.py`` alone, the kernels of ``simcore/problem.py`` that inline its
``braking_flows`` would go on running the old physics.

:func:`drop_stale_kernels` treats a package's kernels as one unit: it keeps a stamp of every
source file's path, size and modification time in the package's ``__pycache__``, and when the
stamp differs it removes the package's cached kernels (``*.nbi``, ``*.nbc``) before any is
loaded, so they compile afresh from the current source. :mod:`gis` and :mod:`simcore` call it
first thing on import (their kernels call only their own package's functions). It imports
nothing of ours (the import contract, tests/import_contract.py) and never fails an import: a
read-only install (no stamp can be written) keeps numba's own behaviour.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["STAMP_NAME", "drop_stale_kernels", "sources_digest"]

#: The stamp's file name in the package's top ``__pycache__``.
STAMP_NAME = "phev-numba-sources.sha256"


def sources_digest(package_dir: Path) -> str:
    """SHA-256 of (relative path, size, mtime in ns) of every ``.py`` file under the package."""
    h = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        st = path.stat()
        h.update(f"{path.relative_to(package_dir)}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def drop_stale_kernels(package_dir: str | Path) -> int:
    """Remove the package's cached numba kernels if its sources changed since the stamp.

    Returns how many cache files were removed (0 when the cache is in step with the source).
    """
    pkg = Path(package_dir)
    try:
        digest = sources_digest(pkg)
        stamp = pkg / "__pycache__" / STAMP_NAME
        if stamp.is_file() and stamp.read_bytes().strip() == digest.encode():
            return 0
        removed = 0
        for cache in pkg.rglob("__pycache__"):
            for f in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
                try:
                    f.unlink()
                    removed += 1
                except FileNotFoundError:  # another process removed it first
                    pass
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_suffix(f".{id(stamp)}.tmp")
        tmp.write_bytes(digest.encode() + b"\n")
        tmp.replace(stamp)
        return removed
    except Exception:  # noqa: BLE001 -- never fail an import (e.g. a read-only install, or a
        # process that dropped privileges and can no longer load a codec): numba's own check
        return 0
