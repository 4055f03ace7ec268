"""The options of a plan, declared once: the strategy options (generated from each strategy's
options model), :class:`PlanFields` shared by the request and the plan, and
:class:`PlanOptions`, the typed options the planner runs and the store keeps."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    Field,
    ValidationError,
    create_model,
    field_validator,
    model_validator,
)
from pydantic import Strict as StrictType

from app.errors import UserError
from app.schemas.common import RegionId, SBool, SFloat, SInt, StrategyName, Strict, VehicleId
from app.vocabulary import DEFAULT_STRATEGIES, Driver, RouteCost

if TYPE_CHECKING:
    from app.schemas.plan_request import PlanRequest
    from simcore.co2 import Co2Settings


def _strategy_option_fields() -> dict[str, Any]:
    """One optional request field per strategy option, with the bounds and help of the
    strategy's own options model (:func:`simcore.strategies.option_fields`)."""
    from simcore.strategies import option_fields

    out: dict[str, Any] = {}
    for name, f in option_fields().items():
        bounds = {
            b: getattr(m, b)
            for m in f.field.metadata
            for b in ("ge", "gt", "le", "lt", "max_length", "pattern")
            if hasattr(m, b)
        }
        text = f.help()
        if name == "soc_points":
            text += ". soc_points x steps must stay within the DP memory budget"
        elif name == "seed":
            text += "; plans: also the velocity model's signal rule"
        kw: dict[str, Any] = dict(bounds, description=text)
        if f.type is float:
            kw["allow_inf_nan"] = False
        annotation: Any = f.field.annotation
        if annotation in (
            float,
            int,
            bool,
            str,
        ):  # strict JSON types: "2" or true is not a number here
            annotation = Annotated[annotation, StrictType()]
        out[name] = (annotation | None, Field(None, **kw))
    return out


if TYPE_CHECKING:

    class _StrategyOptionFields(Strict):
        # generated fields: the two every plan reads by name, the rest by strategy_option()
        seed: int | None
        control_step_w: float | None

else:
    _StrategyOptionFields = create_model(
        "StrategyOptionFields", __base__=Strict, **_strategy_option_fields()
    )


class StrategyOptions(_StrategyOptionFields):
    """Tuning of the strategies (generated from each strategy's options model: every option
    is given flat and passed to the requested strategies that take it), plus the SOC window,
    vehicle and grid of the run."""

    soc_init: SFloat | None = Field(
        None,
        ge=0,
        le=1,
        allow_inf_nan=False,
        description="initial SOC [-], within the vehicle's SOC window (default its upper bound, 0.95 for challenge_x_phev)",
    )
    soc_min: SFloat | None = Field(
        None,
        ge=0,
        le=1,
        allow_inf_nan=False,
        description="lowest SOC [-], within the vehicle's SOC window and below soc_init (default its lower bound, 0.25 for challenge_x_phev)",
    )
    vehicle: str = VehicleId()
    grid_co2_g_per_kwh: SFloat | None = Field(
        None,
        ge=0,
        le=5000,
        allow_inf_nan=False,
        description="grid CO2 intensity at the wall [g/kWh] (default 567)",
    )

    def strategy_option(self, name: str) -> Any:
        """A strategy option's value (None: not given); the fields are generated, so mypy
        does not see them as attributes."""
        return getattr(self, name, None)

    co2_basis: Literal["battery", "wall"] = Field(
        "battery",
        description="what the grid CO2 prices: the battery energy spent (battery, the thesis's "
        "definition, section 3.3) or the wall energy through the charger (wall, with charger_efficiency)",
    )
    charger_efficiency: SFloat | None = Field(
        None,
        gt=0,
        le=1,
        allow_inf_nan=False,
        description="charger efficiency of the wall basis [-] "
        "(default the vehicle's: 0.86, FASTSim's default)",
    )

    @field_validator("strategies", check_fields=False)
    @classmethod
    def _once(cls, v: list) -> list:
        if len(set(v)) != len(v):
            raise ValueError("each strategy at most once")
        return v

    @model_validator(mode="after")
    def _soc(self) -> StrategyOptions:
        # the rules and the vehicle's defaults live in simcore.problem.soc_window (one place)
        from simcore.problem import soc_window
        from simcore.vehicle import list_vehicles, load_vehicle

        if (
            self.vehicle not in list_vehicles()
        ):  # catalogue ids only; unknown ones are reported where used
            return self
        soc_window(load_vehicle(self.vehicle), soc_init=self.soc_init, soc_min=self.soc_min)
        return self


