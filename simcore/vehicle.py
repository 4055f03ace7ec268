"""Vehicle parameters from a TOML file, and the road load of thesis eq. 3.1-3.4.

A vehicle is one TOML file under ``simcore/data/vehicles/`` (keys end with their unit, every
value carries its source) plus component maps as CSV files beside it. :func:`load_vehicle`
validates the file once with pydantic (``extra="forbid"``: a typo fails loudly, naming the
key; a value outside its physical range fails naming the key and the range), reads the maps,
applies the stated scaling rules and returns a frozen :class:`Vehicle` of SI quantities and
numpy arrays that the models use.
"""

from __future__ import annotations

import csv
import io
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from simcore.errors import UnknownVehicleError, VehicleFileError
from simcore.units import GRAVITY_MPS2, RAD_PER_S_PER_RPM, W_PER_KW

# --------------------------------------------------------------------------------------------
# The file schema (pydantic). Field descriptions are the documentation of template.toml.
# --------------------------------------------------------------------------------------------


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BodySpec(_Section):
    mass_kg: float = Field(gt=300, lt=10000, description="total vehicle mass [kg] (m in eq. 3.1-3.4)")
    drag_coefficient: float = Field(gt=0.1, lt=1.5, description="aerodynamic drag coefficient Cd [-] (eq. 3.3)")
    frontal_area_m2: float = Field(gt=0.5, lt=12, description="frontal area Af [m^2] (eq. 3.3)")
    air_density_kg_m3: float = Field(gt=0.5, lt=1.5, description="air density rho [kg/m^3] (eq. 3.3)")
    rolling_resistance_cr0: float = Field(ge=0, lt=0.05, description="stationary rolling resistance Cr0 [-] (eq. 3.2)")
    rolling_resistance_crv_s_m: float = Field(ge=0, lt=0.01, description="speed-dependent rolling resistance Crv [s/m] (eq. 3.2)")
    wheel_radius_m: float = Field(gt=0.15, lt=1.0, description="tyre rolling radius [m]")
    rear_brake_fraction: float = Field(ge=0, le=1, description="share of braking force on the rear (motor) axle [-]")


class DrivelineSpec(_Section):
    gear_ratios: list[float] = Field(min_length=1, max_length=12, description="gearbox ratios, first gear first [-]")
    final_drive_ratio: float = Field(gt=1, lt=10, description="front final-drive ratio [-]")
    transmission_efficiency: float = Field(gt=0.5, le=1, description="gearbox + final drive efficiency [-]")
    shift_up_engine_speed_rpm: float = Field(gt=500, lt=5000, description="economy shift rule: highest gear keeping the engine at or above this speed [rpm]")
    rear_reduction_ratio: float = Field(gt=1, lt=20, description="rear motor reduction ratio [-]")
    rear_gear_efficiency: float = Field(gt=0.5, le=1, description="rear reduction efficiency [-]")


class EngineSpec(_Section):
    fuel_map_csv: str = Field(description="fuel rate map [g/s] over speed [rpm] x torque [N*m], path relative to the vehicles folder or the TOML file")
    max_torque_csv: str = Field(description="max and closed-throttle torque [N*m] vs speed [rpm]")
    torque_scale: float = Field(gt=0.1, lt=10, description="scaling rule: torque axis and fuel rate times this factor [-]")
    idle_speed_rpm: float = Field(gt=300, lt=2000, description="idle speed [rpm]; below it the launch clutch slips")
    max_speed_rpm: float = Field(gt=2000, lt=10000, description="maximum engine speed [rpm]")
    map_fuel_lhv_j_per_g: float = Field(gt=10000, lt=60000, description="lower heating value of the fuel the map was measured on [J/g]")


class MotorSpec(_Section):
    input_power_map_csv: str = Field(description="electrical input power map [kW] over speed [rpm] x torque [N*m] (negative torque = generating)")
    max_torque_csv: str = Field(description="max motoring / generating torque [N*m] vs speed [rpm]")
    torque_scale: float = Field(gt=0.1, lt=10, description="scaling rule: torque axis and input power times this factor [-]")
    max_power_w: float = Field(gt=1000, lt=1e6, description="motor + power electronics mechanical power limit [W]")
    max_speed_rpm: float = Field(gt=1000, lt=30000, description="maximum motor speed [rpm]")


