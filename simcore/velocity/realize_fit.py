r"""The fit of the realized driver's spreads to the bundled recorded traces (issue #24 item 1).

:mod:`simcore.velocity.realize` varies three things of a driver between drives of one route:
the acceleration of each launch, the deceleration of each stop and the cruise speed along the
road. Their spreads are fitted here to the recorded 1 Hz traces the project bundles
(``simcore/data/traces``: four CMAP 2007 trips and TSDC trip 42648, from FASTSim 2.1.5, see
``/work/shared/data/README.md``), with :func:`trace_variability_fit`. The traces have no
coordinates and so no speed limits: the *level* of each quantity stays the predictor's
(:class:`simcore.velocity.DriverParams`, fitted to the same traces' percentiles), and only the
*spread around it* comes from here.

Definitions (all on the 1 Hz traces, steps with the forward-difference acceleration
:math:`a_k = v_{k+1} - v_k`):

* **Launch acceleration.** An acceleration event is a run of at least
  :data:`MIN_EVENT_STEPS` steps with :math:`a_k > 0.1` m/s\ :sup:`2` that starts below
  5 m/s and gains at least 5 m/s. Its strength is the event's mean ratio of :math:`a_k` to
  the typical driver's law :math:`a_{max}(v_k) = \max(1.4 - 0.040 v_k, 0.25)` (the mean, not
  the largest step, which the GPS speed noise inflates). The spread is the standard deviation
  of :math:`\ln` (strength) over the events: ``accel_log_sd``.
* **Braking.** A braking event is a run of at least :data:`MIN_EVENT_STEPS` steps with
  :math:`a_k < -0.1` that ends at or below 0.3 m/s and sheds at least 5 m/s. Its rate is its
  speed loss over its duration; ``decel_log_sd`` is the standard deviation of :math:`\ln`
  (rate).
* **Cruise speed.** A cruise is a run of at least 30 s with every speed above 8 m/s and
  :math:`|a_k| \le 0.5`. ``cruise_log_sd`` is the pooled standard deviation of
  :math:`\ln(v / \bar v_{cruise})` within cruises, and ``cruise_corr_m`` the distance at which
  the autocorrelation of that deviation (pooled over cruises, lag in samples times the mean
  speed) falls below :math:`e^{-1}`: the correlation length of the AR(1) process in distance
  that :mod:`simcore.velocity.realize` draws.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from simcore.cycles import DriveCycle

__all__ = ["MIN_EVENT_STEPS", "bundled_traces", "trace_variability_fit"]

#: Shortest acceleration or braking event counted [steps of 1 s].
MIN_EVENT_STEPS = 3
_A_THRESHOLD = 0.1
_LAUNCH_BELOW_MPS = 5.0
_GAIN_MPS = 5.0
_STOP_AT_MPS = 0.3
_CRUISE_MIN_S = 30
_CRUISE_ABOVE_MPS = 8.0
_CRUISE_ACCEL_MPS2 = 0.5


def bundled_traces() -> list[DriveCycle]:
    """Return the five bundled recorded traces at 1 Hz (:func:`simcore.cycles.load_trace`)."""
    from simcore.cycles.catalogue import _BUNDLED_TRACES, load_trace

    return [load_trace(stem) for stem in _BUNDLED_TRACES]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Start and exclusive end of every run of True in ``mask``."""
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def trace_variability_fit(cycles: Sequence[DriveCycle] | None = None) -> dict[str, Any]:
    """Fit the spreads of the realized driver to recorded traces (module notes).

    Returns ``accel_log_sd``, ``decel_log_sd``, ``cruise_log_sd`` [-], ``cruise_corr_m`` [m],
    the event counts (``launches``, ``brakings``, ``cruise_samples``) and the medians of the
    launch strength and braking rate [m/s^2] (for the record: the level stays the preset's).
    """
    traces = bundled_traces() if cycles is None else list(cycles)
    strength: list[float] = []
    rate: list[float] = []
    dev_all: list[np.ndarray] = []
    speeds: list[float] = []
    for c in traces:
        v = np.asarray(c.speed_mps, dtype=float)
        a = np.diff(v) / np.diff(np.asarray(c.time_s, dtype=float))
        law = np.maximum(1.4 - 0.040 * v[:-1], 0.25)
        for i, j in _runs(a > _A_THRESHOLD):
            if j - i >= MIN_EVENT_STEPS and v[i] < _LAUNCH_BELOW_MPS and v[j] - v[i] >= _GAIN_MPS:
                strength.append(float(np.mean(a[i:j] / law[i:j])))
        for i, j in _runs(a < -_A_THRESHOLD):
            if j - i >= MIN_EVENT_STEPS and v[j] <= _STOP_AT_MPS and v[i] - v[j] >= _GAIN_MPS:
                rate.append(float((v[i] - v[j]) / (c.time_s[j] - c.time_s[i])))
        ok = (v[:-1] > _CRUISE_ABOVE_MPS) & (v[1:] > _CRUISE_ABOVE_MPS)
        ok &= np.abs(a) <= _CRUISE_ACCEL_MPS2
        for i, j in _runs(ok):
            if j - i >= _CRUISE_MIN_S:
                seg = v[i : j + 1]
                dev_all.append(np.log(seg / seg.mean()))
                speeds.append(float(seg.mean()))
    ls, lr = np.log(strength), np.log(rate)
    pooled = np.concatenate(dev_all)
    # autocorrelation of the within-cruise deviation, pooled over cruises, by lag in samples
    var = float(np.mean(pooled**2))
    corr_lag = 1.0
    for lag in range(1, 120):
        pairs = [(d[:-lag] * d[lag:]) for d in dev_all if d.size > lag]
        if not pairs:
            break
        rho = float(np.mean(np.concatenate(pairs))) / var
        if rho < np.exp(-1.0):
            corr_lag = float(lag)
            break
    return {
        "accel_log_sd": float(np.std(ls, ddof=1)),
        "decel_log_sd": float(np.std(lr, ddof=1)),
        "cruise_log_sd": float(np.sqrt(var)),
        "cruise_corr_m": corr_lag * float(np.mean(speeds)),
        "launches": len(strength),
        "brakings": len(rate),
        "cruise_samples": int(pooled.size),
        "launch_strength_median": float(np.exp(np.median(ls))),
        "braking_rate_median_mps2": float(np.exp(np.median(lr))),
        "traces": len(traces),
    }
