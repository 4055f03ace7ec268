"""CO2 of a trip: fuel burnt plus grid electricity to recharge the battery (thesis 3.3).

Notes
-----
.. math::
    CO2 = m_f \\cdot c_{fuel} + E_{grid} \\cdot c_{grid}, \\qquad
    E_{grid} = \\frac{Q}{\\eta_{chg}} \\int_{SOC_{final}}^{SOC_{init}} V_{oc}(s)\\,ds

with :math:`c_{fuel}` = 9.09 kg CO2 per US gallon of B20 (thesis 3.3, its ref. [22]) over the
blend's density, :math:`c_{grid}` = 0.567 kg/kWh (Argonne, 2008 US mix, thesis Table 3.3) by
default, and :math:`E_{grid}` the wall energy that puts back the charge the trip used (the
open-circuit energy of the SOC swing over the charger efficiency; the battery's own resistive
loss while charging slowly is neglected). A trip that ends above its initial SOC gets a
negative grid term (a credit).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from simcore.units import J_PER_KWH, L_PER_GAL, M_PER_KM, M_PER_MI
from simcore.vehicle import Vehicle


@dataclass(frozen=True)
class Co2Totals:
    fuel_g: float
    fuel_gal: float
    grid_energy_kwh: float
    fuel_co2_g: float
    grid_co2_g: float
    co2_g: float
    co2_g_per_mi: float
    co2_g_per_km: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def battery_energy_between_j(vehicle: Vehicle, soc_low: float, soc_high: float) -> float:
    """Open-circuit energy between two SOCs, :math:`Q\\int V_{oc}\\,ds` [J] (signed)."""
    sign = 1.0
    if soc_low > soc_high:
        soc_low, soc_high, sign = soc_high, soc_low, -1.0
    grid = np.unique(np.concatenate(([soc_low, soc_high], vehicle.ocv_soc[(vehicle.ocv_soc > soc_low) & (vehicle.ocv_soc < soc_high)])))
    v = np.interp(grid, vehicle.ocv_soc, vehicle.ocv_v)
    return sign * vehicle.capacity_c * float(np.trapezoid(v, grid))


def grid_energy_j(vehicle: Vehicle, soc_initial: float, soc_final: float) -> float:
    """Wall energy to recharge from ``soc_final`` back to ``soc_initial`` [J]."""
    return battery_energy_between_j(vehicle, soc_final, soc_initial) / vehicle.charger_eff


def trip_co2(
    vehicle: Vehicle,
    *,
    fuel_g: float,
    soc_initial: float,
    soc_final: float,
    distance_m: float,
    grid_co2_g_per_kwh: float,
) -> Co2Totals:
    """Totals of one trip (see module notes)."""
    e_grid_kwh = grid_energy_j(vehicle, soc_initial, soc_final) / J_PER_KWH
    fuel_co2 = fuel_g * vehicle.fuel_co2_g_per_g
    grid_co2 = e_grid_kwh * grid_co2_g_per_kwh
    total = fuel_co2 + grid_co2

    def per(length_m: float) -> float:
        # per unit distance; NaN for a trip that does not move (or moves a denormal distance)
        x = total * length_m / distance_m if distance_m > 0 else math.nan
        return x if math.isfinite(x) else math.nan

    return Co2Totals(
        fuel_g=fuel_g,
        fuel_gal=fuel_g / (vehicle.fuel_density_g_per_l * L_PER_GAL),
        grid_energy_kwh=e_grid_kwh,
        fuel_co2_g=fuel_co2,
        grid_co2_g=grid_co2,
        co2_g=total,
        co2_g_per_mi=per(M_PER_MI),
        co2_g_per_km=per(M_PER_KM),
    )
