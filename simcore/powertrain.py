r"""The backward (quasi-static) powertrain model of the Challenge X PHEV, step by step.

Architecture (thesis Fig. 3.1-3.2): a through-the-road parallel hybrid. The diesel engine
drives the front wheels through the 6-speed automatic; the AC induction motor drives the rear
wheels through a reduction gear; the belted starter-alternator (BAS) starts the engine and
regenerates on the front axle while braking. The battery feeds the rear motor and the
accessories and takes regeneration from both machines. The engine can charge the battery
"through the road" (front wheels push, the rear motor generates).

The backward model: each 1 s step k of a drive cycle (from sample k to k+1) has a mean speed
:math:`v_k = (v(t_k)+v(t_{k+1}))/2`, acceleration :math:`a_k = (v(t_{k+1})-v(t_k))/\Delta t`
and mean grade, hence a wheel force :math:`F_k` (thesis eq. 3.1-3.4) and wheel power
:math:`P_{wh,k} = F_k v_k`. The **control** at a traction step is the rear-axle wheel power
:math:`P_{rear}`; the engine supplies the rest, :math:`P_{front} = P_{wh} - P_{rear}`
(thesis section 3.2: :math:`P_{wh} = P_{em} + P_{ice}`, :math:`P_{min} \le P_{em} \le P_{max}`).
Braking steps have one control: the largest regeneration the rear motor (its axle's share of
the braking force), the BAS (front share) and the battery can take, the rest by friction
brakes; a machine whose losses would exceed what it recovers stays off (friction instead). At standstill the engine is off and the battery feeds only the accessories.

This module precomputes, once per trip, what every strategy needs at each step (the
:class:`CandidateTable`: for each feasible control candidate the fuel rate, the battery
terminal power and the power flows), so strategies only choose among columns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from simcore.components import layout as L
from simcore.components.engine import engine_fuel_rate_g_s, engine_motoring_torque_nm
from simcore.components.gearbox import MAX_GEARS as GEARBOX_MAX_GEARS
from simcore.components.gearbox import (
    choose_gear,
    coupled_coast_gear,
    gear_operating_points,
    max_wheel_torque_nm,
)
from simcore.components.maps import _bracket
from simcore.components.motor import motor_input_power_w, motor_max_torque_nm, motor_power_guard
from simcore.cycles import DriveCycle
from simcore.vehicle import Vehicle, road_load_force_n


def powertrain_of(vehicle: Vehicle) -> np.ndarray:
    """Return the vehicle as the flat array the kernels take (:mod:`simcore.components.layout`)."""
    return L.pack(vehicle)


# Columns of a candidate's power flows (all [W] except fuel [g/s] and gear).
FLOW_FIELDS = (
    "fuel_rate_g_s",  # 0
    "battery_power_w",  # 1 terminal power incl. accessories (>0 discharging)
    "engine_power_w",  # 2 engine shaft power
    "motor_power_w",  # 3 rear motor shaft power (>0 motoring)
    "motor_elec_w",  # 4 rear motor electrical input
    "bas_elec_w",  # 5 starter-alternator electrical (<0 regenerating)
    "brake_power_w",  # 6 friction braking (>=0, power dissipated)
    "driveline_loss_w",  # 7 gearbox/final drive/slip + rear gear + BAS mechanical path losses
    "machine_loss_w",  # 8 motor + BAS electrical conversion losses
    "rear_power_w",  # 9 rear-axle wheel power (the control)
    "gear",  # 10 engaged gear index, -1 engine off (or turning declutched at standstill)
    "engine_drag_w",  # 11 motoring (friction + pumping) power the fuel-cut engine absorbs (>=0)
)
N_FLOW = len(FLOW_FIELDS)


@njit(cache=True)
def _rear_limits_w(pt: np.ndarray, v: float) -> tuple[float, float]:
    """Rear-axle wheel power range [W] the motor can give at speed ``v`` (gen < 0 < mot)."""
    w_wheel = v / pt[L.WHEEL_RADIUS_M]
    w_m = w_wheel * pt[L.REAR_RATIO]
    tmax = motor_max_torque_nm(pt, w_m)
    p_mech = tmax * w_m
    return -p_mech / pt[L.REAR_GEAR_EFF], p_mech * pt[L.REAR_GEAR_EFF]


MAX_GEARS = GEARBOX_MAX_GEARS
MAX_TORQUE_POINTS = 64  # torque-axis length of the engine and motor maps (checked in layout.pack)
_MOT_ROW = 4 + 2 * MAX_GEARS
_ENG_ROWS = _MOT_ROW + MAX_TORQUE_POINTS
CTX_SIZE = _ENG_ROWS + MAX_GEARS * MAX_TORQUE_POINTS


@njit(cache=True)
def _row_at_speed(
    pt: np.ndarray,
    speed_slot: int,
    torque_slot: int,
    table_slot: int,
    speed: float,
    ctx: np.ndarray,
    out: int,
) -> None:
    """Write the map's torque row at ``speed`` (linear in speed) to ``ctx[out:]``.

    Bilinear interpolation is separable: interpolating this row in torque afterwards gives
    exactly :func:`simcore.components.maps.interp2` at (speed, torque).
    """
    os_ = int(pt[speed_slot])
    ns = int(pt[speed_slot + 1])
    nt = int(pt[torque_slot + 1])
    ot = int(pt[table_slot])
    i, w = _bracket(pt, os_, ns, speed)
    r0 = ot + i * nt
    r1 = r0 + nt
    for j in range(nt):
        ctx[out + j] = (1.0 - w) * pt[r0 + j] + w * pt[r1 + j]


@njit(cache=True, inline="always")
def _row_value(pt: np.ndarray, torque_slot: int, ctx: np.ndarray, row: int, torque: float) -> float:
    """Linear interpolation in torque of a row written by :func:`_row_at_speed`."""
    ot = int(pt[torque_slot])
    nt = int(pt[torque_slot + 1])
    j, w = _bracket(pt, ot, nt, torque)
    return (1.0 - w) * ctx[row + j] + w * ctx[row + j + 1]


@njit(cache=True)
def step_context(pt: np.ndarray, v: float, ctx: np.ndarray) -> None:
    """Fill in what a traction step's candidates share.

    Wheel and motor speed, motor torque limit, the shift schedule's top gear, each gear's engine
    speed and torque limit, and the engine and motor maps' torque rows at this step's speeds.

    ``ctx[4 + g]`` engine speed in gear g (idle with a slipping clutch in first gear below
    idle; 0 where the gear cannot be used), ``ctx[4 + MAX_GEARS + g]`` its torque limit.
    """
    w_wheel = v / pt[L.WHEEL_RADIUS_M]
    w_m = w_wheel * pt[L.REAR_RATIO]
    ctx[0] = w_wheel
    ctx[1] = w_m
    ctx[2] = motor_max_torque_nm(pt, w_m)
    _row_at_speed(pt, L.MOT_SPEED, L.MOT_TORQUE, L.MOT_INPUT, w_m, ctx, _MOT_ROW)
    top = gear_operating_points(pt, w_wheel, ctx, 4, 4 + MAX_GEARS)
    ctx[3] = top
    for g in range(top + 1):
        if ctx[4 + g] > 0.0:
            _row_at_speed(
                pt,
                L.ENG_SPEED,
                L.ENG_TORQUE,
                L.ENG_FUEL,
                ctx[4 + g],
                ctx,
                _ENG_ROWS + g * MAX_TORQUE_POINTS,
            )


@njit(cache=True)
def traction_flows_ctx(
    pt: np.ndarray, ctx: np.ndarray, p_wheel: float, p_rear: float, out: np.ndarray
) -> bool:
    """Power flows of one traction candidate (``p_wheel > 0``); False if infeasible.

    ``out`` receives the :data:`FLOW_FIELDS` values. Per step the energy balance is
    ``engine + battery = wheel + brake + driveline_loss + machine_loss + battery_loss + aux``
    (the battery's own I^2 R loss is counted by the battery model).
    The gear follows :func:`simcore.components.gearbox.select_gear`'s schedule (top gear by
    the economy rule, kick-down while the torque is not available); the maps are read from
    the step's rows (:func:`step_context`), which equals bilinear interpolation.
    """
    w_wheel = ctx[0]
    w_m = ctx[1]
    ratio_r = pt[L.REAR_RATIO]
    eff_r = pt[L.REAR_GEAR_EFF]
    if p_rear == 0.0:
        t_m = 0.0
    elif p_rear > 0.0:
        t_m = p_rear / (w_wheel * ratio_r * eff_r)
    else:
        t_m = p_rear * eff_r / (w_wheel * ratio_r)
    if abs(t_m) > ctx[2] * (1.0 + 1e-9) + 1e-9:
        return False
    p_m = t_m * w_m
    if t_m == 0.0:
        p_elec = 0.0
    else:
        p_elec = motor_power_guard(_row_value(pt, L.MOT_TORQUE, ctx, _MOT_ROW, t_m), p_m)
    p_front = p_wheel - p_rear
    if p_front < -1e-9:
        return False
    gear = -1
    p_eng = 0.0
    fuel = 0.0
    if p_front > 1e-9:
        gear, w_e, t_e = choose_gear(pt, ctx, 4, 4 + MAX_GEARS, int(ctx[3]), p_front / w_wheel)
        if gear >= 0:
            p_eng = t_e * w_e
            fuel = _row_value(pt, L.ENG_TORQUE, ctx, _ENG_ROWS + gear * MAX_TORQUE_POINTS, t_e)
        if gear < 0:
            return False
    else:
        p_front = 0.0
    p_batt = p_elec + pt[L.AUX_W]
    if p_batt > pt[L.BATT_MAX_DISCHARGE_W] or p_batt < -pt[L.BATT_MAX_CHARGE_W]:
        return False
    out[0] = fuel
    out[1] = p_batt
    out[2] = p_eng
    out[3] = p_m
    out[4] = p_elec
    out[5] = 0.0
    out[6] = 0.0
    out[7] = (p_eng - p_front) + abs(p_m - p_rear)
    out[8] = p_elec - p_m
    out[9] = p_rear
    out[10] = gear
    out[11] = 0.0
    return True


@njit(cache=True)
def traction_flows(
    pt: np.ndarray, v: float, p_wheel: float, p_rear: float, out: np.ndarray
) -> bool:
    """:func:`traction_flows_ctx` for a single evaluation at speed ``v``."""
    ctx = np.zeros(CTX_SIZE)
    step_context(pt, v, ctx)
    return traction_flows_ctx(pt, ctx, p_wheel, p_rear, out)


@njit(cache=True)
def braking_flows(
    pt: np.ndarray, v: float, p_wheel: float, regen_scale: float, out: np.ndarray
) -> None:
    r"""Power flows of a braking step (``p_wheel <= 0``, no fuel).

    The rear motor regenerates its axle's share of the braking power (``rear_brake_fraction``)
    up to its torque/power limits, when that returns energy to the bus: where its map's
    electrical power at that torque is :math:`P_{elec}(\omega_m, T_m) \ge 0` (at low speed
    and light braking the machine's losses exceed the shaft power it would recover, so
    "regenerating" would discharge the battery), the controller leaves it off and the
    friction brakes take the rear share (issue #23 item 6). The belted starter-alternator (BAS) sits on the engine's
    crankshaft (thesis Fig. 3.1, section 1.1.2: the ISA is "used only for starting the engine
    and the regenerative braking on the front axle"), so it turns only when the engine does:
    to regenerate the front share, the clutch closes and the front wheels turn the engine,
    fuel cut off, through the gearbox in the schedule's gear
    (:func:`~simcore.components.gearbox.coupled_coast_gear`). The engine then absorbs its
    motoring torque (:func:`~simcore.components.engine.engine_motoring_torque_nm`), and the
    BAS gets what is left:

    .. math:: P_{BAS,mech} = \min\big(\eta_t P_{front} - T_{mot}(\omega_e)\,\omega_e,\
              P_{BAS,max}/\eta_{BAS}\big), \qquad P_{front} = (1 - f_{rear})\,P_{brake}

    The engine is coupled only when that is positive (and the gear exists: between idle and
    top engine speed); otherwise it stays stopped and declutched and the front share goes to
    the friction brakes. A vehicle without ``engine.displacement_l`` has no drag model, so
    its BAS does not regenerate. Both machines' regeneration is scaled by ``regen_scale`` in
    [0, 1] (1 = all they can; a smaller value when the battery cannot take it; the engine stays
    coupled and its drag is paid); friction brakes dissipate the rest.
    """
    r = pt[L.WHEEL_RADIUS_M]
    brake = -p_wheel  # >= 0 power to remove at the wheels
    p_rear = 0.0
    p_m = 0.0
    p_elec = 0.0
    p_bas_mech = 0.0
    p_bas_elec = 0.0
    p_drag = 0.0
    gear = -1
    if v > 0.0 and brake > 0.0:
        w_wheel = v / r
        w_m = w_wheel * pt[L.REAR_RATIO]
        rear_share = brake * pt[L.REAR_BRAKE_FRACTION]
        t_m = -rear_share * pt[L.REAR_GEAR_EFF] / (w_wheel * pt[L.REAR_RATIO])
        tmax = motor_max_torque_nm(pt, w_m)
        if -t_m > tmax:
            t_m = -tmax
        t_m *= regen_scale
        p_elec = motor_input_power_w(pt, w_m, t_m)
        if p_elec >= 0.0:
            # the machine's losses exceed what it would recover: it would draw from the bus
            # while braking, so the controller leaves it off and the friction brakes take
            # the rear share (issue #23 item 6)
            t_m = 0.0
            p_elec = 0.0
        p_m = t_m * w_m
        p_rear = p_m / pt[L.REAR_GEAR_EFF]  # wheel power taken by the rear machine (<= 0)
        front_share = brake * (1.0 - pt[L.REAR_BRAKE_FRACTION])
        if pt[L.ENG_DISPLACEMENT_L] > 0.0 and pt[L.BAS_MAX_POWER_W] > 0.0:
            g, w_e = coupled_coast_gear(pt, w_wheel)
            if g >= 0:
                drag = engine_motoring_torque_nm(pt, w_e) * w_e
                avail = front_share * pt[L.TRANSMISSION_EFF] - drag
                if avail > 0.0:
                    gear = g
                    p_drag = drag
                    p_bas_mech = avail
                    if p_bas_mech * pt[L.BAS_EFF] > pt[L.BAS_MAX_POWER_W]:
                        p_bas_mech = pt[L.BAS_MAX_POWER_W] / pt[L.BAS_EFF]
                    p_bas_mech *= regen_scale
                    p_bas_elec = -p_bas_mech * pt[L.BAS_EFF]
    front_taken = (p_bas_mech + p_drag) / pt[L.TRANSMISSION_EFF] if gear >= 0 else 0.0
    friction = brake + p_rear - front_taken
    if friction < 0.0:
        friction = 0.0
    out[0] = 0.0
    out[1] = p_elec + p_bas_elec + pt[L.AUX_W]
    out[2] = 0.0
    out[3] = p_m
    out[4] = p_elec
    out[5] = p_bas_elec
    out[6] = friction
    out[7] = (-p_rear + p_m) + (front_taken - p_bas_mech - p_drag)
    out[8] = (p_elec - p_m) + (p_bas_elec + p_bas_mech)
    out[9] = p_rear
    out[10] = gear
    out[11] = p_drag


@njit(cache=True)
def standstill_charge_flows(pt: np.ndarray, charge_w: float, out: np.ndarray) -> None:
    r"""Power flows of a standstill step with the engine idling, declutched, driving the BAS.

    The belted starter-alternator generates ``charge_w`` [W] electrical (capped at its
    rating) into the bus, so the battery gives :math:`P_{aux} - P_{charge}`; the engine turns
    at idle speed with the torque :math:`P_{charge} / (\eta_{BAS}\,\omega_{idle})` and its map
    gives the fuel rate. This is how a charge-sustaining hybrid holds its SOC floor while
    stopped (the accessories would otherwise drain the battery with the engine off).
    No gear is engaged (``gear`` = -1) and the wheels take no power.
    """
    w = pt[L.ENG_IDLE_RAD_S]
    p_elec = min(charge_w, pt[L.BAS_MAX_POWER_W])
    p_mech = p_elec / pt[L.BAS_EFF]
    for f in range(out.shape[0]):
        out[f] = 0.0
    out[0] = engine_fuel_rate_g_s(pt, w, p_mech / w)
    out[1] = pt[L.AUX_W] - p_elec
    out[2] = p_mech
    out[5] = -p_elec
    out[8] = p_mech - p_elec
    out[10] = -1


@njit(cache=True)
def step_setup(
    pt: np.ndarray, v: float, p: float, ctx: np.ndarray
) -> tuple[float, float, float, float, float]:
    """Fill the step context of a traction step and cap the demand at what the powertrain can give.

    Returns ``(p_capped, shortfall_w, rear_lo, rear_hi, front_max)`` [W].
    """
    step_context(pt, v, ctx)
    rear_lo, rear_hi = _rear_limits_w(pt, v)
    front_max = max_wheel_torque_nm(pt, ctx, 4, 4 + MAX_GEARS) * ctx[0]
    short = 0.0
    if p > rear_hi + front_max:
        short = p - (rear_hi + front_max)
        p = rear_hi + front_max
    return p, short, rear_lo, rear_hi, front_max


@njit(cache=True)
def candidate_grid(
    p: float, rear_lo: float, rear_hi: float, front_max: float, control_step_w: float
) -> tuple[int, int, int]:
    """Return the candidate order of a traction step: ``(first, j_hi, n)``.

    Candidate ``jj`` for ``jj`` in ``range(first, n)`` has rear power ``p`` (all-electric) for
    ``jj == -1`` and ``(j_hi - jj) * control_step_w`` otherwise (the grid, descending).
    """
    lo = max(rear_lo, p - front_max)
    hi = min(rear_hi, p)
    j_hi = math.floor(hi / control_step_w)
    if j_hi * control_step_w >= p - 1e-6:
        j_hi -= 1
    j_lo = math.ceil(lo / control_step_w - 1e-9)
    first = -1 if p <= rear_hi else 0
    return first, j_hi, j_hi - j_lo + 1


@njit(cache=True)
def evaluate_candidates(
    pt: np.ndarray,
    ctx: np.ndarray,
    p: float,
    j_hi: int,
    control_step_w: float,
    jj_from: int,
    n_grid: int,
    c: int,
    fuel: np.ndarray,
    batt: np.ndarray,
    rear: np.ndarray,
    tmp: np.ndarray,
    stop_lo: float,
    stop_hi: float,
) -> tuple[int, int, int]:
    """Evaluate candidates ``jj_from .. n_grid-1`` of :func:`candidate_grid`'s order.

    The feasible ones are appended to ``fuel``/``batt``/``rear`` from column ``c``.

    Stops early at the first feasible candidate whose battery power lies in
    ``[stop_lo, stop_hi]`` (pass an empty interval to evaluate all). Returns
    ``(c, chosen, next_jj)``: the new column count, the early stop's column or -1, and the
    next candidate index to evaluate.
    """
    max_cand = fuel.shape[0]
    for jj in range(jj_from, n_grid):
        if c >= max_cand:
            return c, -1, n_grid
        p_rear = p if jj < 0 else (j_hi - jj) * control_step_w
        if traction_flows_ctx(pt, ctx, p, p_rear, tmp):
            fuel[c] = tmp[0]
            batt[c] = tmp[1]
            rear[c] = tmp[9]
            c += 1
            if stop_lo <= tmp[1] <= stop_hi:
                return c, c - 1, jj + 1
    return c, -1, n_grid


@njit(cache=True)
def candidate_fallback(
    pt: np.ndarray,
    ctx: np.ndarray,
    p: float,
    rear_lo: float,
    rear_hi: float,
    front_max: float,
    tmp: np.ndarray,
) -> tuple[float, float]:
    """When no grid candidate is feasible (the demand sits on a limit between grid points).

    The exact limit splits, else the engine alone at its limit. Returns the (possibly reduced)
    demand and the extra shortfall [W]; ``tmp`` holds the flows.
    """
    lo = max(rear_lo, p - front_max)
    hi = min(rear_hi, p)
    if traction_flows_ctx(pt, ctx, p, hi, tmp) or traction_flows_ctx(pt, ctx, p, lo, tmp):
        return p, 0.0
    p_new = front_max * 0.999
    traction_flows_ctx(pt, ctx, p_new, 0.0, tmp)
    return p_new, p - p_new


@njit(cache=True)
def _build_table(
    pt: np.ndarray, v_mps: np.ndarray, p_demand_w: np.ndarray, control_step_w: float, max_cand: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n = v_mps.shape[0]
    fuel = np.zeros((n, max_cand))
    batt = np.zeros((n, max_cand))
    rear = np.zeros((n, max_cand))
    count = np.zeros(n, dtype=np.int32)
    kind = np.zeros(n, dtype=np.int8)  # 0 standstill, 1 braking/coast, 2 traction
    shortfall_w = np.zeros(n)
    p_wheel_w = p_demand_w.copy()
    tmp = np.zeros(N_FLOW)
    ctx = np.zeros(CTX_SIZE)
    for k in range(n):
        v = v_mps[k]
        p = p_wheel_w[k]
        if v <= 0.0 or p <= 0.0:
            braking_flows(pt, max(v, 0.0), min(p, 0.0) if v > 0.0 else 0.0, 1.0, tmp)
            batt[k, 0] = tmp[1]
            rear[k, 0] = tmp[9]
            count[k] = 1
            kind[k] = 0 if v <= 0.0 else 1
            if (
                v <= 0.0
            ):  # second standstill candidate: the engine idles and the BAS covers the accessories
                standstill_charge_flows(pt, pt[L.AUX_W], tmp)
                fuel[k, 1] = tmp[0]
                batt[k, 1] = tmp[1]
                rear[k, 1] = pt[L.AUX_W]  # the control of a standstill step: BAS charge power [W]
                count[k] = 2
            continue
        kind[k] = 2
        p, short, rear_lo, rear_hi, front_max = step_setup(pt, v, p, ctx)
        first, j_hi, n_grid = candidate_grid(p, rear_lo, rear_hi, front_max, control_step_w)
        c, _, _ = evaluate_candidates(
            pt,
            ctx,
            p,
            j_hi,
            control_step_w,
            first,
            n_grid,
            0,
            fuel[k],
            batt[k],
            rear[k],
            tmp,
            math.inf,
            -math.inf,
        )
        if c == 0:
            p, extra = candidate_fallback(pt, ctx, p, rear_lo, rear_hi, front_max, tmp)
            short += extra
            fuel[k, 0] = tmp[0]
            batt[k, 0] = tmp[1]
            rear[k, 0] = tmp[9]
            c = 1
        p_wheel_w[k] = p
        shortfall_w[k] = short
        count[k] = c
    return fuel, batt, rear, count, kind, shortfall_w, p_wheel_w


@dataclass(frozen=True)
class TripSteps:
    """Per-step demand of a cycle (n_steps = n_samples - 1), SI."""

    dt_s: np.ndarray
    speed_mps: np.ndarray  # mean speed over the step
    accel_mps2: np.ndarray
    grade: np.ndarray
    force_n: np.ndarray
    wheel_power_demand_w: np.ndarray  # demand of the trace (candidate tables cap it)
    distance_end_m: np.ndarray  # distance travelled at the end of each step
    trip_distance_m: float


def trip_steps(cycle: DriveCycle, vehicle: Vehicle) -> TripSteps:
    """Mean speed, acceleration, grade and wheel power of each step (thesis eq. 3.1-3.4)."""
    dt = np.asarray(cycle.dt_s, dtype=float)
    v_mean = np.asarray(cycle.step_speed_mps, dtype=float)  # (v[k] + v[k+1]) / 2
    accel = np.asarray(cycle.step_accel_mps2, dtype=float)  # (v[k+1] - v[k]) / dt
    g_mean = np.asarray(cycle.grade, dtype=float)[
        :-1
    ]  # grade[k] applies to step k (DriveCycle convention)
    force = road_load_force_n(vehicle, v_mean, accel, g_mean)
    p = force * v_mean
    dist = np.cumsum(v_mean * dt)
    return TripSteps(
        dt_s=dt,
        speed_mps=v_mean,
        accel_mps2=accel,
        grade=g_mean,
        force_n=force,
        wheel_power_demand_w=p,
        distance_end_m=dist,
        trip_distance_m=float(dist[-1]) if dist.size else 0.0,
    )


@dataclass(frozen=True)
class CandidateTable:
    """Feasible controls of every step: fuel rate, battery power and the control itself.

    Column ``j < count[k]`` of step ``k``: ``fuel_rate_g_s[k, j]`` [g/s],
    ``battery_power_w[k, j]`` [W] at the terminals (incl. accessories, >0 discharging) and
    ``rear_power_w[k, j]`` [W], the control (rear-axle wheel power). Traction steps list the
    all-electric candidate first (if feasible), then rear powers on the ``control_step_w``
    grid, descending (more engine power, more charging). Braking steps have one candidate
    (full regeneration; the simulation scales it down if the battery is full). Standstill
    steps have two: engine off (the accessories drain the battery) and the engine idling with
    the BAS covering the accessories (:func:`standstill_charge_flows`; its control
    ``rear_power_w[k, 1]`` is the BAS charge power, which :func:`simcore.problem.replay`
    reads on standstill steps).
    ``shortfall_w[k]`` is the wheel power the powertrain cannot give at step ``k`` and
    ``wheel_power_w[k]`` the demand it meets (the trace's, less the shortfall).
    Unused columns hold zeros.
    """

    fuel_rate_g_s: np.ndarray
    battery_power_w: np.ndarray
    rear_power_w: np.ndarray
    count: np.ndarray
    kind: np.ndarray
    shortfall_w: np.ndarray
    wheel_power_w: np.ndarray
    control_step_w: float

    @property
    def width(self) -> int:
        """Number of candidate columns."""
        return int(self.fuel_rate_g_s.shape[1])


def max_candidates(vehicle: Vehicle, control_step_w: float) -> int:
    """Upper bound on the column count: the rear power range over the grid step, plus three."""
    span = (
        vehicle.mot_max_power_w / vehicle.rear_gear_eff + vehicle.batt_max_charge_w + vehicle.aux_w
    )
    return int(math.ceil(span / control_step_w)) + 3


def build_candidates(
    steps: TripSteps, vehicle: Vehicle, control_step_w: float = 1000.0
) -> CandidateTable:
    """Evaluate every feasible control candidate of every step (numba)."""
    if not control_step_w > 0:
        raise ValueError(f"control_step_w must be > 0 W, got {control_step_w}")
    pt = powertrain_of(vehicle)
    fuel, batt, rear, count, kind, shortfall, p_met = _build_table(
        pt,
        steps.speed_mps,
        steps.wheel_power_demand_w,
        float(control_step_w),
        max_candidates(vehicle, control_step_w),
    )
    width = max(int(count.max()) if count.size else 1, 1)
    return CandidateTable(
        fuel_rate_g_s=np.ascontiguousarray(fuel[:, :width]),
        battery_power_w=np.ascontiguousarray(batt[:, :width]),
        rear_power_w=np.ascontiguousarray(rear[:, :width]),
        count=count,
        kind=kind,
        shortfall_w=shortfall,
        wheel_power_w=p_met,
        control_step_w=float(control_step_w),
    )
