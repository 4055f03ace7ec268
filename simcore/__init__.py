"""The vehicle and energy models: drive cycles, the PHEV powertrain, power-split strategies, CO2.

Never imports :mod:`gis` or :mod:`app` (docs/ARCHITECTURE.md). Start with
:mod:`simcore.problem` (a trip for one vehicle and the replay of a strategy's controls),
:mod:`simcore.strategies` (EV/CS, ECMS, A-ECMS, preview A-ECMS, DP), :mod:`simcore.vehicle` and
:mod:`simcore.cycles`.
"""

from pathlib import Path as _Path

from phev_numba import drop_stale_kernels as _drop_stale_kernels

# before any kernel loads: numba's cache misses a change in a called function's other file
_drop_stale_kernels(_Path(__file__).resolve().parent)