class StarterAlternatorSpec(_Section):
    max_power_w: float = Field(ge=0, lt=1e5, description="belted starter-alternator power limit [W] (front-axle regeneration)")
    efficiency: float = Field(gt=0.3, le=1, description="constant machine + inverter efficiency [-]")


class BatterySpec(_Section):
    cells_in_series: int = Field(ge=1, le=400, description="cells in series [-]")
    strings_in_parallel: int = Field(ge=1, le=200, description="parallel strings [-]")
    cell_capacity_ah: float = Field(gt=0.1, lt=500, description="cell capacity [Ah]")
    ocv_csv: str = Field(description="cell open-circuit voltage [V] vs SOC [-]")
    ocv_column: str = Field(description="column of ocv_csv to use")
    cell_resistance_discharge_ohm: float = Field(gt=0, lt=1, description="cell equivalent resistance, discharging [ohm] (eq. 3.5-3.6)")
    cell_resistance_charge_ohm: float = Field(gt=0, lt=1, description="cell equivalent resistance, charging [ohm] (eq. 3.5-3.6)")
    max_discharge_power_w: float = Field(gt=0, lt=1e6, description="pack discharge power limit [W]")
    max_charge_power_w: float = Field(gt=0, lt=1e6, description="pack charge power limit [W]")
    max_charge_current_a: float = Field(gt=0, lt=5000, description="pack charge current limit [A]")
    soc_max: float = Field(gt=0, le=1, description="upper SOC bound and default initial SOC [-]")
    soc_min: float = Field(ge=0, lt=1, description="lower SOC bound ('empty') [-]")


class AccessoriesSpec(_Section):
    electrical_load_w: float = Field(ge=0, lt=20000, description="constant electrical accessory load on the battery [W]")


class ChargerSpec(_Section):
    efficiency: float = Field(gt=0.3, le=1, description="wall-to-battery charging efficiency [-]")


class FuelSpec(_Section):
    name: str = Field(description="fuel name")
    co2_kg_per_gal: float = Field(gt=0, lt=20, description="CO2 per US gallon burnt [kg/gal]")
    lhv_j_per_g: float = Field(gt=10000, lt=60000, description="lower heating value [J/g]")
    density_g_per_l: float = Field(gt=500, lt=1200, description="density [g/L]")


class GridSpec(_Section):
    co2_kg_per_kwh: float = Field(ge=0, lt=3, description="default grid CO2 intensity [kg/kWh] at the wall")


class VehicleSpec(_Section):
    id: str
    name: str
    body: BodySpec
    driveline: DrivelineSpec
    engine: EngineSpec
    motor: MotorSpec
    starter_alternator: StarterAlternatorSpec
    battery: BatterySpec
    accessories: AccessoriesSpec
    charger: ChargerSpec
    fuel: FuelSpec
    grid: GridSpec


