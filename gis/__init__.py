"""Roads and terrain: OSM road graphs, DEM elevation, grade profiles and turn-aware routing.

Never imports :mod:`simcore` or :mod:`app` (docs/ARCHITECTURE.md). Start with
:mod:`gis.regions` (a region's road graph and DEM), :mod:`gis.routing` (routes between points)
and :mod:`gis.profile` (elevation, grade and the road profile of a route).
"""

from pathlib import Path as _Path

from phev_numba import drop_stale_kernels as _drop_stale_kernels

# before any kernel loads: numba's cache misses a change in a called function's other file
_drop_stale_kernels(_Path(__file__).resolve().parent)
