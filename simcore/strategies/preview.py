r"""Finite-horizon A-ECMS: the SOC error is predicted T seconds ahead (thesis 4.3.1, fig. 4.10).

Notes
-----
At each update sample :math:`k` (moving, every ``update_period_s``), the vehicle model is run
over the next :math:`T` seconds of the *preview* velocity with the current factor
:math:`s_k` (the same ECMS choice, SOC window and SOC update as the real run), from the
measured :math:`SOC(k)`; the predicted :math:`\widehat{SOC}(k+T)` is compared with the
reference at the predicted distance (eq. 4.6 with :math:`Dist_{k+T}` = distance driven so far
plus the preview's distance over the horizon), and :math:`s` is updated with eq. 4.7:

.. math:: s_{k+1} = \tfrac12 (s_k + s_{k-1}) +
          k_p \left(SOC_{ref}(Dist_{k+T}) - \widehat{SOC}(k+T)\right)

With :math:`T = 0` the prediction is the measurement and this is :mod:`simcore.strategies.aecms`
step for step. Compute grows linearly with :math:`T` (one model step per horizon second per
update); memory does not (the prediction is a running scalar, not a vector of size T).

Preview profile: by default the driven cycle itself (a perfect prediction, as in the thesis).
``preview_cycle`` gives another profile on the same time base (e.g. a velocity prediction
from the road profile, :mod:`simcore.velocity`). Prediction error model
(``preview_noise_std_mps`` > 0): the preview speed is the profile's speed plus a stationary
Ornstein-Uhlenbeck (AR(1)) error of standard deviation :math:`\sigma` [m/s] and correlation
time :math:`\tau` = ``preview_noise_corr_s`` [s], seeded by ``seed``, clipped at 0:

.. math:: e_{k+1} = a\,e_k + \sqrt{1 - a^2}\,\sigma\,\xi_k, \quad a = e^{-\Delta t/\tau},
          \quad \xi_k \sim N(0, 1)

A correlated error (rather than white noise) keeps the predicted accelerations plausible.
The same erroneous preview is seen at every update (one realisation per run).

References
----------
Thesis section 4.3.1 (fig. 4.10), 4.3.3 (figs. 4.18-4.20), Table 5.1, and 5.2 (robustness to
prediction error as future work).
"""

from __future__ import annotations

import time

import numpy as np
from pydantic import Field

from simcore.cycles import DriveCycle
from simcore.problem import InvalidOptionError, StrategyResult, TripProblem, replay
from simcore.strategies._kernels import (
    adaptive_ecms,
    chemical_power_table_w,
    co2_parity_equivalence_factor,
    start_fuel_g,
)
from simcore.strategies._options import AdaptiveOptions
from simcore.strategies._reference import soc_reference_at
from simcore.strategies.base import OptionsHolder, register


def noisy_preview(cycle: DriveCycle, std_mps: float, corr_s: float, seed: int) -> DriveCycle:
    """Return the cycle's speed plus a seeded Ornstein-Uhlenbeck error (module notes), >= 0."""
    rng = np.random.default_rng(seed)
    v = np.asarray(cycle.speed_mps, dtype=float)
    dt = np.diff(np.asarray(cycle.time_s, dtype=float))
    a = np.exp(-dt / corr_s)
    xi = rng.standard_normal(v.size)
    e = np.empty(v.size)
    e[0] = std_mps * xi[0]
    for k in range(1, v.size):  # one pass over the samples, not over a grid
        e[k] = a[k - 1] * e[k - 1] + np.sqrt(1.0 - a[k - 1] ** 2) * std_mps * xi[k]
    return DriveCycle(f"{cycle.name} preview", cycle.time_s, np.maximum(v + e, 0.0), cycle.grade)


def horizon_end_steps(time_s: np.ndarray, horizon_s: float) -> np.ndarray:
    """For each step k, the exclusive end step of the horizon [k, k+T] (samples within T s)."""
    t = np.asarray(time_s, dtype=float)
    end = np.searchsorted(t, t[:-1] + horizon_s + 1e-9, side="right") - 1
    return np.minimum(end, t.size - 1).astype(np.int64)