# --------------------------------------------------------------------------------------------
# The SI model handed to simcore.
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Vehicle:
    """SI parameters and maps of one vehicle (see ``template.toml`` for each quantity)."""

    id: str
    name: str
    spec: VehicleSpec
    mass_kg: float
    drag_coefficient: float
    frontal_area_m2: float
    air_density_kg_m3: float
    cr0: float
    crv_s_m: float
    wheel_radius_m: float
    rear_brake_fraction: float
    gear_ratios: np.ndarray  # gearbox x final drive, overall engine-to-wheel ratio per gear
    transmission_eff: float
    shift_up_speed_rad_s: float
    rear_ratio: float
    rear_gear_eff: float
    # engine map (scaled): speed grid [rad/s], torque grid [N*m], fuel [g/s] in B20
    eng_speed_rad_s: np.ndarray
    eng_torque_nm: np.ndarray
    eng_fuel_g_s: np.ndarray  # (n_speed, n_torque)
    eng_max_torque_nm: np.ndarray  # (n_speed,) on eng_max_speed_grid
    eng_max_speed_grid_rad_s: np.ndarray
    eng_idle_rad_s: float
    eng_max_rad_s: float
    # motor map (scaled): speed [rad/s], torque [N*m], electrical input power [W]
    mot_speed_rad_s: np.ndarray
    mot_torque_nm: np.ndarray
    mot_input_w: np.ndarray  # (n_speed, n_torque)
    mot_max_torque_nm: np.ndarray  # (n_speed_env,)
    mot_env_speed_rad_s: np.ndarray
    mot_max_power_w: float
    mot_max_rad_s: float
    bas_max_power_w: float
    bas_eff: float
    # battery pack
    capacity_c: float  # pack charge [C]
    ocv_soc: np.ndarray
    ocv_v: np.ndarray  # pack OCV [V]
    r_discharge_ohm: float
    r_charge_ohm: float
    batt_max_discharge_w: float
    batt_max_charge_w: float
    batt_max_charge_a: float
    soc_max: float
    soc_min: float
    aux_w: float
    charger_eff: float
    fuel_lhv_j_per_g: float
    fuel_density_g_per_l: float
    fuel_co2_g_per_g: float
    grid_co2_g_per_j: float

    @property
    def energy_capacity_j(self) -> float:
        """Nominal pack energy, capacity x mean OCV over SOC 0-1 [J]."""
        return float(self.capacity_c * np.trapezoid(self.ocv_v, self.ocv_soc))

    def summary(self) -> dict[str, Any]:
        """Headline numbers for listings (edge units allowed here: kWh, kW)."""
        from simcore.units import J_PER_KWH

        return {
            "id": self.id,
            "name": self.name,
            "mass_kg": self.mass_kg,
            "battery_energy_kwh": round(self.energy_capacity_j / J_PER_KWH, 3),
            "battery_nominal_voltage_v": round(float(np.interp(0.5, self.ocv_soc, self.ocv_v)), 1),
            "motor_max_power_kw": self.mot_max_power_w / W_PER_KW,
            "engine_max_power_kw": round(float(np.max(self.eng_max_torque_nm * self.eng_max_speed_grid_rad_s)) / W_PER_KW, 1),
            "soc_max": self.soc_max,
            "soc_min": self.soc_min,
            "fuel": self.spec.fuel.name,
        }


VEHICLES_PACKAGE = "simcore.data.vehicles"


def list_vehicles() -> list[str]:
    """Ids of the bundled vehicles (TOML files under ``simcore/data/vehicles``)."""
    root = resources.files(VEHICLES_PACKAGE)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml") and p.name != "template.toml")


_CACHE: dict[str, Vehicle] = {}


def load_vehicle(id_or_path: str | Path = "challenge_x_phev") -> Vehicle:
    """Load and validate a bundled vehicle by id, or a vehicle TOML file by path.

    Raises
    ------
    UnknownVehicleError
        Not a bundled id and not an existing file.
    VehicleFileError
        Unknown key, missing key, a value out of its range, or an unreadable map; the
        message names the file and the key.
    """
    key = str(id_or_path)
    if key in _CACHE:
        return _CACHE[key]
    if key in list_vehicles():
        traversable = resources.files(VEHICLES_PACKAGE) / f"{key}.toml"
        text = traversable.read_text(encoding="utf-8")
        base: Any = resources.files(VEHICLES_PACKAGE)
        label = f"bundled vehicle {key!r}"
    else:
        path = Path(key)
        if not path.is_file():
            raise UnknownVehicleError(
                f"unknown vehicle {key!r}: not a bundled vehicle ({', '.join(list_vehicles())}) "
                "and not a path to a TOML file"
            )
        text = path.read_text(encoding="utf-8")
        base = path.parent
        label = str(path)
    vehicle = vehicle_from_toml(text, base, label)
    _CACHE[key] = vehicle
    return vehicle


