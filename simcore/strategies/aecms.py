r"""Adaptive ECMS: the equivalence factor follows the SOC reference by feedback (thesis 4.3).

Notes
-----
At each sample :math:`k` at which the vehicle moves (a step with speed > 0), once every
``update_period_s`` (1 s in the thesis), the factor is updated by eq. 4.7

.. math:: s_{k+1} = \tfrac12 (s_k + s_{k-1}) + k_p \left(SOC_{ref}(k) - SOC(k)\right)

and :math:`s_{k+1}` is used over the step :math:`k \to k+1` (ECMS choice of eq. 4.4 without
the penalty weight; the SOC window is a hard constraint). While the vehicle stands still
:math:`s` is held. In the thesis :math:`SOC_{ref}` is linear in distance from ``soc_init`` to
``soc_min`` over the trip (eq. 4.6, ``soc_reference="linear"``); ``"energy"`` or ``"dp"``
follows the road instead (:mod:`simcore.strategies._reference`). The defaults (issue #23
item 3, measured in docs/VEHICLE.md, "A-ECMS SOC references") are ``"dp"`` with the
proportional law :math:`s_{k+1} = s_0 + k_p (SOC_{ref}(k) - SOC(k))` at kp = 40 for plain
A-ECMS (eq. 4.7 integrates the error and swings the factor on hills), and ``"dp"`` with
eq. 4.7 at kp = 2 for the finite-horizon variant; ``feedback="eq47", kp=2,
soc_reference="linear"`` is the thesis's.

Averaging the last two factors keeps the level, so the law integrates the SOC error: a trip
that stays below the reference makes battery energy ever dearer. :math:`s_0 = s_{-1}` is the
CO2-parity factor (:func:`simcore.strategies._kernels.co2_parity_equivalence_factor`, about
2.71 with the thesis's fuel and grid figures): the factor at which DP's terminal cost (grid
CO2 of recharging) makes a joule from the battery worth a joule of fuel in CO2, i.e. the
optimal constant co-state while the SOC bound is inactive. ``s`` is clipped to
[``s_min``, ``s_max``] (default [0, 20]) against wind-up. Traction choices keep the next SOC
at or above ``soc_min + soc_margin`` (default 0.002, about 95 s of the 700 W accessories):
on standstill and braking steps there is no choice, and a trip that ends on the reference at
``soc_min`` would otherwise drain below it while stopped.

The finite-horizon variant (:mod:`simcore.strategies.preview`) runs the same kernel with the
error taken at the end of a predicted horizon.

References
----------
Thesis eq. 4.6-4.7, section 4.3 and 4.3.2 (kp = 2); C. Musardo, G. Rizzoni, B. Staccia,
"A-ECMS: an adaptive algorithm for hybrid electric vehicle energy management", IEEE CDC 2005.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
from pydantic import Field

from simcore.problem import StrategyResult, TripProblem, replay
from simcore.strategies._kernels import (
    adaptive_ecms,
    chemical_power_table_w,
    co2_parity_equivalence_factor,
    start_fuel_g,
)
from simcore.strategies._options import AdaptiveOptions
from simcore.strategies._reference import soc_reference_by_sample
from simcore.strategies.base import OptionsHolder, register

#: The default gain of the proportional law [-]: measured on the six trips of
#: docs/VEHICLE.md ("A-ECMS SOC references"), kp 20-120 with the dp reference. 30-120 meet
#: issue #23's target (within 0.02 of the floor, below ev_cs) on all six, 20 does not
#: (Portland); their summed CO2 differs by 0.5 %, and 40 sits near the low (calmer) end.
KP_PROPORTIONAL = 40.0


class AecmsOptions(AdaptiveOptions):
    """Options of :class:`Aecms`: the shared SOC-feedback options, road-aware defaults.

    Issue #23 item 3: the DP plan's SOC path as the reference and the proportional law at
    kp = 40; the thesis's A-ECMS is ``soc_reference="linear", feedback="eq47", kp=2``.
    """

    kp: float = Field(
        KP_PROPORTIONAL,
        ge=0.0,
        le=1000.0,
        description="SOC feedback gain [-] (eq47: thesis 2; proportional: default 40, measured "
        "in docs/VEHICLE.md)",
    )
    feedback: Literal["eq47", "proportional"] = Field(
        "proportional",
        description="the factor's update: eq47 (thesis eq. 4.7, s = mean of the last two + "
        "kp x SOC error, which integrates the error) or proportional (s = s0 + kp x SOC error; "
        "Onori, Serrao & Rizzoni 2016, ch. 5); docs/VEHICLE.md, 'A-ECMS SOC references'",
    )


@register
class Aecms(OptionsHolder):
    """A-ECMS: the equivalence factor follows the linear SOC reference by feedback (thesis 4.3).

    Options (:class:`AecmsOptions`): ``kp`` feedback gain of eq. 4.7 on the SOC error (thesis
    2), ``equivalence_factor`` :math:`s_0` (default the CO2-parity factor),
    ``update_period_s`` (thesis: every second), ``s_min``/``s_max`` clip of :math:`s`,
    ``soc_margin`` (module notes), ``control_step_w`` [W].
    """

    name = "aecms"
    Options = AecmsOptions
    opts: AecmsOptions

    def solve(self, problem: TripProblem, *, started: float | None = None) -> StrategyResult:
        """Run A-ECMS on ``problem`` (:meth:`simcore.strategies.base.Strategy.solve`)."""
        t0 = time.perf_counter() if started is None else started
        o = self.opts
        tab = problem.table(o.control_step_w)
        chem = chemical_power_table_w(problem, tab)
        start_g = start_fuel_g(problem, o.engine_start_fuel_g)
        s0 = (
            co2_parity_equivalence_factor(problem)
            if o.equivalence_factor is None
            else o.equivalence_factor
        )
        ref = np.ascontiguousarray(
            soc_reference_by_sample(problem, o.soc_reference, start_g)[:-1], dtype=float
        )
        h_end = np.arange(tab.count.shape[0], dtype=np.int64)
        dt = problem.steps.dt_s
        rear, s_used = adaptive_ecms(
            problem.powertrain,
            tab.fuel_rate_g_s,
            chem,
            tab.battery_power_w,
            tab.rear_power_w,
            tab.count,
            tab.kind,
            problem.engine_motored,
            dt,
            problem.soc_init,
            problem.soc_min + o.soc_margin,
            problem.soc_max,
            s0,
            o.kp,
            problem.vehicle.fuel_lhv_j_per_g,
            o.update_period_s,
            o.s_min,
            o.s_max,
            ref,
            h_end,
            tab.fuel_rate_g_s,
            chem,
            tab.battery_power_w,
            tab.count,
            tab.kind,
            problem.engine_motored,
            dt,
            start_g,
            o.min_engine_on_s,
            o.feedback == "proportional",
        )
        opts = self.options()
        opts["equivalence_factor"] = s0
        opts["engine_start_fuel_g"] = start_g
        return replay(
            problem,
            rear,
            strategy=self.name,
            table=tab,
            started=t0,
            options=opts,
            start_fuel_g=start_g,
            extras={"equivalence_factor": s_used, "equivalence_factor_final": float(s_used[-1])},
        )
