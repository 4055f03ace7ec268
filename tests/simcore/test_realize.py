"""Tests of simcore.velocity.realize: realized drives of one road (issue #24 items 1 and 5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simcore.velocity import DRIVER_PRESETS, accel_limit_mps2, predict_velocity
from simcore.velocity.realize import (
    DriveVariability,
    join_passes,
    realize_drive,
    realize_drives,
    realize_trip,
)
from simcore.velocity.realize_fit import trace_variability_fit


def _road() -> dict:
    """A 3 km road: three limit zones, a curve of radius 100 m, two stop signs, signals,
    a yield sign, a turn and a crossing."""
    d = np.arange(0.0, 3000.0 + 1e-9, 10.0)
    lim = np.where(d < 1000, 13.4, np.where(d < 2000, 22.0, 11.2))
    kappa = np.where((d >= 1400) & (d <= 1500), 0.01, 0.0)
    grade = 0.02 * np.sin(d / 500.0)
    stops = np.array([300.0, 600.0, 900.0, 1203.0, 1800.0, 2200.0, 2500.0, 2800.0])
    kinds = ["stop", "signal", "turn", "give_way", "signal", "stop", "crossing", "signal"]
    return dict(
        distance_m=d,
        speed_limit_mps=lim,
        stop_distance_m=stops,
        stop_kind=kinds,
        curvature_1_m=kappa,
        grade=grade,
    )


ROAD = _road()


def _posted_limit(pos_m: np.ndarray) -> np.ndarray:
    """The posted limit at positions, written independently of the code: on each 10 m segment
    the lower of its two end points' limits, at an input point the lower of its segments."""
    d, lim = ROAD["distance_m"], ROAD["speed_limit_mps"]
    seg = np.minimum(lim[:-1], lim[1:])
    j = np.clip(np.searchsorted(d, pos_m, side="right") - 1, 0, seg.size - 1)
    out = seg[j]
    on_node = np.isin(pos_m, d) & (j > 0)
    out[on_node] = np.minimum(out[on_node], seg[j[on_node] - 1])
    return out


def test_no_variability_is_the_prediction():
    pred = predict_velocity(**ROAD, driver="typical", seed=None)
    for seed in (0, 7):
        real = realize_drive(
            **ROAD, driver="typical", variability=DriveVariability.none(), rng=seed
        )
        np.testing.assert_array_equal(real.cycle.time_s, pred.time_s)
        np.testing.assert_array_equal(real.cycle.speed_mps, pred.speed_mps)
        np.testing.assert_array_equal(real.cycle.grade, pred.grade)


def test_no_variability_round_trip_is_the_predicted_round_trip():
    pred = predict_velocity(**ROAD, seed=None).round_trip().repeat(2)
    trip = realize_trip(ROAD, 3, 0, variability=DriveVariability.none(), passes=4)
    cyc = join_passes([p.cycle for p in trip], "x")
    np.testing.assert_array_equal(cyc.time_s, pred.time_s)
    np.testing.assert_array_equal(cyc.speed_mps, pred.speed_mps)
    np.testing.assert_array_equal(cyc.grade, pred.grade)


@pytest.mark.parametrize("driver", ["calm", "typical", "brisk"])
def test_never_above_the_limit_nor_a_curve_and_stops_at_every_stop_sign(driver):
    p = DRIVER_PRESETS[driver]
    var = DriveVariability()
    v_curve = math.sqrt(p.lateral_accel_mps2 / 0.01)
    for i in range(25):
        r = realize_trip(ROAD, 11, i, driver=driver)[0]
        v, pos = r.cycle.speed_mps, r.position_m
        assert np.all(v <= _posted_limit(pos) + 1e-9), "a realized drive exceeded the limit"
        in_curve = (pos >= 1400.0) & (pos <= 1500.0)
        assert np.all(v[in_curve] <= v_curve + 1e-9)
        for s_sign in (300.0, 2200.0):
            at = np.abs(pos - s_sign) < 1e-6
            assert np.any(at & (v == 0.0)), f"no stop at the stop sign at {s_sign} m"
        # comfort: no second accelerates faster than the law times the largest launch factor
        a = np.diff(v) / np.diff(r.cycle.time_s)
        a_cap = var.factor_clip * accel_limit_mps2(v[:-1], p)
        assert np.all(a <= a_cap + 1e-6)
        assert np.all(-a <= var.factor_clip * p.decel_mps2 + 1e-6)