def vehicle_from_toml(text: str, base: Any, label: str = "vehicle file") -> Vehicle:
    """Validate TOML text and build the :class:`Vehicle`; map paths resolve against ``base``."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleFileError(f"{label}: not valid TOML: {exc}") from exc
    try:
        spec = VehicleSpec.model_validate(raw)
    except ValidationError as exc:
        problems = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err["loc"])
            if err["type"] == "extra_forbidden":
                problems.append(f"unknown key '{loc}'")
            elif err["type"] == "missing":
                problems.append(f"missing key '{loc}'")
            else:
                problems.append(f"key '{loc}': {err['msg']} (got {err.get('input')!r})")
        raise VehicleFileError(f"{label}: " + "; ".join(problems)) from None
    b = spec.battery
    if b.soc_min >= b.soc_max:
        raise VehicleFileError(f"{label}: key 'battery.soc_min' ({b.soc_min}) must be below 'battery.soc_max' ({b.soc_max})")

    def read(rel: str, key: str) -> str:
        try:
            return (base / rel).read_text(encoding="utf-8")
        except (OSError, FileNotFoundError) as exc:
            raise VehicleFileError(f"{label}: key '{key}': cannot read map {rel!r}: {exc}") from None

    e, m, d, body = spec.engine, spec.motor, spec.driveline, spec.body
    eng_rpm, eng_trq, eng_fuel = _read_map(read(e.fuel_map_csv, "engine.fuel_map_csv"))
    env = _read_columns(read(e.max_torque_csv, "engine.max_torque_csv"))
    mot_rpm, mot_trq, mot_kw = _read_map(read(m.input_power_map_csv, "motor.input_power_map_csv"))
    menv = _read_columns(read(m.max_torque_csv, "motor.max_torque_csv"))
    ocv = _read_columns(read(b.ocv_csv, "battery.ocv_csv"))
    if b.ocv_column not in ocv:
        raise VehicleFileError(f"{label}: key 'battery.ocv_column': column {b.ocv_column!r} not in {b.ocv_csv}")
    fuel = spec.fuel
    # B20 burns more mass than the diesel the map was measured on for the same work:
    # fuel_B20 = fuel_map * LHV_map / LHV_B20 (same brake efficiency assumed).
    lhv_ratio = e.map_fuel_lhv_j_per_g / fuel.lhv_j_per_g
    g_per_gal = fuel.density_g_per_l * 3.785411784
    return Vehicle(
        id=spec.id,
        name=spec.name,
        spec=spec,
        mass_kg=body.mass_kg,
        drag_coefficient=body.drag_coefficient,
        frontal_area_m2=body.frontal_area_m2,
        air_density_kg_m3=body.air_density_kg_m3,
        cr0=body.rolling_resistance_cr0,
        crv_s_m=body.rolling_resistance_crv_s_m,
        wheel_radius_m=body.wheel_radius_m,
        rear_brake_fraction=body.rear_brake_fraction,
        gear_ratios=np.asarray(d.gear_ratios, dtype=float) * d.final_drive_ratio,
        transmission_eff=d.transmission_efficiency,
        shift_up_speed_rad_s=d.shift_up_engine_speed_rpm * RAD_PER_S_PER_RPM,
        rear_ratio=d.rear_reduction_ratio,
        rear_gear_eff=d.rear_gear_efficiency,
        eng_speed_rad_s=eng_rpm * RAD_PER_S_PER_RPM,
        eng_torque_nm=eng_trq * e.torque_scale,
        eng_fuel_g_s=eng_fuel * e.torque_scale * lhv_ratio,
        eng_max_torque_nm=env["max_torque_Nm"] * e.torque_scale,
        eng_max_speed_grid_rad_s=env["speed_rpm"] * RAD_PER_S_PER_RPM,
        eng_idle_rad_s=e.idle_speed_rpm * RAD_PER_S_PER_RPM,
        eng_max_rad_s=e.max_speed_rpm * RAD_PER_S_PER_RPM,
        mot_speed_rad_s=mot_rpm * RAD_PER_S_PER_RPM,
        mot_torque_nm=mot_trq * m.torque_scale,
        mot_input_w=mot_kw * W_PER_KW * m.torque_scale,
        mot_max_torque_nm=menv["max_motor_torque_Nm"] * m.torque_scale,
        mot_env_speed_rad_s=menv["speed_rpm"] * RAD_PER_S_PER_RPM,
        mot_max_power_w=m.max_power_w,
        mot_max_rad_s=m.max_speed_rpm * RAD_PER_S_PER_RPM,
        bas_max_power_w=spec.starter_alternator.max_power_w,
        bas_eff=spec.starter_alternator.efficiency,
        capacity_c=b.strings_in_parallel * b.cell_capacity_ah * 3600.0,
        ocv_soc=ocv["soc"],
        ocv_v=ocv[b.ocv_column] * b.cells_in_series,
        r_discharge_ohm=b.cell_resistance_discharge_ohm * b.cells_in_series / b.strings_in_parallel,
        r_charge_ohm=b.cell_resistance_charge_ohm * b.cells_in_series / b.strings_in_parallel,
        batt_max_discharge_w=b.max_discharge_power_w,
        batt_max_charge_w=b.max_charge_power_w,
        batt_max_charge_a=b.max_charge_current_a,
        soc_max=b.soc_max,
        soc_min=b.soc_min,
        aux_w=spec.accessories.electrical_load_w,
        charger_eff=spec.charger.efficiency,
        fuel_lhv_j_per_g=fuel.lhv_j_per_g,
        fuel_density_g_per_l=fuel.density_g_per_l,
        fuel_co2_g_per_g=fuel.co2_kg_per_gal * 1000.0 / g_per_gal,
        grid_co2_g_per_j=spec.grid.co2_kg_per_kwh * 1000.0 / 3.6e6,
    )


def _data_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]


def _read_map(text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a 2-D map CSV: header ``rows\\cols,c1,c2,...``, then ``row,v1,v2,...``."""
    rows = list(csv.reader(io.StringIO("\n".join(_data_lines(text)))))
    cols = np.array([float(x) for x in rows[0][1:]])
    r = np.array([float(row[0]) for row in rows[1:]])
    values = np.array([[float(x) for x in row[1:]] for row in rows[1:]])
    return r, cols, values


