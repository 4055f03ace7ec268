r"""Realized drives: a seeded stochastic driver on the predictor's road (issue #24 item 1).

The plan is made on one predicted drive (:func:`simcore.velocity.predict_velocity`); a real
drive of the same route differs. :func:`realize_drive` draws one such drive: the same road
constraints as the predictor (the speed limit, the curve and turn speeds, the yield speed,
every stop sign, the driver's comfort limits on acceleration and braking), with what varies
between real drives of one route drawn from a seeded generator. :func:`realize_drives` draws
``N`` of them for one route from one seed.

What varies (the parameters are a :class:`DriveVariability`; sources in its docstring):

1. **Signal states.** Each signal is a fixed-time signal of cycle ``C`` and red share
   ``r / C``, with a phase uniformly distributed and independent between signals and drives
   (no coordination, no green wave). A vehicle arriving at a random phase meets red with
   probability ``r / C`` and then waits the remaining red, uniform on ``(0, r)`` (the uniform
   term of Webster's delay). With the defaults (``C = 80 s``, ``r = 40 s``) this is the
   predictor's mean: P(stop) 0.5, mean wait 20 s.
2. **Queues.** Vehicles arrive at a red at ``q`` per second (Poisson); the ``n`` that came
   during the elapsed red ``r - w`` stand ahead and discharge at the saturation headway
   ``h``, so the dwell is ``w + h n``, ``n ~ Poisson(q (r - w))``.
3. **Stop signs, yields, crossings.** A stop sign is always a full stop; its dwell is
   lognormal around the driver's ``stop_sign_dwell_s``. A yield sign or a crossing is a
   full stop with the driver's probability (independent draws).
4. **Launches and braking.** Between two standstills the driver's acceleration law
   ``a_max(v)`` (:func:`simcore.velocity.accel_limit_mps2`) is scaled by one factor, and the
   braking into the next standstill by another, both lognormal with median 1 and the spreads
   fitted to the recorded traces (:mod:`simcore.velocity.realize_fit`), clipped to
   ``[1 / factor_clip, factor_clip]``.
5. **Cruise speed.** The cruise target ``limit * traffic_factor`` is multiplied by
   ``exp(e(s))``, ``e`` a stationary AR(1) process in distance with the fitted standard
   deviation and correlation length (the traces' within-cruise fluctuation), and then capped
   at the posted limit: a realized drive never exceeds the limit, nor any curve, turn or yield
   cap of the prediction (those are not scaled).

The passes, the grid and the distance-to-time step are the predictor's
(:mod:`simcore.velocity.passes`, :func:`simcore.velocity.samples_from_nodes`): the passes run
section by section between standstills with that section's factors (at a standstill the speed
is 0, so the sections are independent, and with all factors 1 this is the predictor's single
pass, exactly, without a jerk limit). With :meth:`DriveVariability.none` every draw is the
prediction's deterministic choice and the realized drive *is* the predicted one.

Left out: car following in a cruise, coordinated signals, a driver who exceeds the limit
(the recorded traces have no limits to fit it from), grade effects on the driver.

References
----------
F. V. Webster, "Traffic signal settings", Road Research Technical Paper 39, HMSO, 1958
(random arrivals at a fixed-time signal); Highway Capacity Manual 2010, ch. 18 (base
saturation flow 1900 veh/h/lane, i.e. a 1.9 s headway).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from simcore.cycles import DriveCycle
from simcore.velocity.drivers import (
    MIN_DWELL_S,
    DriverParams,
    resolve_driver,
    stop_decisions,
    turn_speed_mps,
)
from simcore.velocity.passes import NEAR_STOP_OFFSETS_M, backward_pass, forward_pass, internal_grid
from simcore.velocity.predict import (
    _checked_distance_and_limit,
    _checked_stops,
    _standstill_groups,
    _target_speed_mps,
    _turn_angles_deg,
    _unique_points,
    as_1d,
    samples_from_nodes,
)

__all__ = [
    "DriveVariability",
    "RealizedDrive",
    "join_passes",
    "realize_drive",
    "realize_drives",
    "realize_trip",
]


@dataclass(frozen=True)
class DriveVariability:
    """What varies between realized drives of one route (module notes for the model).

    Parameters
    ----------
    random_stops : bool
        Draw signal states, yield and crossing stops (False: the predictor's deterministic
        rule and mean dwells).
    signal_cycle_s : float
        Signal cycle ``C`` [s]. Default 80 s: with the red of 40 s the predictor's signal
        (P(stop) = r/C = 0.5, mean wait r/2 = 20 s, :class:`simcore.velocity.DriverParams`);
        typical urban fixed-time cycles are 60–120 s (HCM 2010 ch. 18; Webster 1958).
    signal_red_s : float
        Red time ``r`` [s] (default 40 s, see above).
    queue_arrival_per_s : float
        Arrival rate ``q`` of other vehicles at a red [1/s] (default 0.1: 360 veh/h/lane, a
        moderate urban flow; judgement).
    saturation_headway_s : float
        Discharge headway ``h`` of a queue [s] (default 1.9 s: HCM 2010 base saturation
        flow, 1900 veh/h/lane).
    stop_sign_dwell_log_sd : float
        Spread of the stop-sign dwell, lognormal around the driver's ``stop_sign_dwell_s``
        [-] (default 0.5; judgement: a 2 s median gives 0.9–4.5 s as the 5–95 % range).
    accel_log_sd : float
        Spread of the per-launch acceleration factor [-] (default 0.38: fitted,
        :func:`simcore.velocity.realize_fit.trace_variability_fit`, 62 launches in the five
        bundled traces).
    decel_log_sd : float
        Spread of the per-stop braking factor [-] (default 0.38: fitted, 25 stops).
    cruise_log_sd : float
        Standard deviation of the cruise-speed deviation ``e(s)`` [-] (default 0.068:
        fitted, the traces' within-cruise fluctuation, 3882 samples).
    cruise_corr_m : float
        Correlation length of ``e(s)`` [m] (default 290 m: fitted).
    factor_clip : float
        Launch and braking factors lie in ``[1 / factor_clip, factor_clip]`` (default 1.6,
        judgement: 1.6 times the typical law is 2.2 m/s^2 from rest and 2.4 m/s^2 of braking,
        above the traces' 95th percentiles of 1.3–1.6 m/s^2 of acceleration and 1.6–2.0 m/s^2
        of braking; the fitted lognormal puts about 11 % of the draws beyond each end).
    """

    random_stops: bool = True
    signal_cycle_s: float = 80.0
    signal_red_s: float = 40.0
    queue_arrival_per_s: float = 0.1
    saturation_headway_s: float = 1.9
    stop_sign_dwell_log_sd: float = 0.5
    accel_log_sd: float = 0.38
    decel_log_sd: float = 0.38
    cruise_log_sd: float = 0.068
    cruise_corr_m: float = 290.0
    factor_clip: float = 1.6

    def __post_init__(self) -> None:
        """Check the ranges (raises ValueError naming the field)."""
        for name in (
            "queue_arrival_per_s",
            "saturation_headway_s",
            "stop_sign_dwell_log_sd",
            "accel_log_sd",
            "decel_log_sd",
            "cruise_log_sd",
        ):
            x = getattr(self, name)
            if not (math.isfinite(x) and 0.0 <= x <= 10.0):
                raise ValueError(f"DriveVariability.{name} must lie in [0, 10], got {x!r}")
        if not (0.0 < self.signal_red_s <= self.signal_cycle_s <= 600.0):
            raise ValueError(
                "DriveVariability needs 0 < signal_red_s <= signal_cycle_s <= 600 s, got "
                f"{self.signal_red_s!r} and {self.signal_cycle_s!r}"
            )
        if not (self.cruise_corr_m > 0.0 and math.isfinite(self.cruise_corr_m)):
            raise ValueError(
                f"DriveVariability.cruise_corr_m must be > 0, got {self.cruise_corr_m!r}"
            )
        if not (1.0 <= self.factor_clip <= 3.0):
            raise ValueError(
                f"DriveVariability.factor_clip must lie in [1, 3], got {self.factor_clip!r}"
            )

    @classmethod
    def none(cls) -> DriveVariability:
        """No variability: every realized drive is the predicted one."""
        return cls(
            random_stops=False,
            queue_arrival_per_s=0.0,
            stop_sign_dwell_log_sd=0.0,
            accel_log_sd=0.0,
            decel_log_sd=0.0,
            cruise_log_sd=0.0,
        )

    def scaled(self, k: float) -> DriveVariability:
        """Return the spreads and the queue arrival rate times ``k`` (stop draws: ``k > 0``)."""
        if not (math.isfinite(k) and k >= 0.0):
            raise ValueError(f"the variability scale must be >= 0, got {k!r}")
        return replace(
            self,
            random_stops=self.random_stops and k > 0.0,
            queue_arrival_per_s=self.queue_arrival_per_s * k,
            stop_sign_dwell_log_sd=self.stop_sign_dwell_log_sd * k,
            accel_log_sd=self.accel_log_sd * k,
            decel_log_sd=self.decel_log_sd * k,
            cruise_log_sd=self.cruise_log_sd * k,
        )


@dataclass(frozen=True)
class RealizedDrive:
    """One realized drive of a road (one pass): the cycle and what was drawn.

    ``cycle`` the 1 Hz drive; ``position_m`` (per sample) the exact position [m];
    ``stop_distance_m``/``stop_dwell_s`` the standstills made (origin and destination
    included) and their dwell [s]; ``limit_mps`` (per sample) the posted limit at each
    sample's position [m/s]; ``stop_sign_distance_m`` the road's stop signs [m].
    """

    cycle: DriveCycle
    position_m: np.ndarray
    stop_distance_m: np.ndarray
    stop_dwell_s: np.ndarray
    limit_mps: np.ndarray
    stop_sign_distance_m: np.ndarray


def _signal_dwell(
    rng: np.random.Generator, v: DriveVariability, size: int
) -> tuple[np.ndarray, np.ndarray]:
    """Red or not, and the dwell [s] at ``size`` signals (module notes, items 1 and 2)."""
    red = rng.random(size) < v.signal_red_s / v.signal_cycle_s
    wait = rng.uniform(0.0, v.signal_red_s, size)
    ahead = rng.poisson(v.queue_arrival_per_s * (v.signal_red_s - wait))
    return red, wait + v.saturation_headway_s * ahead


def _stop_draws(
    kinds: np.ndarray, p: DriverParams, v: DriveVariability, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per stop: full stop?, dwell [s], pass-speed cap [m/s] (the predictor's rule without draws)."""
    full, dwell, cap = stop_decisions(kinds, p, None)
    m = kinds.size
    # every draw is made whatever the settings, so one seed gives the same stream of draws
    red, sig_dwell = _signal_dwell(rng, v, m)
    u = rng.random(m)
    z_sign = rng.standard_normal(m)
    if v.random_stops:
        sig = kinds == "signal"
        full[sig] = red[sig]
        dwell[sig] = np.where(red[sig], np.maximum(sig_dwell[sig], MIN_DWELL_S), 0.0)
        for kind, prob, mean_dwell in (
            ("give_way", p.give_way_stop_probability, p.give_way_dwell_s),
            ("crossing", p.crossing_stop_probability, p.crossing_dwell_s),
        ):
            idx = kinds == kind
            full[idx] = u[idx] < prob
            dwell[idx] = np.where(full[idx], max(mean_dwell, MIN_DWELL_S), 0.0)
        cap = np.where((kinds == "give_way") & ~full, p.give_way_speed_mps, np.inf)
    signs = kinds == "stop"
    dwell[signs] = np.maximum(
        p.stop_sign_dwell_s * np.exp(v.stop_sign_dwell_log_sd * z_sign[signs]), MIN_DWELL_S
    )
    return full, dwell, cap


def _cruise_factor(s: np.ndarray, v: DriveVariability, rng: np.random.Generator) -> np.ndarray:
    """``exp(e(s))`` on the grid ``s``: a stationary AR(1) process in distance (item 5)."""
    # on a 10 m lattice, interpolated to the grid (the grid is <= 2 m, finer near stops)
    lat = np.arange(s[0], s[-1] + 10.0, 10.0)
    xi = rng.standard_normal(lat.size)
    if v.cruise_log_sd == 0.0:
        return np.ones(s.size)
    a = math.exp(-10.0 / v.cruise_corr_m)
    e = np.empty(lat.size)
    e[0] = v.cruise_log_sd * xi[0]
    b = math.sqrt(1.0 - a * a) * v.cruise_log_sd
    for k in range(1, lat.size):
        e[k] = a * e[k - 1] + b * xi[k]
    return np.exp(np.interp(s, lat, e))


def _factors(n: int, sd: float, clip: float, rng: np.random.Generator) -> np.ndarray:
    z = rng.standard_normal(n)
    return np.clip(np.exp(sd * z), 1.0 / clip, clip)


def realize_drive(
    distance_m: Any,
    speed_limit_mps: Any,
    *,
    stop_distance_m: Sequence[float] | np.ndarray = (),
    stop_kind: Sequence[str] | np.ndarray = (),
    curvature_1_m: Any = None,
    grade: Any = None,
    turn_angle_deg: Any = None,
    driver: str | DriverParams = "typical",
    variability: DriveVariability | None = None,
    rng: np.random.Generator | int | None = 0,
    name: str = "realized",
) -> RealizedDrive:
    """Draw one realized drive of a road profile (module notes).

    The road arguments are those of :func:`simcore.velocity.predict_velocity` (same checks and
    errors); ``variability`` (default :class:`DriveVariability`) says what varies, ``rng`` a
    generator or a seed. With :meth:`DriveVariability.none` the cycle equals
    ``predict_velocity(..., seed=None)``.
    """
    p = resolve_driver(driver)
    var = DriveVariability() if variability is None else variability
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    s_in, lim_in = _checked_distance_and_limit(distance_m, speed_limit_mps)
    n = s_in.size
    kappa_in = (
        np.zeros(n) if curvature_1_m is None else np.abs(as_1d(curvature_1_m, "curvature_1_m", n))
    )
    grade_in = np.zeros(n) if grade is None else as_1d(grade, "grade", n)
    stop_s, kinds, stop_angle, angle_in = _checked_stops(
        s_in, stop_distance_m, stop_kind, turn_angle_deg
    )
    s0, lim0, kap0, grade0, ang0 = _unique_points(s_in, lim_in, kappa_in, grade_in, angle_in)

    # ---- stops: the road's, with the drawn states (as predict.road_constraints) ----
    full, dwell, pass_cap = _stop_draws(kinds, p, var, gen)
    turn = kinds == "turn"
    if np.any(turn):
        turn_angles = _turn_angles_deg(stop_s[turn], stop_angle, turn, s0, ang0)
        pass_cap[turn] = turn_speed_mps(np.maximum(turn_angles, p.turn_angle_min_deg), p)
    gs, gd, mid = _standstill_groups(s0, stop_s[full], dwell[full])
    slow = ~full & np.isfinite(pass_cap)
    slow_s, slow_cap = stop_s[slow], pass_cap[slow]
    near = (gs[:, None] + np.concatenate((-NEAR_STOP_OFFSETS_M, NEAR_STOP_OFFSETS_M))).ravel()
    near = near[(near > s0[0]) & (near < s0[-1])]
    s = internal_grid(s0, np.concatenate((gs, slow_s, mid, near)))

    # ---- target speed: limit x traffic factor x cruise factor, capped at the limit ----
    cap_pred = _target_speed_mps(s, s0, lim0, kap0, ang0, p)
    limit = _target_speed_mps(
        s, s0, lim0, np.zeros_like(kap0), None, replace(p, traffic_factor=1.0)
    )
    cruise = limit * p.traffic_factor
    other = np.where(cap_pred < cruise, cap_pred, np.inf)  # curves and turns: not scaled
    g = _cruise_factor(s, var, gen)
    cap = np.minimum(np.minimum(cruise * g, limit), other) if var.cruise_log_sd > 0 else cap_pred
    if slow_s.size:
        np.minimum.at(cap, np.searchsorted(s, slow_s), slow_cap)
    zpos = np.searchsorted(s, gs)
    cap[zpos] = 0.0
    dwell_node = np.zeros(s.size)
    dwell_node[zpos] = gd

    # ---- passes section by section between standstills, each with its own factors ----
    sections = zpos.size - 1
    f_acc = _factors(sections, var.accel_log_sd, var.factor_clip, gen)
    f_dec = _factors(sections, var.decel_log_sd, var.factor_clip, gen)
    jerk = -1.0 if p.jerk_mps3 is None else float(p.jerk_mps3)
    v = np.empty(s.size)
    for i in range(sections):
        a, b = int(zpos[i]), int(zpos[i + 1]) + 1
        vb = backward_pass(s[a:b], cap[a:b], float(p.decel_mps2 * f_dec[i]), jerk)
        v[a:b] = forward_pass(
            s[a:b],
            vb,
            float(p.accel_max_mps2 * f_acc[i]),
            float(p.accel_speed_slope_1_s * f_acc[i]),
            float(p.accel_min_mps2 * f_acc[i]),
            jerk,
        )
    t_k, v_k, s_k, g_k = samples_from_nodes(s, v, dwell_node, s0, grade0)
    lim_k = _target_speed_mps(
        np.clip(s_k, s0[0], s0[-1]),
        s0,
        lim0,
        np.zeros_like(kap0),
        None,
        replace(p, traffic_factor=1.0),
    )
    return RealizedDrive(
        cycle=DriveCycle(name, t_k, v_k, g_k),
        position_m=s_k,
        stop_distance_m=gs,
        stop_dwell_s=gd,
        limit_mps=lim_k,
        stop_sign_distance_m=stop_s[kinds == "stop"],
    )


def join_passes(passes: Sequence[DriveCycle], name: str) -> DriveCycle:
    """Join passes of a road into one trip: pass ``j`` odd is driven back (time reversed).

    The composition :meth:`DriveCycle.round_trip` and :meth:`DriveCycle.repeat` give a
    predicted round trip (the return retraces the outbound in reverse, grade negated), but
    with each pass its own drive: ``[p0, p1]`` is ``p0.round_trip()`` when ``p1 == p0``.
    A single pass is returned renamed.
    """
    if len(passes) == 1:
        c = passes[0]
        return DriveCycle(name, c.time_s, c.speed_mps, c.grade)
    v_parts: list[np.ndarray] = []
    dt_parts: list[np.ndarray] = []
    g_parts: list[np.ndarray] = []
    for j, c in enumerate(passes):
        v, dt, g = c.speed_mps, np.diff(c.time_s), c.grade[:-1]
        if j % 2:
            v, dt, g = v[::-1], dt[::-1], -g[::-1]
        v_parts.append(v if j == 0 else v[1:])
        dt_parts.append(dt)
        g_parts.append(g)
    g_steps = np.concatenate(g_parts)
    t = np.concatenate(
        ([passes[0].time_s[0]], passes[0].time_s[0] + np.cumsum(np.concatenate(dt_parts)))
    )
    return DriveCycle(name, t, np.concatenate(v_parts), np.concatenate((g_steps, [g_steps[-1]])))


def realize_drives(
    road: dict[str, Any],
    n: int,
    seed: int,
    *,
    driver: str | DriverParams = "typical",
    variability: DriveVariability | None = None,
    round_trips: int | None = None,
    name: str = "realized",
) -> list[list[RealizedDrive]]:
    """``n`` realized trips of one road from one seed; each trip is a list of passes.

    ``road`` holds :func:`realize_drive`'s road keywords (``distance_m``, ``speed_limit_mps``,
    ``stop_distance_m``, ...). A trip of ``round_trips`` round trips has ``2 * round_trips``
    passes (one otherwise), each drawn independently; :func:`join_passes` makes the trip's
    cycle. Realization ``i`` draws from ``SeedSequence(seed).spawn(n)[i]``, so it does not
    depend on ``n`` beyond its index or on the order the realizations are run in.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"the number of realizations must be a positive integer, got {n!r}")
    passes = 2 * int(round_trips) if round_trips else 1
    return [
        realize_trip(
            road, seed, i, driver=driver, variability=variability, passes=passes, name=name
        )
        for i in range(int(n))
    ]


def realize_trip(
    road: dict[str, Any],
    seed: int,
    index: int,
    *,
    driver: str | DriverParams = "typical",
    variability: DriveVariability | None = None,
    passes: int = 1,
    name: str = "realized",
) -> list[RealizedDrive]:
    """Realization ``index`` of :func:`realize_drives` (its passes), drawn on its own."""
    gen = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(index),)))
    return [
        realize_drive(
            **road, driver=driver, variability=variability, rng=gen, name=f"{name} {index}"
        )
        for _ in range(int(passes))
    ]
