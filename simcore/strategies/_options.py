"""Option fields several strategies declare (one definition, so their bounds agree).

Each strategy's options model (:class:`simcore.strategies.base.StrategyOptions`) is in its
own module; the fields here are the ones shared by name, with the same bounds and meaning
everywhere (a test checks that every shared name agrees across the registry).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from simcore.strategies.base import StrategyOptions

CONTROL_STEP_MIN_W = 100.0
CONTROL_STEP_MAX_W = 20_000.0


def control_step_field(default: float | None = None) -> Any:
    return Field(
        default,
        ge=CONTROL_STEP_MIN_W,
        le=CONTROL_STEP_MAX_W,
        description="control resolution of the rear-axle power candidates [W] "
        "(auto: the trip problem's, 1000 W)",
    )


def soc_margin_field() -> Any:
    return Field(
        0.002,
        ge=0.0,
        lt=0.5,
        description="SOC reserve above soc_min that traction choices keep [-] "
        "(for the accessory drain at standstill)",
    )


def equivalence_factor_field() -> Any:
    return Field(
        None,
        ge=0.0,
        le=100.0,
        description="equivalence factor s (initial s0 for A-ECMS) [-] (auto: the CO2-parity factor)",
    )


def start_fuel_field() -> Any:
    return Field(
        None,
        ge=0.0,
        le=100.0,
        description="fuel burned by one engine start [g], counted in the fuel and CO2 totals "
        "and weighed by the optimising strategies (auto: the vehicle's, engine.start_fuel_idle_s "
        "seconds of idle fuel; 0: starts are free)",
    )


def min_on_field() -> Any:
    return Field(
        0.0,
        ge=0.0,
        le=600.0,
        description="minimum engine on-time after a start [s]: the engine stays on at the "
        "steps that have a choice until this long after it started (a braking step, which "
        "cuts the fuel, ends it) [s]",
    )


class AdaptiveOptions(StrategyOptions):
    """The SOC-feedback options of A-ECMS and its finite-horizon variant (thesis eq. 4.7)."""

    kp: float = Field(
        2.0, ge=0.0, le=1000.0, description="SOC feedback gain of eq. 4.7 [-] (thesis 2)"
    )
    equivalence_factor: float | None = equivalence_factor_field()
    update_period_s: float = Field(
        1.0, gt=0.0, le=3600.0, description="how often s is recomputed while moving [s] (thesis 1)"
    )
    s_min: float = Field(0.0, ge=0.0, le=100.0, description="lower clip of s [-]")
    s_max: float = Field(20.0, gt=0.0, le=100.0, description="upper clip of s [-]")
    soc_margin: float = soc_margin_field()
    control_step_w: float | None = control_step_field()
    engine_start_fuel_g: float | None = start_fuel_field()
    min_engine_on_s: float = min_on_field()
    soc_reference: Literal["linear", "energy", "dp"] = Field(
        "dp",
        description="the SOC reference the feedback follows: linear (thesis eq. 4.6, linear "
        "in distance), energy (by the predicted battery energy along the route), dp (the DP "
        "plan's SOC path on the predicted drive); measurements and the choice of default: "
        "docs/VEHICLE.md, 'A-ECMS SOC references'",
    )

    feedback: Literal["eq47", "proportional"] = Field(
        "eq47",
        description="the factor's update: eq47 (thesis eq. 4.7, s = mean of the last two + "
        "kp x SOC error, which integrates the error) or proportional (s = s0 + kp x SOC error; "
        "Onori, Serrao & Rizzoni 2016, ch. 5); docs/VEHICLE.md, 'A-ECMS SOC references'",
    )

    @model_validator(mode="after")
    def _clip_order(self) -> AdaptiveOptions:
        if not self.s_min < self.s_max:
            raise ValueError(f"need s_min < s_max, got s_min={self.s_min}, s_max={self.s_max}")
        return self
