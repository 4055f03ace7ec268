"""Predicted velocity from the road: distance-indexed limits, stops and curves → 1 Hz DriveCycle.

A planning service knows the map, not the future speed, so it must predict the speed a driver
will follow (thesis §2.2–2.3). :func:`predict_velocity` turns the arrays of a road profile
(speed limit, stops with their kind, curvature, turn angles, grade — all against distance)
into a 1 Hz :class:`~simcore.cycles.DriveCycle`. It never sees a graph or a DEM: plain arrays
in, a drive cycle out.

The model, in four steps (details in :func:`predict_velocity`, Notes):

1. **Target speed** at every point: ``min(limit * traffic_factor, curve speed, turn speed)``,
   zero at the origin, the destination and every stop the driver makes.
2. **Backward pass** with the deceleration limit, ``v_i^2 = v_{i+1}^2 + 2 d ds``.
3. **Forward pass** with an acceleration limit that falls linearly with speed,
   ``a_max(v) = max(a_0 - b v, a_floor)``.
4. **Distance → time**: the acceleration is constant over each grid segment, so the time of
   each segment is exact; dwell times are inserted as standing seconds and the trajectory
   is sampled at whole seconds.

Driver behaviour is a :class:`DriverParams`; :data:`DRIVER_PRESETS` holds ``"calm"``,
``"typical"`` and ``"brisk"`` with the sources of their values.

Modules: :mod:`simcore.velocity.drivers` (driver parameters, presets, stop decisions),
:mod:`simcore.velocity.passes` (the numba backward/forward passes and their grid),
:mod:`simcore.velocity.predict` (validation of the profile arrays and the predictor).
"""

from __future__ import annotations

from simcore.velocity.drivers import (
    DRIVER_PRESETS,
    STOP_KINDS,
    DriverParams,
    accel_limit_mps2,
    turn_speed_mps,
)
from simcore.velocity.predict import (
    RoadConstraints,
    predict_velocity,
    road_constraints,
    samples_from_nodes,
)

__all__ = [
    "DRIVER_PRESETS",
    "STOP_KINDS",
    "DriverParams",
    "RoadConstraints",
    "accel_limit_mps2",
    "predict_velocity",
    "road_constraints",
    "samples_from_nodes",
    "turn_speed_mps",
]
