"""Strategies behind the registry: contract, A-ECMS feedback, preview equivalence, ECMS penalty."""

from __future__ import annotations

import numpy as np
import pytest

from simcore.cycles import DriveCycle, load_cycle
from simcore.simulate import InvalidOptionError, TripProblem
from simcore.strategies import get_strategy, list_strategies
from simcore.strategies.ecms import penalty_weight
from simcore.strategies.preview import horizon_end_steps, noisy_preview

AUX_W = 700.0


@pytest.fixture(scope="module")
def udds() -> TripProblem:
    return TripProblem.create(load_cycle("udds"))


@pytest.fixture(scope="module")
def udds6() -> TripProblem:
    return TripProblem.create(load_cycle("udds").repeat(6))


@pytest.fixture(scope="module")
def hwfet4() -> TripProblem:
    return TripProblem.create(load_cycle("hwfet").repeat(4))


def test_registry_names():
    assert {"ev_cs", "ecms", "aecms", "aecms_preview", "dp"} <= set(list_strategies())


@pytest.mark.parametrize("problem_name", ["udds", "udds6"])
def test_contract_over_registry(problem_name, request):
    """Same shapes, SOC in the window, energy balance closed, for every registered strategy."""
    problem = request.getfixturevalue(problem_name)
    shapes = None
    for name in list_strategies():
        r = get_strategy(name).solve(problem)
        assert r.strategy == name
        got = {k: v.shape for k, v in r.steps.items()} | {
            "soc": r.soc.shape,
            "soc_ref": r.soc_ref.shape,
        }
        shapes = shapes or got
        assert got == shapes, name
        assert r.soc.shape == (problem.cycle.n_steps + 1,)
        assert r.soc.min() >= problem.soc_min - 1e-9, name
        assert r.soc.max() <= problem.soc_max + 1e-9, name
        s = r.steps
        lhs = s["engine_power_w"] + s["battery_power_w"]
        rhs = (
            s["wheel_power_w"]
            + s["brake_power_w"]
            + s["driveline_loss_w"]
            + s["machine_loss_w"]
            + s["engine_drag_w"]
            + AUX_W
        )
        np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-6, err_msg=name)
        assert np.isfinite(r.co2.co2_g) and np.isfinite(r.soc_ref_mse)
        summary = r.summary()
        assert "soc_ref_mse" in summary


def test_preview_t0_equals_aecms_step_for_step(udds6):
    a = get_strategy("aecms", kp=2.0, feedback="eq47").solve(udds6)
    b = get_strategy("aecms_preview", horizon_s=0.0, kp=2.0).solve(udds6)
    np.testing.assert_array_equal(a.steps["rear_power_w"], b.steps["rear_power_w"])
    np.testing.assert_array_equal(a.soc, b.soc)
    np.testing.assert_array_equal(a.extras["equivalence_factor"], b.extras["equivalence_factor"])


@pytest.mark.parametrize("problem_name", ["udds6", "hwfet4"])
def test_aecms_mse_falls_as_kp_rises(problem_name, request):
    """Thesis figs. 4.16-4.17: higher gain tracks SOC_ref more closely (kp 0.1 .. 16, a decade
    and more on each side of the knee)."""
    problem = request.getfixturevalue(problem_name)
    thesis = {"soc_reference": "linear", "feedback": "eq47"}  # eq. 4.6-4.7, not the defaults
    mse = [
        get_strategy("aecms", kp=kp, **thesis).solve(problem).soc_ref_mse
        for kp in (0.1, 1.0, 4.0, 16.0)
    ]
    # Between neighbouring gains a factor of 2 apart the MSE is not monotone (docs/REPRODUCTION.md's
    # gain sweep: UDDS x6 2.0e-4 at kp 0.25, 3.9e-4 at 0.5 since the BAS regenerates only with
    # the engine turning, issue 11 item 6), so the trend is tested over steps of 4-10x in kp.
    assert all(b < a for a, b in zip(mse[:-1], mse[1:], strict=True)), mse
    assert mse[3] < mse[0] / 10, mse