def test_same_seed_same_drives_and_seeds_differ():
    a = realize_drives(ROAD, 4, 5)
    b = realize_drives(ROAD, 4, 5)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0].cycle.speed_mps, y[0].cycle.speed_mps)
    # realization i does not depend on how many are drawn
    c = realize_drives(ROAD, 2, 5)
    np.testing.assert_array_equal(a[1][0].cycle.speed_mps, c[1][0].cycle.speed_mps)
    durations = {float(x[0].cycle.time_s[-1]) for x in a}
    assert len(durations) > 1


def test_join_passes_of_one_drive_is_its_round_trip():
    c = realize_drive(**ROAD, rng=2).cycle
    rt = c.round_trip()
    j = join_passes([c, c], "j")
    np.testing.assert_array_equal(j.time_s, rt.time_s)
    np.testing.assert_array_equal(j.speed_mps, rt.speed_mps)
    np.testing.assert_array_equal(j.grade, rt.grade)


def test_signal_states_and_queues_match_their_analytic_means():
    """P(red) = r/C; dwell = w + h n, w ~ U(0, r), n ~ Poisson(q (r - w)):
    E[dwell] = r/2 + h q r/2 (23.8 s with the defaults)."""
    d = np.arange(0.0, 20000.0 + 1e-9, 10.0)
    sig = np.arange(500.0, 19600.0, 500.0)  # 39 signals
    road = dict(
        distance_m=d,
        speed_limit_mps=np.full(d.size, 15.0),
        stop_distance_m=sig,
        stop_kind=["signal"] * sig.size,
    )
    var = DriveVariability()
    made, dwell = [], []
    for i in range(40):
        r = realize_trip(road, 1, i)[0]
        inner = r.stop_distance_m[1:-1]
        made.append(inner.size)
        dwell.extend(r.stop_dwell_s[1:-1])
    n_sig = 40 * sig.size
    share = sum(made) / n_sig
    p = var.signal_red_s / var.signal_cycle_s
    assert abs(share - p) < 4 * math.sqrt(p * (1 - p) / n_sig)
    r_, h, q = var.signal_red_s, var.saturation_headway_s, var.queue_arrival_per_s
    mean = r_ / 2 + h * q * r_ / 2
    # sd of one dwell: Var(w) + h^2 (E[Var n | w] + Var E[n | w]) + 2 h Cov(w, q(r - w))
    var_d = r_**2 / 12 + h**2 * (q * r_ / 2 + q**2 * r_**2 / 12) - 2 * h * q * r_**2 / 12
    assert abs(np.mean(dwell) - mean) < 4 * math.sqrt(var_d / len(dwell))


def test_defaults_are_the_documented_fit():
    fit = trace_variability_fit()
    v = DriveVariability()
    assert fit["traces"] == 5
    assert v.accel_log_sd == pytest.approx(fit["accel_log_sd"], abs=0.005)
    assert v.decel_log_sd == pytest.approx(fit["decel_log_sd"], abs=0.005)
    assert v.cruise_log_sd == pytest.approx(fit["cruise_log_sd"], abs=0.0005)
    assert v.cruise_corr_m == pytest.approx(fit["cruise_corr_m"], rel=0.1)


def test_bad_variability_is_named():
    with pytest.raises(ValueError, match="accel_log_sd"):
        DriveVariability(accel_log_sd=-1.0)
    with pytest.raises(ValueError, match="signal_red_s"):
        DriveVariability(signal_red_s=100.0, signal_cycle_s=80.0)
    with pytest.raises(ValueError, match="realizations"):
        realize_drives(ROAD, 0, 1)