class PlanOptionError(UserError):
    """A plan option out of range; the message names the option."""

    problem_type = "invalid-option"
    title = "Invalid option"


class PlanFields(StrategyOptions):
    """The options a plan request and a plan share, each declared once (the strategy options,
    SOC window, vehicle and CO2 settings come from :class:`StrategyOptions`)."""

    region: str = RegionId()
    route_cost: RouteCost = Field("distance", description="what the route minimises")
    strategies: list[StrategyName] = Field(  # type: ignore[valid-type]
        default_factory=lambda: [StrategyName(n) for n in DEFAULT_STRATEGIES],
        min_length=1,
        max_length=8,
        description="power-split strategies (`GET /v1/strategies`), each at most once",
        json_schema_extra={"uniqueItems": True},
    )
    round_trips: SInt | None = Field(
        None, ge=1, le=50, description="make the trip N round trips (velocity and grade reversed)"
    )
    use_grade: SBool = Field(True, description="use the region's DEM grade (false: flat)")
    allow_gaps: SBool = Field(
        False,
        description="where the route leaves the DEM, hold the nearest valid elevation "
        "(the plan reports elevation.length_without_dem_m) instead of answering 422",
    )
    driver: Driver = Field("typical", description="driver preset of the velocity model")
    compare_routes: SBool = Field(
        False, description="also compare the CO2 of the distance, time and co2 routes"
    )
    full_velocity: SBool = Field(
        False,
        description="return the whole 1 Hz velocity, predicted and eco (else down-sampled to 1500 points)",
    )

    @property
    def strategy_options(self) -> dict[str, Any]:
        """The strategy options given (not None), flat (``seed``/``control_step_w`` too)."""
        from simcore.strategies import option_fields

        return {k: v for k in option_fields() if (v := getattr(self, k, None)) is not None}

    def strategy_kwargs(self, name: str) -> dict[str, Any]:
        """The options strategy ``name`` takes, given ones only."""
        from simcore.strategies import select_options

        return select_options(name, self.strategy_options)

    @property
    def co2(self) -> Co2Settings:
        """The CO2 settings of the plan as one value (:class:`simcore.co2.Co2Settings`)."""
        from simcore.co2 import Co2Settings

        return Co2Settings(self.grid_co2_g_per_kwh, self.co2_basis, self.charger_efficiency)


def _option_message(exc: ValidationError) -> str:
    """One line per wrong option, naming it (what a CLI or library caller reads)."""
    from simcore.strategies import list_strategies, option_fields

    lines = []
    unknown = [str(e["loc"][0]) for e in exc.errors() if e["type"] == "extra_forbidden"]
    if unknown:
        lines.append(
            f"unknown plan option(s) {', '.join(sorted(unknown))}; strategy options are: "
            f"{', '.join(option_fields())}"
        )
    for e in exc.errors():
        loc = e["loc"]
        if e["type"] == "extra_forbidden":
            continue
        if loc and loc[0] == "strategies" and e["type"] == "enum":
            lines.append(
                f"strategies: unknown strategy {e['input']!r}; choose from "
                f"{', '.join(list_strategies())}"
            )
            continue
        where = ".".join(str(p) for p in loc)
        msg = str(e["msg"]).removeprefix("Value error, ")
        lines.append(f"{where}: {msg}; got {e['input']!r}" if where else msg)
    return "; ".join(lines)


