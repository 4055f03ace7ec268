"""The charge-depletion factor (simcore.replan) against full ECMS strategy runs: a brute-force
scan of the factor with the vehicle's engine start cost and with free starts, the rest of a
trip from a step on the way, and the plan's SOC path."""

from __future__ import annotations

import numpy as np
import pytest

from simcore.cycles import DriveCycle, load_cycle
from simcore.problem import TripProblem
from simcore.replan import FLOOR_MARGIN, REACHABLE_MARGIN, charge_depletion_factor
from simcore.strategies import get_strategy

FLOOR = 0.25
GRID = np.round(np.arange(0.0, 5.0 + 1e-9, 0.02), 6)  # the brute-force scan of s


def _ecms(problem: TripProblem, s: float, **start):
    """A full constant-factor ECMS run (its own loop and replay), the vehicle's start cost
    unless ``start`` says otherwise."""
    return get_strategy("ecms", equivalence_factor=float(s), penalty=False, **start).solve(problem)


@pytest.fixture(scope="module")
def udds3() -> TripProblem:
    """22.4 mi of UDDS from 0.95: past the all-electric range, so the factor aims at the floor."""
    return TripProblem.create(load_cycle("udds").repeat(3), soc_min=FLOOR)


@pytest.fixture(scope="module")
def udds1() -> TripProblem:
    """7.5 mi of UDDS: within the all-electric range (the floor is out of reach)."""
    return TripProblem.create(load_cycle("udds"), soc_min=FLOOR)


def _scan(problem: TripProblem, **start) -> tuple[float, np.ndarray]:
    """The largest grid factor whose full ECMS run ends at the target (the floor plus
    FLOOR_MARGIN, or within REACHABLE_MARGIN of the lowest end when even s = 0 ends above
    that), and every run's final SOC."""
    final = np.array([_ecms(problem, s, **start).soc_final for s in GRID])
    target = problem.soc_min + FLOOR_MARGIN
    if final[0] > target:
        target = final[0] + REACHABLE_MARGIN
    hit = np.flatnonzero(final <= target)
    return float(GRID[hit[-1]]), final


@pytest.mark.slow
@pytest.mark.parametrize("trip", ["udds3", "udds1"])
def test_the_factor_is_the_brute_force_scans_with_the_start_cost_and_without(trip, request):
    pr = request.getfixturevalue(trip)
    for start in ({}, {"engine_start_fuel_g": 0.0}):
        s_scan, final = _scan(pr, **start)
        # the bisection's premise: the final SOC rises with s (one crossing of the target)
        target = pr.soc_min + FLOOR_MARGIN
        if final[0] > target:
            target = final[0] + REACHABLE_MARGIN
        assert np.all(final[GRID <= s_scan] <= target) and np.all(final[GRID > s_scan] > target)
        cd = charge_depletion_factor(pr, **start)
        assert cd.within_all_electric_range == (trip == "udds1")
        assert s_scan <= cd.equivalence_factor < s_scan + 0.02
        # its lean run is the strategy's run: the same final SOC and SOC path
        run = _ecms(pr, cd.equivalence_factor, **start)
        assert cd.soc_final == pytest.approx(run.soc_final, abs=1e-9)
        np.testing.assert_allclose(cd.soc_path, run.soc, atol=1e-9)
    if trip == "udds3":
        # the start cost moves the factor: the free-start factor is not the vehicle's
        s_free = charge_depletion_factor(pr, engine_start_fuel_g=0.0).equivalence_factor
        assert charge_depletion_factor(pr).equivalence_factor > s_free + 0.2


def test_the_rest_of_a_trip_is_the_strategy_on_the_rest(udds3):
    """From a step on the way and another SOC: the factor and path of a full ECMS run on the
    rest of the cycle as a trip of its own (engine off at its start), found by the scan's rule
    (the run at the factor ends at the target, 0.02 higher ends above it)."""
    pr = udds3
    k = int(np.searchsorted(pr.cycle.distance_m, 0.4 * pr.trip_distance_m))
    c = pr.cycle
    rest = TripProblem.create(
        DriveCycle("rest", c.time_s[k:] - c.time_s[k], c.speed_mps[k:], c.grade[k:]),
        soc_init=0.7,
        soc_min=FLOOR,
    )
    cd = charge_depletion_factor(pr, from_step=k, soc_now=0.7, guess=3.0)
    assert not cd.within_all_electric_range
    run = _ecms(rest, cd.equivalence_factor)
    np.testing.assert_allclose(cd.soc_path, run.soc, atol=1e-9)
    assert run.soc_final <= FLOOR + FLOOR_MARGIN
    assert _ecms(rest, cd.equivalence_factor + 0.02).soc_final > FLOOR + FLOOR_MARGIN
    # the guess only shortens the search
    plain = charge_depletion_factor(pr, from_step=k, soc_now=0.7)
    assert plain.equivalence_factor == pytest.approx(cd.equivalence_factor, abs=2e-3)
    assert cd.runs < plain.runs


def test_at_the_floor_the_factor_is_charge_sustaining(udds3):
    from simcore.strategies._kernels import co2_parity_equivalence_factor

    cd = charge_depletion_factor(udds3, from_step=100, soc_now=FLOOR + 0.005)
    assert cd.equivalence_factor == pytest.approx(co2_parity_equivalence_factor(udds3))
    assert cd.soc_path[0] == FLOOR + 0.005 and cd.soc_path.size == udds3.cycle.time_s.size - 100


def test_a_guess_only_shortens_the_search_within_the_all_electric_range(udds1):
    """Out of reach of the floor the target moves (the lowest end + REACHABLE_MARGIN) after the
    guess's runs were judged against the floor: near or far, the answer is the one without."""
    plain = charge_depletion_factor(udds1)
    assert plain.within_all_electric_range
    for g in (plain.equivalence_factor, plain.equivalence_factor + 0.3, 1.0, 10.0):
        cd = charge_depletion_factor(udds1, guess=g)
        assert cd.within_all_electric_range
        assert cd.equivalence_factor == pytest.approx(plain.equivalence_factor, abs=1.001e-3)
    near = charge_depletion_factor(udds1, guess=plain.equivalence_factor)
    assert near.runs < plain.runs
