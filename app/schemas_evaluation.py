"""The models of ``POST /v1/evaluations`` and ``GET /v1/evaluations/{id}`` (issue #24 item 3):
a plan's strategies on N realized drives of its trip, as a background job."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import ConfigDict, Field, model_validator

from app.schemas import JobOut, PlanRequest, SBool, SFloat, SInt
from app.services.presets import KINNEAR_RD, NORTH_BROADWAY

#: The most realized drives one API evaluation may ask for (the CLI allows more).
MAX_API_REALIZATIONS = 200

EXAMPLE: dict[str, Any] = {
    "origin": {"lat_deg": KINNEAR_RD[0], "lon_deg": KINNEAR_RD[1]},
    "destination": {"lat_deg": NORTH_BROADWAY[0], "lon_deg": NORTH_BROADWAY[1]},
    "region": "columbus",
    "soc_init": 0.3,
    "realizations": 10,
    "seed": 1,
}


NOT_TAKEN = ("strategies", "eco_velocity")  # PlanRequest's fields an evaluation refuses


def _schema_extra(schema: dict[str, Any]) -> None:
    """The example, and the schema without the fields the validator refuses."""
    for name in NOT_TAKEN:
        schema.get("properties", {}).pop(name, None)
    schema["examples"] = [EXAMPLE]


class EvaluationRequest(PlanRequest):
    """A trip (the fields of ``POST /v1/plans``) and how many realized drives of it to draw.

    The evaluation runs its own strategies (``ev_cs``, A-ECMS on eq. 4.6, on the predicted
    drive's energy reference and on the DP plan's SOC path, the preview A-ECMS, the DP plan's
    factor as a constant-factor ECMS, re-planning every 4 km) and the DP in hindsight, so
    ``strategies`` and ``eco_velocity`` are not taken."""

    model_config = ConfigDict(extra="forbid", json_schema_extra=_schema_extra)

    realizations: SInt = Field(
        20,
        ge=1,
        le=MAX_API_REALIZATIONS,
        description=f"realized drives of the trip, 1 … {MAX_API_REALIZATIONS}",
    )
    seed: SInt = Field(
        0, ge=0, le=2**31 - 1, description="seed of the realized drives (same seed, same numbers)"
    )
    variability_scale: SFloat = Field(
        1.0,
        ge=0,
        le=3,
        allow_inf_nan=False,
        description="scale of every fitted spread of the driver and the signals "
        "(0: each realized drive is the predicted one)",
    )
    hindsight: SBool = Field(
        True,
        description="also the DP in hindsight on each realized drive (the lower bound, regret)",
    )

    @model_validator(mode="after")
    def _own_strategies(self) -> EvaluationRequest:
        if "strategies" in self.model_fields_set:
            raise ValueError(
                "an evaluation runs its own seven strategies and the hindsight DP; omit `strategies`"
            )
        if self.eco_velocity is not None:
            raise ValueError("an evaluation does not plan an eco velocity; omit `eco_velocity`")
        return self

    def plan_request(self) -> PlanRequest:
        """The trip as a plan request (the CLI's: strategies ``ev_cs``, the options as given)."""
        data = self.model_dump(
            exclude={"realizations", "seed", "variability_scale", "hindsight"},
            exclude_unset=True,
        )
        return PlanRequest.model_validate(data | {"strategies": ["ev_cs"]})


class EvaluationJobOut(JobOut):
    """An evaluation job: its status and progress, and when it succeeded its result."""

    kind: Literal["evaluation"] = "evaluation"
    realizations: int = Field(description="realized drives asked for")
    links: dict[str, str] = Field(  # type: ignore[assignment]
        description="`self` (this job) and `report` (the HTML page with the distribution plot)"
    )
    seed: int
    result: dict[str, Any] | None = Field(
        None,
        description='when succeeded: `{"realizations": N, "seed": S, "strategies": {NAME: '
        '{"co2_g_per_mi": [N], "soc_end": [N], "regret_g_per_mi": [N], "stats": {...}, '
        '"plan": {...}}}, "hindsight_dp": {"co2_g_per_mi": [N], ...}, "speed_rmse_mps": [N], '
        "...}`, exactly what `phev-planner evaluate --json` prints for the same trip and seed",
    )