#: The plan-level options in the order plans have always listed them (then the strategies').
_PLAN_LEVEL = (
    "region",
    "route_cost",
    "via",
    "strategies",
    "seed",
    "control_step_w",
    "soc_init",
    "soc_min",
    "vehicle",
    "grid_co2_g_per_kwh",
    "co2_basis",
    "charger_efficiency",
    "round_trips",
    "use_grade",
    "driver",
    "compare_routes",
    "full_velocity",
    "allow_gaps",
    "eco_time_slack",
)


class PlanOptions(PlanFields):
    """The options of a plan: the one typed model the planner runs, a plan carries
    (``Plan.options``; its JSON is :meth:`as_dict`, what the store keeps and the API serves
    under ``options``) and the re-plan reads back (``PlanOptions.model_validate(plan["options"])``).

    The request (:class:`PlanRequest`) shares every field but two, which it gives in its own
    JSON shape: ``via`` (here ``(lat_deg, lon_deg)`` pairs) and ``eco_time_slack`` (there
    ``eco_velocity.time_slack``; None: no eco velocity). Strategy options are fields too
    (generated, flat); built from keywords, a wrong option raises :class:`PlanOptionError`
    (``strategy_options={...}`` is also taken, merged into the flat ones).
    """

    via: list[tuple[SFloat, SFloat]] = Field(
        default_factory=list, max_length=10, description="waypoints (lat_deg, lon_deg), in order"
    )
    # a library or CLI caller may name a vehicle TOML file (and pass the loaded vehicle to
    # the planner); a request only ever names a catalogue id (StrategyOptions.vehicle)
    vehicle: str = Field("challenge_x_phev", min_length=1, description="vehicle id or TOML path")
    eco_time_slack: SFloat | None = Field(
        None,
        ge=0,
        le=1,
        allow_inf_nan=False,
        description="plan the eco velocity within this time slack (None: no eco velocity)",
    )

    def __init__(self, **data: Any) -> None:
        given = data.pop("strategy_options", None) or {}
        try:
            super().__init__(**{**given, **data})
        except ValidationError as exc:
            raise PlanOptionError(_option_message(exc)) from None

    @classmethod
    def from_request(cls, body: PlanRequest) -> PlanOptions:
        d = body.model_dump(mode="json", exclude={"origin", "destination", "via", "eco_velocity"})
        return cls(
            **d,
            via=[p.pair() for p in body.via],
            eco_time_slack=None if body.eco_velocity is None else body.eco_velocity.time_slack,
        )

    def as_dict(self) -> dict[str, Any]:
        """Flat JSON-ready options: plan fields and the given strategy options side by side
        (the shape plans have always stored; :meth:`model_validate` reads it back)."""
        from simcore.strategies import option_fields

        d = self.model_dump(mode="json")
        out = {k: d.pop(k) for k in _PLAN_LEVEL if k in d}  # always present, null when not given
        out.update((k, v) for k, v in d.items() if v is not None or k not in option_fields())
        return out

    def check(self, vehicle: Any = None) -> None:
        """The checks that need the vehicle or a strategy's own model (bounds of single
        fields are the fields'): each strategy's options model, the SOC window, the basis."""
        from app.services.user_vehicles import lookup_vehicle
        from simcore.problem import InvalidOptionError, soc_window
        from simcore.strategies import get_strategy, list_strategies

        try:
            # every strategy that takes a given option checks it, requested or not
            given = set(self.strategy_options)
            for s in list_strategies():
                kwargs = self.strategy_kwargs(s)
                if s in self.strategies or set(kwargs) & given:
                    get_strategy(s, **kwargs)
            soc_window(
                vehicle if vehicle is not None else lookup_vehicle(self.vehicle),
                soc_init=self.soc_init,
                soc_min=self.soc_min,
            )
        except InvalidOptionError as exc:
            raise PlanOptionError(str(exc)) from None
