"""Drive cycles: time-indexed speed and grade, the bundled EPA/WLTC cycles and recorded traces.

The package's public names are imported here; each lives in the module of its job:

* :mod:`simcore.cycles.cycle` -- :class:`DriveCycle` (the type and its step conventions:
  trapezoidal distance, forward-difference acceleration, grade held forward) and
  :data:`GRADE_LIMIT`.
* :mod:`simcore.cycles.errors` -- :class:`CycleError`, :class:`CycleFileError`,
  :class:`UnknownCycleError`.
* :mod:`simcore.cycles.csv_file` -- :func:`load_cycle_csv`: a user's CSV, every row checked.
* :mod:`simcore.cycles.traces` -- :func:`resample_trace`: recorded traces with gaps → 1 Hz.
* :mod:`simcore.cycles.catalogue` -- the bundled cycles and traces by name
  (:func:`load_cycle`, :func:`load_trace`, :func:`list_cycles`).

Sources of every bundled file: ``docs/DATA.md``.
"""

from __future__ import annotations

from simcore.cycles.catalogue import TRACE_PREFIX, list_cycles, load_cycle, load_trace
from simcore.cycles.csv_file import load_cycle_csv
from simcore.cycles.cycle import GRADE_LIMIT, DriveCycle
from simcore.cycles.errors import CycleError, CycleFileError, UnknownCycleError
from simcore.cycles.traces import TRACE_MAX_MOVING_GAP_S, TRACE_REST_SPEED_MPS, resample_trace

__all__ = [
    "GRADE_LIMIT",
    "TRACE_MAX_MOVING_GAP_S",
    "TRACE_PREFIX",
    "TRACE_REST_SPEED_MPS",
    "CycleError",
    "CycleFileError",
    "DriveCycle",
    "UnknownCycleError",
    "list_cycles",
    "load_cycle",
    "load_cycle_csv",
    "load_trace",
    "resample_trace",
]