def _read_columns(text: str) -> dict[str, np.ndarray]:
    rows = list(csv.reader(io.StringIO("\n".join(_data_lines(text)))))
    header = [h.strip() for h in rows[0]]
    data = np.array([[float(x) for x in row] for row in rows[1:]])
    return {h: data[:, i] for i, h in enumerate(header)}


# --------------------------------------------------------------------------------------------
# Road load, thesis eq. 3.1-3.4
# --------------------------------------------------------------------------------------------


def road_load_force_n(
    vehicle: Vehicle, speed_mps: np.ndarray, accel_mps2: np.ndarray, grade: np.ndarray
) -> np.ndarray:
    r"""Tractive force the wheels must give to follow the trace [N].

    Parameters
    ----------
    vehicle : Vehicle
    speed_mps : array [m/s]
    accel_mps2 : array [m/s^2]
    grade : array [-], rise over run (tan of the road angle)

    Notes
    -----
    Thesis eq. 3.1-3.4:

    .. math::
        F_{req} = F_{roll} + F_{aero} + m a + F_{grade}, \quad
        F_{roll} = (C_{r0} + C_{rv} v)\, m g \cos\theta, \quad
        F_{aero} = \tfrac12 \rho A_f C_d v^2, \quad
        F_{grade} = m g \sin\theta,\ \theta = \arctan(\text{grade}).

    Rolling resistance acts only while the vehicle moves (zero at standstill). The thesis
    writes eq. 3.2 without :math:`\cos\theta`; we keep the normal-force factor (it changes the
    rolling force by 0.5 % at a 10 % grade). Rotating inertia is not modelled (m only, as in
    eq. 3.1).

    References
    ----------
    Thesis (shared/seed/thesis.txt), section 3.1.1, eq. 3.1-3.4.
    """
    v = np.asarray(speed_mps, dtype=float)
    theta = np.arctan(np.asarray(grade, dtype=float))
    m, g = vehicle.mass_kg, GRAVITY_MPS2
    moving = v > 0
    f_roll = np.where(moving, (vehicle.cr0 + vehicle.crv_s_m * v) * m * g * np.cos(theta), 0.0)
    f_aero = 0.5 * vehicle.air_density_kg_m3 * vehicle.frontal_area_m2 * vehicle.drag_coefficient * v * v
    f_grade = m * g * np.sin(theta)
    return f_roll + f_aero + m * np.asarray(accel_mps2, dtype=float) + f_grade
