"""Simulations of a cycle or a profile: the request, the profile's bounds, the answer."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)

from app.schemas.common import SBool, SFloat, SInt, StrategyName, Strict
from app.schemas.options import StrategyOptions
from app.schemas.plan import StrategySummary
from app.services.catalogue import CYCLE_PATTERN

if TYPE_CHECKING:
    from collections.abc import Callable

    from pydantic import ValidationInfo

#: Bounds of every sample of a speed profile (JSON or CSV), what each says: a road vehicle's
#: speed [m/s] (100 m/s = 360 km/h, beyond any car on a road), a trip's times [s] (a week), a
#: road grade [rise/run] (simcore's DriveCycle limit, 35 %). Huge but finite values overflowed
#: the power terms to NaN and answered 500 (issue #27).
PROFILE_BOUNDS: dict[str, tuple[float, float, str]] = {
    "time_s": (0.0, 7 * 86400.0, "s (a week)"),
    "speed_mps": (0.0, 100.0, "m/s"),
    "grade": (-0.35, 0.35, "rise/run"),
}


def _bounded_items(name: str) -> Callable[[dict[str, Any]], None]:
    """JSON-schema hook: the bounds on each item of the array (also inside ``anyOf`` when the
    field is optional)."""
    lo, hi, _ = PROFILE_BOUNDS[name]

    def extra(schema: dict[str, Any]) -> None:
        arrays = [s for s in schema.get("anyOf", [schema]) if s.get("type") == "array"]
        for target in arrays:
            target["items"] = {"type": "number", "minimum": lo, "maximum": hi}

    return extra


def profile_bounds_error(name: str, values: Any) -> str | None:
    """The first sample of ``values`` outside ``PROFILE_BOUNDS[name]`` (or not finite), worded
    for the user, or None."""
    import numpy as np

    lo, hi, unit = PROFILE_BOUNDS[name]
    arr = np.asarray(values, dtype=float)
    bad = ~np.isfinite(arr) | (arr < lo) | (arr > hi)
    if not bad.any():
        return None
    k = int(np.flatnonzero(bad)[0])
    if not np.isfinite(arr[k]):
        return f"{name}[{k}] is {arr[k]} (must be a finite number)"
    return f"{name}[{k}] = {arr[k]:g} is outside {lo:g}..{hi:g} {unit}"


class Profile(Strict):
    """A speed profile as JSON arrays (uniform time step)."""

    time_s: list[SFloat] = Field(
        min_length=2,
        max_length=1_000_000,
        description="sample times [s], strictly increasing, uniform step, each 0..604800 (a week)",
        examples=[[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10]],
        json_schema_extra=_bounded_items("time_s"),
    )
    speed_mps: list[SFloat] = Field(
        min_length=2,
        max_length=1_000_000,
        description="speed [m/s], each 0..100",
        examples=[[0, 2, 4, 6, 8, 10, 10, 8, 5, 2, 0]],
        json_schema_extra=_bounded_items("speed_mps"),
    )
    grade: list[SFloat] | None = Field(
        None,
        max_length=1_000_000,
        description="road grade [rise/run], each -0.35..0.35 (default 0)",
        json_schema_extra=_bounded_items("grade"),
    )

    @field_validator("time_s", "speed_mps", "grade")
    @classmethod
    def _bounded(cls, v: list[float] | None, info: ValidationInfo) -> list[float] | None:
        if v is None:
            return v
        msg = profile_bounds_error(str(info.field_name), v)
        if msg is not None:
            raise ValueError(msg)
        return v

    @model_validator(mode="after")
    def _lengths(self) -> Profile:
        n = len(self.time_s)
        if len(self.speed_mps) != n or (self.grade is not None and len(self.grade) != n):
            raise ValueError(
                f"time_s, speed_mps and grade must have the same length (time_s has {n})"
            )
        return self


class SimulationRequest(StrategyOptions):
    """A bundled cycle by name, or a speed/grade profile (JSON arrays or CSV text), and strategies."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {"cycle": "udds", "strategies": ["ev_cs", "aecms"]},
            ],
            # exactly one of cycle, profile, profile_csv (the validator below), in the schema
            "oneOf": [
                {
                    "required": [given],
                    "properties": {
                        n: {"not": {"type": "null"}} if n == given else {"type": "null"}
                        for n in ("cycle", "profile", "profile_csv")
                    },
                }
                for given in ("cycle", "profile", "profile_csv")
            ],
        },
    )

    cycle: str | None = Field(
        None,
        max_length=70,
        pattern=CYCLE_PATTERN,
        description="bundled cycle, or `trace:<name>` for a recorded trace (`GET /v1/cycles`)",
    )
    profile: Profile | None = Field(None, description="a profile as JSON arrays")
    profile_csv: str | None = Field(
        None,
        max_length=5_000_000,
        description="a profile as CSV text: header time_s,speed_mps[,grade]; the bounds of "
        "`profile` apply (time 0..604800 s, speed 0..100 m/s, grade -0.35..0.35)",
    )
    strategies: list[StrategyName] = Field(  # type: ignore[valid-type]
        default_factory=lambda: [StrategyName("ev_cs")],
        min_length=1,
        max_length=8,
        description="power-split strategies (`GET /v1/strategies`), each at most once",
        json_schema_extra={"uniqueItems": True},
    )
    repeat: SInt = Field(1, ge=1, le=100, description="repeat the cycle N times")
    round_trip: SBool = Field(False, description="append the cycle reversed (grade sign flipped)")
    allow_shortfall: SBool = Field(
        False, description="return results even if the vehicle cannot follow the profile (else 422)"
    )
    include_trace: SBool = Field(False, description="include the per-sample SOC trace")

    @model_validator(mode="after")
    def _one_source(self) -> SimulationRequest:
        given = [n for n in ("cycle", "profile", "profile_csv") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of cycle, profile or profile_csv"
                + (f" (got {', '.join(given)})" if given else "")
            )
        return self


class SimulationOut(BaseModel):
    model_config = ConfigDict(extra="allow")
    cycle: dict[str, Any]
    vehicle: str
    results: dict[str, StrategySummary]
    timings_s: dict[str, float]
