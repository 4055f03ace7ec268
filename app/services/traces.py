"""Per-step traces of a plan's strategies: stored with the plan, served as CSV.

A plan keeps, for each strategy, the per-step series of its :class:`StrategyResult` under
``plan["traces"][strategy]`` (never shown in the plan's JSON; ``GET
/v1/plans/{id}/trace.csv?strategy=...`` serves them). Each column is stored as little-endian
float32, zlib-compressed and base64-encoded: a 4 round-trip plan of 3,600 steps and four
strategies takes about 0.5 MB instead of about 1.5 MB of JSON numbers. float32 keeps 7
significant digits, more than the CSV prints.

Step ``k`` runs from sample ``k`` to ``k+1`` and is reported at its start (``time_s[k]``,
``distance_m[k]``, ``soc[k]``), as in ``phev-planner simulate --trace``.
"""

from __future__ import annotations

import base64
import csv
import io
import zlib
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from simcore.problem import StrategyResult

#: CSV columns: name -> (header with unit, description)
TRACE_COLUMNS: dict[str, str] = {
    "time_s": "time at the start of the step [s]",
    "distance_m": "distance travelled at the start of the step [m]",
    "speed_mps": "vehicle speed [m/s]",
    "grade": "road grade [rise/run]",
    "soc": "battery state of charge at the start of the step [-]",
    "engine_power_w": "engine shaft power [W]",
    "motor_power_w": "rear motor shaft power, > 0 motoring [W]",
    "battery_power_w": "battery terminal power incl. accessories, > 0 discharging [W]",
    "brake_power_w": "friction braking power dissipated, >= 0 [W]",
    "fuel_rate_g_s": "fuel mass rate [g/s]",
    # the energy audit's per-step terms (simcore.audit.TRACE_SERIES)
    "wheel_power_w": "wheel power the powertrain gives (the trace's, less the shortfall) [W]",
    "aero_power_w": "aerodynamic drag power at the wheel [W]",
    "rolling_power_w": "rolling resistance power at the wheel [W]",
    "grade_power_w": "grade power, > 0 climbing [W]",
    "inertia_power_w": "inertia power m a v, > 0 accelerating [W]",
    "engine_drag_w": "motoring drag of the fuel-cut engine while the BAS regenerates [W]",
    "driveline_loss_w": "gearbox, final drive, clutch slip and rear reduction losses [W]",
    "motor_loss_w": "rear motor and inverter losses [W]",
    "starter_alternator_loss_w": "starter-alternator losses [W]",
    "battery_loss_w": "battery I^2 R loss [W]",
    "engine_loss_w": "engine loss, fuel power - shaft power [W]",
    "accessories_w": "accessory load [W]",
    "shortfall_w": "wheel power asked for and not given [W]",
}
ENCODING = "f4-zlib-base64"
#: A trace as read back from the store (``app/store/packing.py``): float32 arrays in memory.
ARRAY_ENCODING = "f4-array"


def _pack(x: np.ndarray) -> str:
    return base64.b64encode(zlib.compress(np.asarray(x, dtype="<f4").tobytes(), 6)).decode("ascii")


def _unpack(text: str) -> np.ndarray:
    return np.frombuffer(zlib.decompress(base64.b64decode(text)), dtype="<f4").astype(np.float64)


def step_columns(result: StrategyResult) -> dict[str, np.ndarray]:
    """The :data:`TRACE_COLUMNS` of a :class:`simcore.simulate.StrategyResult` (n-1 steps)."""
    s = result.steps
    out = {
        "time_s": result.time_s[:-1],
        "distance_m": result.distance_m[:-1],
        "speed_mps": result.speed_mps[:-1],
        "grade": result.grade[:-1],
        "soc": result.soc[:-1],
        "engine_power_w": s["engine_power_w"],
        "motor_power_w": s["motor_power_w"],
        "battery_power_w": s["battery_power_w"],
        "brake_power_w": s["brake_power_w"],
        "fuel_rate_g_s": s["fuel_rate_g_s"],
    }
    if result.audit is not None:
        for name in TRACE_COLUMNS:
            if name not in out:
                out[name] = result.audit.series[name]
    return out


def encode_trace(result: StrategyResult) -> dict[str, Any]:
    """A strategy result's per-step columns in the stored (compact) form."""
    cols = step_columns(result)
    return {
        "encoding": ENCODING,
        "n_steps": int(cols["time_s"].shape[0]),
        "columns": {k: _pack(v) for k, v in cols.items()},
    }


def decode_trace(stored: dict[str, Any]) -> dict[str, np.ndarray]:
    """The trace's columns as float64 (from the float32 stored), in :data:`TRACE_COLUMNS` order."""
    cols = stored["columns"]  # a plan stored before the audit has only the first ten
    if stored.get("encoding") == ARRAY_ENCODING:
        return {
            k: np.asarray(cols[k], dtype="<f4").astype(np.float64)
            for k in TRACE_COLUMNS
            if k in cols
        }
    if stored.get("encoding") != ENCODING:
        raise ValueError(f"unknown trace encoding {stored.get('encoding')!r}")
    return {k: _unpack(cols[k]) for k in TRACE_COLUMNS if k in cols}


def trace_csv(columns: dict[str, np.ndarray]) -> str:
    """CSV text: a header of the column names (units in the names), one row per step."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = list(columns)
    w.writerow(names)
    data = np.column_stack([columns[n] for n in names])
    for row in data:
        w.writerow([f"{v:.7g}" for v in row])
    return buf.getvalue()


def results_csv(strategies: dict[str, dict[str, Any]]) -> str:
    """The plan's results table as CSV: one row per strategy (the JSON's units)."""
    keys = (
        "co2_g_per_mi",
        "co2_g_per_km",
        "co2_g",
        "fuel_co2_g",
        "grid_co2_g",
        "fuel_g",
        "fuel_gal",
        "grid_energy_kwh",
        "soc_initial",
        "soc_final",
        "soc_ref_mse",
        "distance_m",
        "duration_s",
        "shortfall_steps",
    )
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("strategy", *keys))
    for name, s in strategies.items():
        w.writerow((name, *("" if s.get(k) is None else s.get(k) for k in keys)))
    return buf.getvalue()
