"""The eco DP's cost surface H(v, P) (:mod:`simcore.eco_velocity`, module Notes)."""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from typing import TYPE_CHECKING

import numpy as np

from simcore import _eco_kernels as K
from simcore.components import layout as L
from simcore.powertrain import max_candidates
from simcore.vehicle import Vehicle

if TYPE_CHECKING:
    pass

from simcore.eco_velocity.road import (
    SURFACE_POWER_STEP_W,
    SURFACE_SPEED_STEP_MPS,
)

# ---- the cost surface --------------------------------------------------------------------------
_HULLS: OrderedDict[
    tuple, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
] = OrderedDict()
_HULL_CACHE_SIZE = 4


def cost_surface(
    vehicle: Vehicle,
    equivalence_factor: float,
    *,
    speed_max_mps: float,
    power_min_w: float,
    control_step_w: float = 1000.0,
    soc_min: float | None = None,
    soc_max: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Equivalent fuel rate H(v, P) [g/s] of the best power split (module Notes).

    Returns ``(v_axis, p_axis, rate, pmax)``: speeds [m/s] from 0.5 in 0.5 m/s steps, wheel
    powers [W] in 1 kW steps from ``power_min_w`` up to the powertrain's largest, the rate and
    the wheel power limit at each speed [W]. Battery power is weighed at the pack OCV in the
    middle of the SOC window, as the ECMS strategies do. The candidates' convex hulls do not
    depend on the factor and are cached per vehicle (a few MB); a new factor costs a min over
    each cell's hull (about a millisecond).
    """
    pt = L.pack(vehicle)
    smin = vehicle.soc_min if soc_min is None else soc_min
    smax = vehicle.soc_max if soc_max is None else soc_max
    voc = float(np.interp(0.5 * (smin + smax), vehicle.ocv_soc, vehicle.ocv_v))
    v_top = SURFACE_SPEED_STEP_MPS * math.ceil(speed_max_mps / SURFACE_SPEED_STEP_MPS + 1)
    v_top = max(v_top, 40.0)  # one cached table serves every road up to 144 km/h
    # the power axis avoids P = 0 (half a step off): there the motor carries no torque and the
    # battery only the accessories, a single cheap point that interpolation would spread over
    # a whole cell (at any P != 0 the machines' low-torque losses count)
    p_lo = SURFACE_POWER_STEP_W * (
        math.floor(min(power_min_w, -250e3) / SURFACE_POWER_STEP_W) + 0.5
    )
    key = (
        hashlib.sha1(pt.tobytes()).hexdigest(),
        float(control_step_w),
        v_top,
        p_lo,
        round(voc, 9),
    )
    hit = _HULLS.get(key)
    if hit is None:
        v_axis = np.arange(SURFACE_SPEED_STEP_MPS, v_top + 1e-9, SURFACE_SPEED_STEP_MPS)
        p_hi = (
            vehicle.mot_max_power_w / vehicle.rear_gear_eff + 400e3
        )  # beyond any limit; trimmed below
        p_axis = np.arange(p_lo, p_hi + 1e-9, SURFACE_POWER_STEP_W)
        hf, hc, hn, pmax = K.candidate_hulls(
            pt, v_axis, p_axis, float(control_step_w), max_candidates(vehicle, control_step_w), voc
        )
        n_keep = min(int(np.searchsorted(p_axis, pmax.max())) + 2, p_axis.size)
        hit = (
            v_axis,
            p_axis[:n_keep],
            np.ascontiguousarray(hf[:, :n_keep]),
            np.ascontiguousarray(hc[:, :n_keep]),
            np.ascontiguousarray(hn[:, :n_keep]),
            pmax,
        )
        _HULLS[key] = hit
        while len(_HULLS) > _HULL_CACHE_SIZE:
            _HULLS.popitem(last=False)
    else:
        _HULLS.move_to_end(key)
    v_axis, p_axis, hf, hc, hn, pmax = hit
    rate = K.rate_from_hulls(hf, hc, hn, float(equivalence_factor) / vehicle.fuel_lhv_j_per_g)
    return v_axis, p_axis, rate, pmax
