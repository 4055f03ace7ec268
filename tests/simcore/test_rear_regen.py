"""The rear motor regenerates only when that returns energy to the bus (issue #23 item 6).

At low speed and light braking the AC induction machine's losses (its map's no-load column)
exceed the shaft power it would recover, so "regenerating" would draw from the battery: on
UDDS 118 of 352 braking steps did, 18.4 Wh in all. A controller brakes by friction there.
The expected values are worked out here by hand from the vehicle file's numbers and the
ADVISOR map's CSV (bilinear interpolation written with numpy, not the model's kernel).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from simcore.cycles import load_cycle
from simcore.powertrain import FLOW_FIELDS, N_FLOW, braking_flows, powertrain_of
from simcore.simulate import simulate
from simcore.vehicle import load_vehicle

VEH = load_vehicle("challenge_x_phev")
F = {name: i for i, name in enumerate(FLOW_FIELDS)}
MAP_CSV = (
    Path(__file__).resolve().parents[2]
    / "simcore/data/vehicles/challenge_x_phev/mc_ac75_input_power_kW.csv"
)
TORQUE_SCALE = 0.8978  # challenge_x_phev.toml [motor] torque_scale (torque and power)
R_WHEEL = 0.355
RATIO = 9.0
ETA_GEAR = 0.97
REAR_FRACTION = 0.4


def _map() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows = [ln for ln in MAP_CSV.read_text().splitlines() if not ln.startswith("#")]
    torque = np.array([float(x) for x in rows[0].split(",")[1:]]) * TORQUE_SCALE
    body = np.array([[float(x) for x in ln.split(",")] for ln in rows[1:]])
    speed_rad_s = body[:, 0] * math.pi / 30.0
    return speed_rad_s, torque, body[:, 1:] * 1000.0 * TORQUE_SCALE


SPEED, TORQUE, P_IN = _map()


def hand_motor_elec_w(w_m: float, t_m: float) -> float:
    """Bilinear in speed then torque, as ADVISOR's interp2 of mc_inpwr_map."""
    row = np.array([np.interp(w_m, SPEED, P_IN[:, j]) for j in range(TORQUE.size)])
    return float(np.interp(t_m, TORQUE, row))


def flows(v: float, p_wheel: float, scale: float = 1.0) -> np.ndarray:
    out = np.zeros(N_FLOW)
    braking_flows(powertrain_of(VEH), v, p_wheel, scale, out)
    return out


@pytest.mark.parametrize(
    ("v_mps", "brake_w"),
    [(1.0, 300.0), (1.5, 800.0), (3.0, 400.0), (2.0, 2000.0), (8.0, 6000.0), (15.0, 20000.0)],
)
def test_rear_machine_regenerates_only_when_it_returns_energy(v_mps, brake_w):
    """Light braking at 1 m/s: the rear share is 120 W at the wheel, -4.6 N*m at 242 rpm,
    where the map gives +645 W input (0.24 of the way from 0 to 1000 rpm between the no-load
    column's +761 W and -24.3 N*m's +145 W): the machine stays off. Harder or faster braking
    recovers, and the electrical power is the map's."""
    w_m = v_mps / R_WHEEL * RATIO
    t_m = -brake_w * REAR_FRACTION * ETA_GEAR / w_m  # all these cases are inside the envelope
    hand = hand_motor_elec_w(w_m, t_m)
    out = flows(v_mps, -brake_w)
    if hand >= 0.0:
        assert out[F["motor_elec_w"]] == 0.0
        assert out[F["motor_power_w"]] == 0.0
        assert out[F["rear_power_w"]] == 0.0
    else:
        assert out[F["motor_elec_w"]] == pytest.approx(hand, rel=1e-9)
        assert out[F["motor_power_w"]] == pytest.approx(t_m * w_m, rel=1e-12)
    # the wheels' braking power is accounted for: friction + rear machine + front path
    front_w = (out[F["bas_elec_w"]] * -1.0 / 0.85 + out[F["engine_drag_w"]]) / 0.92
    assert out[F["brake_power_w"]] - out[F["rear_power_w"]] + front_w == pytest.approx(
        brake_w, rel=1e-12
    )


def test_the_1_mps_case_is_a_draw_by_hand():
    """The docstring's arithmetic: the case the issue describes exists in the map."""
    w_m = 1.0 / R_WHEEL * RATIO
    assert hand_motor_elec_w(w_m, -300.0 * REAR_FRACTION * ETA_GEAR / w_m) == pytest.approx(
        645.0, abs=3.0
    )


def test_udds_braking_never_discharges_through_the_rear_machine():
    """Over UDDS, every braking step's rear machine either returns energy or is off, and it is
    off exactly where the map (by hand) says its losses exceed the recovery; the audit's rear
    regeneration is then the sum of what the map returns on the remaining steps."""
    r = simulate(load_cycle("udds"), strategy="ev_cs")
    s = r.steps
    v = 0.5 * (r.speed_mps[:-1] + r.speed_mps[1:])
    braking = (np.asarray(s["wheel_power_w"]) < 0) & (v > 0)
    elec = np.asarray(s["motor_elec_w"])
    assert braking.sum() == 352
    assert np.all(elec[braking] <= 0.0)
    off = 0
    want_j = 0.0
    dt = np.asarray(s["dt_s"])
    for k in np.flatnonzero(braking):
        w_m = v[k] / R_WHEEL * RATIO
        tmax = float(np.interp(w_m, *_envelope()))
        t_m = max(s["wheel_power_w"][k] * REAR_FRACTION * ETA_GEAR / w_m, -tmax)
        hand = hand_motor_elec_w(w_m, t_m)
        if hand >= 0.0:
            off += 1
            assert elec[k] == 0.0
        elif not s["regen_cut"][k]:
            assert elec[k] == pytest.approx(hand, rel=1e-9)
            want_j -= hand * dt[k]
    assert off == 118  # the count: these steps drew 18.4 Wh before
    regen_j = r.audit.joules["regen_rear"]
    assert regen_j == pytest.approx(want_j, rel=1e-9)
    assert abs(r.audit.joules["residual"]) <= 1e-9 * r.audit.joules["fuel"] + 1e-6


def _envelope() -> tuple[np.ndarray, np.ndarray]:
    """The motor's torque envelope [rad/s], [N*m] from its CSV, capped at 67 kW."""
    path = MAP_CSV.with_name("mc_ac75_max_torque.csv")
    rows = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    body = np.array([[float(x) for x in ln.split(",")] for ln in rows[1:]])
    w = body[:, 0] * math.pi / 30.0
    t = body[:, 1] * TORQUE_SCALE
    with np.errstate(divide="ignore"):
        t = np.where(w > 0, np.minimum(t, 67000.0 / np.where(w > 0, w, 1.0)), t)
    return w, t
