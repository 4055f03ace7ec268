"""simulate(cycle, vehicle, strategy) -> StrategyResult: one registered strategy on one cycle.

The problem and result types and the replay live in :mod:`simcore.problem` (re-exported here
for callers of the driver); this module only picks the strategy by name and runs it.
"""

from __future__ import annotations

import time
from typing import Any

from simcore.co2 import DEFAULT_CO2_BASIS, Co2BasisError, Co2Settings
from simcore.cycles import DriveCycle
from simcore.problem import (
    InvalidOptionError,
    StepDemand,
    StrategyResult,
    TripProblem,
    replay,
    step_soc,
)
from simcore.vehicle import Vehicle

__all__ = [
    "Co2Settings",
    "InvalidOptionError",
    "StepDemand",
    "StrategyResult",
    "TripProblem",
    "co2_settings",
    "replay",
    "simulate",
    "step_soc",
]


def simulate(
    cycle: DriveCycle,
    vehicle: Vehicle | str | None = None,
    strategy: str = "ev_cs",
    *,
    soc_init: float | None = None,
    soc_min: float | None = None,
    soc_max: float | None = None,
    co2: Co2Settings | None = None,
    control_step_w: float = 1000.0,
    **strategy_options: Any,
) -> StrategyResult:
    """Simulate one strategy on one cycle.

    Parameters
    ----------
    cycle : DriveCycle
    vehicle : Vehicle, bundled id or TOML path (default ``challenge_x_phev``)
    strategy : str
        A registered name (:func:`simcore.strategies.list_strategies`).
    soc_init, soc_min, soc_max : float [-], optional
    co2 : Co2Settings, optional
        Grid intensity [g/kWh], what the grid term prices and the charger efficiency of the
        wall basis, as one value (:mod:`simcore.co2`; default: the battery basis, the thesis's,
        with the vehicle file's intensity). From three separate values: :func:`co2_settings`.
    control_step_w : float [W]
        Control resolution of the candidate table.
    **strategy_options
        Passed to the strategy (e.g. ``kp``, ``horizon_s``, ``equivalence_factor``).
    """
    from simcore.strategies import get_strategy

    t0 = time.perf_counter()
    strat = get_strategy(strategy, **strategy_options)
    problem = TripProblem.create(
        cycle,
        vehicle,
        soc_init=soc_init,
        soc_min=soc_min,
        soc_max=soc_max,
        control_step_w=control_step_w,
        co2=co2,
    )
    return strat.solve(problem, started=t0)


def co2_settings(
    grid_co2_g_per_kwh: float | None = None,
    co2_basis: str | None = None,
    charger_efficiency: float | None = None,
) -> Co2Settings:
    """Return the :class:`simcore.co2.Co2Settings` of three separate values.

    For a command line's or a sweep point's values; a bad one is an
    :class:`InvalidOptionError` naming it, as :meth:`TripProblem.create` reports it.
    ``co2_basis`` None: the default basis.
    """
    try:
        return Co2Settings(
            grid_co2_g_per_kwh=grid_co2_g_per_kwh,
            basis=DEFAULT_CO2_BASIS if co2_basis is None else str(co2_basis),
            charger_efficiency=charger_efficiency,
        )
    except Co2BasisError as exc:
        raise InvalidOptionError(str(exc)) from None