def test_aecms_holds_s_while_stopped(udds):
    r = get_strategy("aecms").solve(udds)
    s = r.extras["equivalence_factor"]
    stopped = udds.table().kind == 0
    # s used on a standstill step equals the one of the step before (no update while stopped)
    k = np.flatnonzero(stopped[1:] & stopped[:-1]) + 1
    np.testing.assert_array_equal(s[k], s[k - 1])


def test_preview_noise_is_seeded_and_changes_the_run(udds6):
    a = get_strategy("aecms_preview", horizon_s=30, preview_noise_std_mps=1.0, seed=3).solve(udds6)
    b = get_strategy("aecms_preview", horizon_s=30, preview_noise_std_mps=1.0, seed=3).solve(udds6)
    c = get_strategy("aecms_preview", horizon_s=30, preview_noise_std_mps=1.0, seed=4).solve(udds6)
    d = get_strategy("aecms_preview", horizon_s=30).solve(udds6)
    np.testing.assert_array_equal(a.soc, b.soc)
    assert not np.array_equal(a.soc, c.soc)
    assert not np.array_equal(a.soc, d.soc)


def test_noisy_preview_statistics():
    t = np.arange(20001.0)
    cyc = DriveCycle("flat", t, np.full(t.size, 20.0))
    e = np.asarray(noisy_preview(cyc, 0.5, 10.0, seed=1).speed_mps) - 20.0
    assert abs(e.std() - 0.5) < 0.05
    lag = np.corrcoef(e[:-10], e[10:])[0, 1]
    assert abs(lag - np.exp(-1.0)) < 0.05


def test_preview_cycle_must_share_time_base(udds):
    other = load_cycle("hwfet")
    with pytest.raises(InvalidOptionError):
        get_strategy("aecms_preview", preview_cycle=other).solve(udds)


def test_horizon_end_steps():
    t = np.arange(6.0)
    np.testing.assert_array_equal(horizon_end_steps(t, 0.0), [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(horizon_end_steps(t, 2.0), [2, 3, 4, 5, 5])


def test_penalty_weight_shape():
    assert penalty_weight(0.6, 0.6, 0.35, 3.0) == pytest.approx(1.0)
    assert penalty_weight(0.25, 0.6, 0.35, 3.0) == pytest.approx(2.0)
    assert penalty_weight(0.95, 0.6, 0.35, 3.0) == pytest.approx(0.0)
    assert penalty_weight(0.1, 0.6, 0.35, 3.0) == pytest.approx(2.0)  # clipped
    x = np.linspace(0.25, 0.95, 50)
    w = [penalty_weight(v, 0.6, 0.35, 3.0) for v in x]
    assert np.all(np.diff(w) <= 0)


def test_ecms_higher_s_keeps_more_charge(udds6):
    # free starts: s trades battery for running fuel. With the start fuel counted the fuel
    # need not rise with s: s = 2 rides the floor from mid-trip, where the SOC window forces
    # the engine on and off (211 starts, 2201 g with the default 2.27 g per start, against
    # 40 starts and 1747 g at s = 3.5).
    lo = get_strategy("ecms", equivalence_factor=2.0, penalty=False, engine_start_fuel_g=0.0).solve(
        udds6
    )
    hi = get_strategy("ecms", equivalence_factor=3.5, penalty=False, engine_start_fuel_g=0.0).solve(
        udds6
    )
    assert hi.soc_final > lo.soc_final
    assert hi.co2.fuel_g > lo.co2.fuel_g


@pytest.mark.parametrize(
    "name,opts",
    [
        ("aecms", {"kp": -1}),
        ("ecms", {"equivalence_factor": -1}),
        ("aecms_preview", {"horizon_s": -5}),
        ("dp", {"soc_points": 2}),
    ],
)
def test_bad_options_fail(name, opts):
    with pytest.raises(InvalidOptionError):
        get_strategy(name, **opts)
