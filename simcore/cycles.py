"""Drive cycles: time-indexed speed and grade, the bundled EPA/WLTC cycles and recorded traces.

A :class:`DriveCycle` is the input of every vehicle simulation: samples ``k = 0 … n-1`` of
``time_s``, ``speed_mps`` and ``grade``; the ``n - 1`` *steps* between consecutive samples are
what a backward model integrates over.

Conventions (used by every derived quantity here)
-------------------------------------------------
* Speed is piecewise linear in time between samples, so the distance of step ``k`` is the
  trapezoid ``(v[k] + v[k+1]) / 2 * (t[k+1] - t[k])`` and the acceleration over step ``k`` is
  the **forward difference** ``(v[k+1] - v[k]) / (t[k+1] - t[k])``. With these two,
  ``a * v_mean * dt == (v[k+1]**2 - v[k]**2) / 2`` exactly: kinetic energy closes per step.
* Grade is held forward (zero-order hold): ``grade[k]`` is the road grade over step ``k``;
  the last sample's grade belongs to no step (it is carried so that all arrays have length n).

Names of the bundled data (see :func:`list_cycles`, ``phev-planner cycles``)
--------------------------------------------------------------------------
* Standard cycles: ``udds``, ``hwfet``, ``us06``, ``sc03``, ``nycc``, ``ftp75``,
  ``wltc_class3a``, ``wltc_class3b`` (case-insensitive, hyphens ignored: ``FTP-75`` works).
* Recorded traces: ``trace:`` + the file stem, e.g. ``trace:cmap_4113492_1_trip1_20070517_0802``
  or ``trace:tsdc_tripno_42648``. :func:`load_cycle` and :func:`load_trace` both accept them
  (``load_trace`` also without the prefix).

Sources of every file: ``docs/DATA.md``.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

# The errors live with simcore's other user errors (one base class, each with its problem type).
from simcore.errors import CycleError, CycleFileError, UnknownCycleError

__all__ = [
    "GRADE_LIMIT",
    "TRACE_MAX_MOVING_GAP_S",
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

#: Largest admissible ``|grade|`` (rise/run). 0.35 is steeper than any public road
#: (the steepest signed streets are ≈0.35–0.37); beyond it a file is almost surely in % or degrees.
GRADE_LIMIT = 0.35

#: Longest gap [s] :func:`resample_trace` fills by linear interpolation while the vehicle moves.
TRACE_MAX_MOVING_GAP_S = 10.0

#: Speed [m/s] at or below which both ends of a gap count as standing still.
TRACE_REST_SPEED_MPS = 0.1

TRACE_PREFIX = "trace:"

_CYCLES_DIR = ("data", "cycles")
_TRACES_DIR = ("data", "traces")


def _frozen_array(x: Any, name: str, n: int | None = None) -> np.ndarray:
    a = np.array(x, dtype=float)  # always a private copy
    if n is not None and a.ndim == 0:
        a = np.full(n, float(a))
    if a.ndim != 1:
        raise CycleError(f"{name} must be one-dimensional, got shape {a.shape}")
    a.setflags(write=False)
    return a


def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


@dataclass(frozen=True, eq=False)
class DriveCycle:
    """A drive cycle: speed and road grade against time.

    Parameters
    ----------
    name : str
        Label used in reports.
    time_s : array_like, shape (n,)
        Sample times [s], strictly increasing (uniform 1 s for the bundled cycles).
    speed_mps : array_like, shape (n,)
        Vehicle speed along the road [m/s], finite and >= 0.
    grade : array_like or float, shape (n,), optional
        Road grade [rise/run, dimensionless], ``|grade| <= 0.35``; ``grade[k]`` applies to
        step ``k`` (zero-order hold forward). Default 0 (flat road).

    Raises
    ------
    CycleError
        If the arrays differ in length, have fewer than 2 samples, or break an invariant
        above; the message names the first offending index.

    Notes
    -----
    Derived quantities (all computed once and cached; arrays are read-only):

    * ``step_distance_m[k] = (v[k] + v[k+1]) / 2 * dt[k]`` (trapezoid; speed linear in time),
      ``distance_m`` its cumulative sum starting from 0.
    * ``step_accel_mps2[k] = (v[k+1] - v[k]) / dt[k]`` (forward difference);
      ``accel_mps2`` is the same with a trailing 0 for the last sample, so
      ``accel_mps2[k]`` is the acceleration over the step that *starts* at sample ``k``.
    * ``elevation_m``: cumulative ``step_distance_m[k] * sin(atan(grade[k]))``, relative
      to the start (distance is measured along the road).
    """

    name: str
    time_s: np.ndarray
    speed_mps: np.ndarray
    grade: np.ndarray = None  # type: ignore[assignment]  # None -> zeros (flat road)

    def __post_init__(self) -> None:
        t = _frozen_array(self.time_s, "time_s")
        n = t.size
        v = _frozen_array(self.speed_mps, "speed_mps")
        g = _frozen_array(0.0 if self.grade is None else self.grade, "grade", n)
        if v.size != n or g.size != n:
            raise CycleError(
                f"cycle {self.name!r}: time_s, speed_mps and grade must have equal lengths, "
                f"got {n}, {v.size}, {g.size}")
        if n < 2:
            raise CycleError(f"cycle {self.name!r}: needs at least 2 samples, got {n}")
        for arr, what in ((t, "time_s"), (v, "speed_mps"), (g, "grade")):
            if not np.all(np.isfinite(arr)):
                k = _first_bad(~np.isfinite(arr))
                raise CycleError(f"cycle {self.name!r}: {what}[{k}] is {arr[k]} (not finite)")
        if np.any(np.diff(t) <= 0):
            k = _first_bad(np.diff(t) <= 0) + 1
            raise CycleError(f"cycle {self.name!r}: time_s must be strictly increasing; "
                             f"time_s[{k}] = {t[k]} after time_s[{k - 1}] = {t[k - 1]}")
        if np.any(v < 0):
            k = _first_bad(v < 0)
            raise CycleError(f"cycle {self.name!r}: speed_mps[{k}] = {v[k]} is negative")
        if np.any(np.abs(g) > GRADE_LIMIT):
            k = _first_bad(np.abs(g) > GRADE_LIMIT)
            raise CycleError(f"cycle {self.name!r}: grade[{k}] = {g[k]} is beyond "
                             f"±{GRADE_LIMIT} (grade is rise/run, not percent)")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "speed_mps", v)
        object.__setattr__(self, "grade", g)

    # ---- derived quantities -------------------------------------------------------------
    @property
    def n_steps(self) -> int:
        """Number of steps between samples, ``n - 1``."""
        return self.time_s.size - 1

    @property
    def duration_s(self) -> float:
        """Duration ``time_s[-1] - time_s[0]`` [s]."""
        return float(self.time_s[-1] - self.time_s[0])

    @functools.cached_property
    def dt_s(self) -> np.ndarray:
        """Step lengths [s], shape (n-1,)."""
        return _ro(np.diff(self.time_s))

    @functools.cached_property
    def step_distance_m(self) -> np.ndarray:
        """Distance of each step [m], shape (n-1,): trapezoid of speed over the step."""
        return _ro(0.5 * (self.speed_mps[1:] + self.speed_mps[:-1]) * self.dt_s)

    @functools.cached_property
    def step_speed_mps(self) -> np.ndarray:
        """Mean speed of each step [m/s], shape (n-1,): ``(v[k] + v[k+1]) / 2``."""
        return _ro(0.5 * (self.speed_mps[1:] + self.speed_mps[:-1]))

    @functools.cached_property
    def step_accel_mps2(self) -> np.ndarray:
        """Acceleration over each step [m/s²], shape (n-1,): forward difference."""
        return _ro(np.diff(self.speed_mps) / self.dt_s)

    @functools.cached_property
    def distance_m(self) -> np.ndarray:
        """Cumulative distance [m], shape (n,), ``distance_m[0] == 0`` (trapezoidal)."""
        return _ro(np.concatenate(([0.0], np.cumsum(self.step_distance_m))))

    @functools.cached_property
    def accel_mps2(self) -> np.ndarray:
        """Acceleration [m/s²], shape (n,): forward difference, ``accel_mps2[-1] == 0``."""
        return _ro(np.concatenate((self.step_accel_mps2, [0.0])))

    @functools.cached_property
    def elevation_m(self) -> np.ndarray:
        """Elevation relative to the start [m], shape (n,), from grade held over each step."""
        rise = self.step_distance_m * np.sin(np.arctan(self.grade[:-1]))
        return _ro(np.concatenate(([0.0], np.cumsum(rise))))

    @property
    def total_distance_m(self) -> float:
        """Total distance [m]."""
        return float(self.distance_m[-1])

    @property
    def max_speed_mps(self) -> float:
        """Highest speed [m/s]."""
        return float(self.speed_mps.max())

    def __repr__(self) -> str:
        return (f"DriveCycle(name={self.name!r}, n={self.time_s.size}, "
                f"duration_s={self.duration_s:g}, total_distance_m={self.total_distance_m:.1f})")

    # ---- operations ---------------------------------------------------------------------
    def repeat(self, n: int) -> DriveCycle:
        """The cycle driven ``n`` times back to back; time and distance continue.

        Parameters
        ----------
        n : int
            Number of repetitions, >= 1.

        Returns
        -------
        DriveCycle
            Named ``"<name> x<n>"``; duration, steps and distance are ``n`` times the original.

        Raises
        ------
        ValueError
            If ``n < 1``, or the cycle does not end at the speed it starts with (joining
            would need an invented speed jump).

        Notes
        -----
        Copies share their junction sample (the end of one copy is the start of the next),
        which is why the end speed must equal the start speed; every EPA/WLTC cycle starts
        and ends at rest. At a junction the grade of the next copy's first step is kept.
        """
        if int(n) != n or n < 1:
            raise ValueError(f"repeat count must be a positive integer, got {n!r}")
        n = int(n)
        if n == 1:
            return self
        if not math.isclose(self.speed_mps[-1], self.speed_mps[0], abs_tol=1e-9):
            raise ValueError(
                f"cycle {self.name!r} ends at {self.speed_mps[-1]:g} m/s but starts at "
                f"{self.speed_mps[0]:g} m/s; repeating it would need a speed jump")
        rel_t = self.time_s[1:] - self.time_s[0]
        t = np.concatenate([[self.time_s[0]]] + [rel_t + i * self.duration_s + self.time_s[0]
                                                 for i in range(n)])
        v = np.concatenate([[self.speed_mps[0]]] + [self.speed_mps[1:]] * n)
        # step convention: sample j starts step j; the junction sample starts a new copy
        g_steps = np.tile(self.grade[:-1], n)
        g = np.concatenate((g_steps, [self.grade[-1]]))
        return DriveCycle(f"{self.name} x{n}", t, v, g)

    def round_trip(self) -> DriveCycle:
        """Drive the cycle, then drive it back: speed and grade reversed and appended.

        Returns
        -------
        DriveCycle
            Named ``"<name> round trip"``, ``2n - 1`` samples, twice the duration and
            distance, net elevation change zero.

        Notes
        -----
        The return leg retraces the outbound road in reverse, so its step ``j`` mirrors
        outbound step ``n - 2 - j``: same duration and speeds in reverse order (same
        distance), grade with its sign flipped (the climb out is the descent back). The
        turnaround sample is shared. Hence ``sum(step_distance_m * grade[:-1]) == 0`` and
        ``elevation_m[-1] == 0`` up to rounding.

        References
        ----------
        Thesis §4.2.2: the SR 315 North case, driven out and back so that the net
        elevation gain is zero.
        """
        t_end = self.time_s[-1]
        t_back = t_end + (t_end - self.time_s[-2::-1])
        t = np.concatenate((self.time_s, t_back))
        v = np.concatenate((self.speed_mps, self.speed_mps[-2::-1]))
        g_out = self.grade[:-1]  # steps 0 … n-2
        g_back = -g_out[::-1]    # return steps 0 … n-2
        g = np.concatenate((g_out, g_back, [g_back[-1]]))
        return DriveCycle(f"{self.name} round trip", t, v, g)

    def with_grade(self, grade: Any) -> DriveCycle:
        """The same speed trace on a road of the given grade.

        Parameters
        ----------
        grade : float or array_like, shape (n,)
            Grade [rise/run]; a scalar means a constant grade.
        """
        return DriveCycle(self.name, self.time_s, self.speed_mps, grade)

    def without_grade(self) -> DriveCycle:
        """The same speed trace on a flat road (grade 0)."""
        return DriveCycle(self.name, self.time_s, self.speed_mps, np.zeros_like(self.speed_mps))

    def resample(self, dt_s: float = 1.0) -> DriveCycle:
        """The cycle on a uniform time grid.

        Parameters
        ----------
        dt_s : float
            New step [s], > 0.

        Returns
        -------
        DriveCycle
            Samples at ``time_s[0] + k * dt_s``; if the duration is not a multiple of
            ``dt_s`` the final sample ``time_s[-1]`` is appended (the last step is shorter),
            so the duration is kept.

        Notes
        -----
        Speed is linearly interpolated (the cycle's own piecewise-linear speed), so the
        distance is kept exactly when the new grid contains every old sample time (e.g.
        1 s → 0.5 s, or an integer-second trace with gaps → 1 s) and to the trapezoid
        error of the coarser grid otherwise. Grade is held forward: each new step takes
        the grade of the old step in which it starts.
        """
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be positive and finite, got {dt_s!r}")
        t0, t1 = float(self.time_s[0]), float(self.time_s[-1])
        m = int(math.floor((t1 - t0) / dt_s + 1e-9))
        t = t0 + dt_s * np.arange(m + 1)
        if t1 - t[-1] > 1e-9 * max(1.0, abs(t1)):
            t = np.append(t, t1)
        else:
            t[-1] = t1
        v = np.interp(t, self.time_s, self.speed_mps)
        idx = np.clip(np.searchsorted(self.time_s, t, side="right") - 1, 0, self.n_steps - 1)
        g = self.grade[idx]
        g[-1] = self.grade[-1]
        return DriveCycle(self.name, t, v, g)


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


# ---- CSV reading ----------------------------------------------------------------------------
_REQUIRED = ("time_s", "speed_mps")
_OPTIONAL = ("grade",)


def _parse_csv(text: str, source: str, *, extra_columns_ok: bool) -> tuple[np.ndarray, ...]:
    """Parse ``time_s,speed_mps[,grade]`` text, checking every row; returns (t, v, g, lines).

    Blank lines and lines starting with ``#`` are skipped (but counted in line numbers).
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = text.splitlines()
    header_line = None
    for i, raw in enumerate(lines, start=1):
        s = raw.strip()
        if s and not s.startswith("#"):
            header_line = i
            break
    if header_line is None:
        raise CycleFileError(source, "the file is empty; expected a header "
                             "'time_s,speed_mps[,grade]' and at least 2 data rows")
    cols = [c.strip() for c in lines[header_line - 1].split(",")]
    missing = [c for c in _REQUIRED if c not in cols]
    if missing:
        raise CycleFileError(
            source, f"header {','.join(cols)!r} lacks column(s) {', '.join(missing)}; expected "
            "'time_s,speed_mps[,grade]' (time in s, speed in m/s, grade as rise/run)",
            line=header_line)
    dup = sorted({c for c in cols if cols.count(c) > 1})
    if dup:
        raise CycleFileError(source, f"column(s) {', '.join(dup)} appear more than once",
                             line=header_line)
    unknown = [c for c in cols if c not in _REQUIRED + _OPTIONAL]
    if unknown and not extra_columns_ok:
        raise CycleFileError(
            source, f"unknown column(s) {', '.join(repr(c) for c in unknown)}; allowed are "
            "time_s, speed_mps and optionally grade", line=header_line)
    i_t, i_v = cols.index("time_s"), cols.index("speed_mps")
    i_g = cols.index("grade") if "grade" in cols else None
    ncol = len(cols)

    t_list: list[float] = []
    v_list: list[float] = []
    g_list: list[float] = []
    line_list: list[int] = []
    row = 0
    for lineno in range(header_line + 1, len(lines) + 1):
        s = lines[lineno - 1].strip()
        if not s or s.startswith("#"):
            continue
        row += 1
        fields = [f.strip() for f in s.split(",")]
        if len(fields) != ncol:
            raise CycleFileError(source, f"has {len(fields)} field(s), the header has {ncol}",
                                 row=row, line=lineno)
        vals = []
        for idx, col in ((i_t, "time_s"), (i_v, "speed_mps"), (i_g, "grade")):
            if idx is None:
                vals.append(0.0)
                continue
            try:
                x = float(fields[idx])
            except ValueError:
                raise CycleFileError(source, f"{col} {fields[idx]!r} is not a number",
                                     row=row, line=lineno) from None
            if not math.isfinite(x):
                raise CycleFileError(source, f"{col} is {fields[idx]!r} (must be finite)",
                                     row=row, line=lineno)
            vals.append(x)
        t, v, g = vals
        if v < 0:
            raise CycleFileError(source, f"negative speed {v:g} m/s", row=row, line=lineno)
        if abs(g) > GRADE_LIMIT:
            raise CycleFileError(
                source, f"grade {g:g} is beyond ±{GRADE_LIMIT} (grade is rise/run: "
                "write 5 % as 0.05)", row=row, line=lineno)
        if t_list and t <= t_list[-1]:
            raise CycleFileError(
                source, f"time_s {t:g} s does not increase (previous row: {t_list[-1]:g} s); "
                "time must be strictly increasing", row=row, line=lineno)
        t_list.append(t)
        v_list.append(v)
        g_list.append(g)
        line_list.append(lineno)
    if row < 2:
        raise CycleFileError(source, f"has {row} data row(s); a cycle needs at least 2")
    return (np.array(t_list), np.array(v_list), np.array(g_list), np.array(line_list))


def _check_uniform(t: np.ndarray, lines: np.ndarray, source: str) -> None:
    dt = np.diff(t)
    nominal = float(np.median(dt))
    bad = np.abs(dt - nominal) > 1e-6 * nominal + 1e-9
    if np.any(bad):
        k = _first_bad(bad) + 1  # 0-based sample index whose step in is off
        raise CycleFileError(
            source, f"time step {dt[k - 1]:g} s (from {t[k - 1]:g} s to {t[k]:g} s) differs "
            f"from the file's nominal step {nominal:g} s; a cycle file needs a uniform time "
            "grid (recorded traces with gaps: use simcore.cycles.resample_trace)",
            row=k + 1, line=int(lines[k]))


def _read_source(path_or_text: Any) -> tuple[str, str, str | None]:
    """Return (text, source label, default name)."""
    if hasattr(path_or_text, "read"):
        text = path_or_text.read()
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        label = str(getattr(path_or_text, "name", "<stream>"))
        return text, os.path.basename(label), Path(label).stem if label != "<stream>" else None
    if isinstance(path_or_text, bytes):
        return path_or_text.decode("utf-8"), "<text>", None
    if isinstance(path_or_text, str) and (
            "\n" in path_or_text or "\r" in path_or_text or not path_or_text.strip()):
        return path_or_text, "<text>", None
    path = Path(path_or_text)
    return path.read_text(encoding="utf-8"), path.name, path.stem


def load_cycle_csv(path_or_text: Any, name: str | None = None) -> DriveCycle:
    """Read a user drive cycle from CSV.

    Parameters
    ----------
    path_or_text : str, os.PathLike, bytes or file-like
        A path, an open file, or the CSV text itself (a ``str`` containing a newline).
    name : str, optional
        Cycle name; default the file stem (``"custom"`` for text).

    Returns
    -------
    DriveCycle

    Raises
    ------
    CycleFileError
        Naming the data row (1-based, header excluded) and line number, for: missing,
        unknown or duplicated columns; a row with the wrong number of fields; an
        unparseable or non-finite number; negative speed; ``|grade| > 0.35``; time not
        strictly increasing; a time step that differs from the file's nominal step (the
        median step); fewer than 2 data rows.
    FileNotFoundError
        If the path does not exist.

    Notes
    -----
    Format: a header line ``time_s,speed_mps`` or ``time_s,speed_mps,grade`` (any column
    order), then one row per sample: time [s], speed [m/s], grade [rise/run]. Blank lines
    and lines starting with ``#`` are ignored. Any uniform step is accepted (call
    :meth:`DriveCycle.resample` for 1 s).
    """
    text, source, stem = _read_source(path_or_text)
    t, v, g, lines = _parse_csv(text, source, extra_columns_ok=False)
    _check_uniform(t, lines, source)
    return DriveCycle(name or stem or "custom", t, v, g)


# ---- recorded traces ------------------------------------------------------------------------
def resample_trace(time_s: Any, speed_mps: Any, grade: Any = 0.0, *, name: str = "trace",
                   max_moving_gap_s: float = TRACE_MAX_MOVING_GAP_S,
                   rest_speed_mps: float = TRACE_REST_SPEED_MPS,
                   source: str | None = None) -> DriveCycle:
    """Put a recorded speed trace with gaps onto a 1 Hz grid.

    Parameters
    ----------
    time_s : array_like, shape (m,)
        Recorded sample times [s], strictly increasing, not necessarily uniform.
    speed_mps : array_like, shape (m,)
        Recorded speed [m/s].
    grade : float or array_like, shape (m,)
        Recorded grade [rise/run]; default 0.
    name : str
        Name of the resulting cycle.
    max_moving_gap_s : float
        Longest gap [s] filled while the vehicle moves (default 10 s).
    rest_speed_mps : float
        Speed [m/s] at or below which a gap end counts as standing (default 0.1 m/s).
    source : str, optional
        Label for error messages.

    Returns
    -------
    DriveCycle
        Samples at ``time_s[0] + k`` s up to ``time_s[-1]`` (the last step shorter if the
        recording does not end on a whole second).

    Raises
    ------
    CycleFileError
        For a gap longer than ``max_moving_gap_s`` with the vehicle moving at either end;
        such a gap hides driving that no rule can reconstruct: split the trace there.

    Notes
    -----
    Rule: speed is linearly interpolated across every gap (a step longer than 1 s); grade is
    held from the sample before the gap. A gap of any length is accepted when the speed at
    both of its ends is <= ``rest_speed_mps``: the vehicle was standing (GPS loggers such as
    those of the CMAP survey stop writing while the car stands), and linear interpolation
    between two rest speeds *is* an idle at (near) zero speed. A gap while moving is filled
    only up to ``max_moving_gap_s`` (a tunnel or a lost fix). The gap is kept as time, not
    cut out, so the trip's duration, its idle time and its recorded distance are preserved.

    Linear interpolation reproduces the recorded piecewise-linear speed, so the trapezoidal
    distance is preserved exactly (to rounding) when the recorded times are whole seconds
    past ``time_s[0]``, as in the bundled traces; otherwise within the trapezoid error of
    the re-gridding. The TSDC trip distances (``trips.csv``) are this same trapezoid.

    References
    ----------
    Transportation Secure Data Center (2007 CMAP survey), NREL, www.nrel.gov/tsdc.
    """
    label = source or name
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    g = np.broadcast_to(np.asarray(grade, dtype=float), t.shape)
    raw = DriveCycle(name, t, v, g)  # validates monotonic time, speed, grade
    dt = raw.dt_s
    for k in np.flatnonzero(dt > max_moving_gap_s + 1e-9):
        if v[k] > rest_speed_mps or v[k + 1] > rest_speed_mps:
            raise CycleFileError(
                label, f"gap of {dt[k]:g} s (from {t[k]:g} s to {t[k + 1]:g} s) while moving "
                f"({v[k]:.2f} → {v[k + 1]:.2f} m/s) is longer than {max_moving_gap_s:g} s; "
                "the driving in it cannot be reconstructed: split the trace there",
                row=int(k) + 2)
    return raw.resample(1.0)


# ---- bundled data ---------------------------------------------------------------------------
_EPA = "EPA (US Government work, public domain) via m0in92/EV_sim (MIT) commit f016ab4"
_FASTSIM = "NREL FASTSim 2.1.5 (Apache-2.0)"
_CMAP = "CMAP 2007 household travel survey GPS, NREL TSDC, via NREL FASTSim 2.1.5 (Apache-2.0)"

_BUNDLED_CYCLES: dict[str, tuple[str, str]] = {
    "udds": ("EPA Urban Dynamometer Driving Schedule (UDDS, LA4, FTP-72)", _EPA),
    "hwfet": ("EPA Highway Fuel Economy Test (Federal Highway Driving Schedule)", _EPA),
    "us06": ("EPA US06 Supplemental FTP (aggressive, high speed)", _EPA),
    "sc03": ("EPA SC03 Supplemental FTP (air-conditioning cycle)", _EPA),
    "nycc": ("EPA New York City Cycle", _EPA),
    "ftp75": ("EPA FTP-75 (505 s cold + 864 s stabilised + 505 s hot; soak omitted)", _EPA),
    "wltc_class3a": ("UNECE WLTC class 3a (v_max < 120 km/h)", _FASTSIM),
    "wltc_class3b": ("UNECE WLTC class 3b (v_max >= 120 km/h)", _FASTSIM),
}

_BUNDLED_TRACES: dict[str, tuple[str, str]] = {
    "cmap_4113492_1_trip1_20070517_0802":
        ("Recorded trip, Chicago area, 2007-05-17 08:02 (gaps resampled to 1 Hz)", _CMAP),
    "cmap_4113492_1_trip2_20070517_1620":
        ("Recorded trip, Chicago area, 2007-05-17 16:20 (gaps resampled to 1 Hz)", _CMAP),
    "cmap_4116721_2_trip1_20070409_0835":
        ("Recorded trip, Chicago area, 2007-04-09 08:35 (gaps resampled to 1 Hz)", _CMAP),
    "cmap_4116721_2_trip2_20070409_1554":
        ("Recorded trip, Chicago area, 2007-04-09 15:54 (gaps resampled to 1 Hz)", _CMAP),
    "tsdc_tripno_42648":
        ("Recorded trip with measured grade (TSDC trip 42648)",
         "NREL TSDC via NREL FASTSim 2.1.5 (Apache-2.0)"),
}


def _bundled_names() -> list[str]:
    return list(_BUNDLED_CYCLES) + [TRACE_PREFIX + s for s in _BUNDLED_TRACES]


def _data_text(parts: tuple[str, str], filename: str) -> str:
    return (resources.files("simcore") / parts[0] / parts[1] / filename).read_text("utf-8")


def _normalise(name: str) -> str:
    return str(name).strip().lower().replace("-", "")


@functools.cache
def _load_bundled_cycle(key: str) -> DriveCycle:
    fname = f"{key}.csv"
    t, v, g, lines = _parse_csv(_data_text(_CYCLES_DIR, fname), fname, extra_columns_ok=False)
    _check_uniform(t, lines, fname)
    return DriveCycle(key, t, v, g)


@functools.cache
def _load_bundled_trace(stem: str) -> DriveCycle:
    fname = f"{stem}.csv"
    t, v, g, _ = _parse_csv(_data_text(_TRACES_DIR, fname), fname, extra_columns_ok=True)
    return resample_trace(t, v, g, name=TRACE_PREFIX + stem, source=fname)


def load_trace(name: str) -> DriveCycle:
    """Load a bundled recorded trace, resampled to 1 Hz (rule: :func:`resample_trace`).

    Parameters
    ----------
    name : str
        Trace name with or without the ``trace:`` prefix, e.g. ``"tsdc_tripno_42648"`` or
        ``"trace:cmap_4113492_1_trip1_20070517_0802"``.

    Raises
    ------
    UnknownCycleError
        For a name that is not a bundled trace (the message lists them).
    """
    key = _normalise(name)
    stem = key[len(TRACE_PREFIX):] if key.startswith(TRACE_PREFIX) else key
    if stem not in _BUNDLED_TRACES:
        raise UnknownCycleError(name, [TRACE_PREFIX + s for s in _BUNDLED_TRACES])
    return _load_bundled_trace(stem)


def load_cycle(name: str) -> DriveCycle:
    """Load a bundled drive cycle or recorded trace by name.

    Parameters
    ----------
    name : str
        ``udds``, ``hwfet``, ``us06``, ``sc03``, ``nycc``, ``ftp75``, ``wltc_class3a``,
        ``wltc_class3b`` (case-insensitive, hyphens ignored) or ``trace:<stem>`` for a
        recorded trace (see :func:`list_cycles`).

    Returns
    -------
    DriveCycle
        1 Hz samples; the standard cycles are flat (grade 0).

    Raises
    ------
    UnknownCycleError
        For an unknown name; the message lists the valid ones.
    """
    key = _normalise(name)
    if key.startswith(TRACE_PREFIX):
        stem = key[len(TRACE_PREFIX):]
        if stem in _BUNDLED_TRACES:
            return _load_bundled_trace(stem)
    elif key in _BUNDLED_CYCLES:
        return _load_bundled_cycle(key)
    raise UnknownCycleError(name, _bundled_names())


def list_cycles() -> list[dict[str, Any]]:
    """The bundled cycles and traces with their statistics.

    Returns
    -------
    list of dict
        One dict per cycle, standard cycles first, with keys ``name``, ``kind``
        (``"cycle"`` or ``"trace"``), ``duration_s`` [s], ``distance_m`` [m],
        ``max_speed_mps`` [m/s], ``n_samples``, ``has_grade`` (bool), ``description`` and
        ``source``.
    """
    out = []
    for key, (desc, src) in _BUNDLED_CYCLES.items():
        out.append(_summary(load_cycle(key), key, "cycle", desc, src))
    for stem, (desc, src) in _BUNDLED_TRACES.items():
        out.append(_summary(load_trace(stem), TRACE_PREFIX + stem, "trace", desc, src))
    return out


def _summary(c: DriveCycle, name: str, kind: str, desc: str, src: str) -> dict[str, Any]:
    return {
        "name": name,
        "kind": kind,
        "duration_s": c.duration_s,
        "distance_m": c.total_distance_m,
        "max_speed_mps": c.max_speed_mps,
        "n_samples": int(c.time_s.size),
        "has_grade": bool(np.any(c.grade != 0)),
        "description": desc,
        "source": src,
    }