class PreviewOptions(AdaptiveOptions):
    """Options of :class:`AecmsPreview`: the A-ECMS feedback options plus the preview."""

    horizon_s: float = Field(
        60.0, ge=0.0, le=3600.0, description="preview horizon T [s] (0: plain A-ECMS)"
    )
    preview_cycle: DriveCycle | None = Field(
        None,
        description="preview profile on the driven cycle's time "
        "base (Python only; default the driven cycle)",
    )
    preview_noise_std_mps: float = Field(
        0.0, ge=0.0, le=20.0, description="standard deviation of the preview speed error [m/s]"
    )
    preview_noise_corr_s: float = Field(
        30.0, gt=0.0, le=3600.0, description="correlation time of the preview speed error [s]"
    )
    seed: int = Field(0, ge=0, le=2**31 - 1, description="seed of the preview speed error")


@register
class AecmsPreview(OptionsHolder):
    """Finite-horizon A-ECMS: the SOC error predicted T seconds ahead (thesis 4.3.1).

    Options (:class:`PreviewOptions`): ``horizon_s`` prediction length T (0 = plain A-ECMS);
    ``kp``, ``equivalence_factor``, ``update_period_s``, ``s_min``, ``s_max``, ``soc_margin``,
    ``control_step_w`` as ``aecms``; ``preview_cycle`` (Python only) the preview profile on the
    driven cycle's time base (default the driven cycle); ``preview_noise_std_mps`` [m/s] and
    ``preview_noise_corr_s`` [s] the prediction error model; ``seed`` its seed.
    """

    name = "aecms_preview"
    Options = PreviewOptions
    opts: PreviewOptions

    def _preview_problem(self, problem: TripProblem) -> TripProblem:
        o = self.opts
        base = problem.cycle if o.preview_cycle is None else o.preview_cycle
        if base.time_s.shape != problem.cycle.time_s.shape or not np.allclose(
            base.time_s, problem.cycle.time_s
        ):
            raise InvalidOptionError(
                "preview_cycle must share the driven cycle's time base (same time_s)"
            )
        if o.preview_noise_std_mps > 0:
            base = noisy_preview(base, o.preview_noise_std_mps, o.preview_noise_corr_s, o.seed)
        elif o.preview_cycle is None:
            return problem
        return TripProblem.create(
            base,
            problem.vehicle,
            soc_init=problem.soc_init,
            soc_min=problem.soc_min,
            soc_max=problem.soc_max,
            grid_co2_g_per_kwh=problem.grid_co2_g_per_kwh,
            control_step_w=problem.control_step_w,
            co2_basis=problem.co2_basis,
            charger_efficiency=problem.charger_efficiency,
        )

    def solve(self, problem: TripProblem, *, started: float | None = None) -> StrategyResult:
        """Run preview A-ECMS on ``problem`` (:meth:`simcore.strategies.base.Strategy.solve`)."""
        t0 = time.perf_counter() if started is None else started
        o = self.opts
        tab = problem.table(o.control_step_w)
        chem = chemical_power_table_w(problem, tab)
        start_g = start_fuel_g(problem, o.engine_start_fuel_g)
        prev = self._preview_problem(problem)
        ptab = prev.table(o.control_step_w)
        pchem = chemical_power_table_w(prev, ptab)
        s0 = (
            co2_parity_equivalence_factor(problem)
            if o.equivalence_factor is None
            else o.equivalence_factor
        )
        h_end = horizon_end_steps(problem.cycle.time_s, o.horizon_s)
        d_now = np.asarray(problem.cycle.distance_m, dtype=float)[:-1]
        d_prev = np.asarray(prev.cycle.distance_m, dtype=float)
        k = np.arange(h_end.size)
        ref_end = np.ascontiguousarray(
            soc_reference_at(
                problem
                if o.soc_reference == "linear"
                or getattr(problem, "reference_soc", None) is not None
                else prev,
                o.soc_reference,
                start_g,
                d_now + d_prev[h_end] - d_prev[k],
            ),
            dtype=float,
        )
        rear, s_used = adaptive_ecms(
            problem.powertrain,
            tab.fuel_rate_g_s,
            chem,
            tab.battery_power_w,
            tab.rear_power_w,
            tab.count,
            tab.kind,
            problem.engine_motored,
            problem.steps.dt_s,
            problem.soc_init,
            problem.soc_min + o.soc_margin,
            problem.soc_max,
            s0,
            o.kp,
            problem.vehicle.fuel_lhv_j_per_g,
            o.update_period_s,
            o.s_min,
            o.s_max,
            ref_end,
            h_end,
            ptab.fuel_rate_g_s,
            pchem,
            ptab.battery_power_w,
            ptab.count,
            ptab.kind,
            prev.engine_motored,
            prev.steps.dt_s,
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
