"""Request and response models of the HTTP API (units in field names, examples that run).

Points are ``{lat_deg, lon_deg}`` objects (WGS84 degrees). Non-SI units (``kwh``, ``gal``,
``g_per_mi``) appear only here, at the edge, and their suffix says which.

The schema says what is valid: names of catalogue entries are ids with a pattern
(:data:`app.services.catalogue.ID_PATTERN`) -- never paths --, strategies an enum generated
from the strategy registry, numbers and booleans strict JSON types (``"39.9"``, ``true`` or
``0`` are not numbers or booleans here), every string and list bounded.
"""

from __future__ import annotations

from enum import StrEnum
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    create_model,
    field_validator,
    model_validator,
)
from pydantic import Strict as StrictType

from app.errors import UserError
from app.services.catalogue import CYCLE_PATTERN, ID_PATTERN
from app.services.presets import KINNEAR_RD, NORTH_BROADWAY
from app.vocabulary import DEFAULT_STRATEGIES, DRIVERS, ROUTE_COSTS, Driver, RouteCost

if TYPE_CHECKING:
    from simcore.co2 import Co2Settings

__all__ = ["DRIVERS", "ROUTE_COSTS"]  # re-exported (app.routes.pages)

# JSON numbers and booleans only (FastAPI validates bodies in Python mode, where pydantic
# would otherwise take "39.9" as a float and 0 as a boolean).
SFloat = Annotated[float, StrictType()]
SInt = Annotated[int, StrictType()]
SBool = Annotated[bool, StrictType()]


def _strategy_enum() -> type[StrEnum]:
    from simcore.strategies import list_strategies

    return StrEnum("StrategyName", {n: n for n in list_strategies()})  # type: ignore[return-value]


#: The registered strategies, as the schema's enum (``GET /v1/strategies`` describes them).
StrategyName = _strategy_enum()


def VehicleId(default: str = "challenge_x_phev"):  # noqa: N802 -- reads as a type in the models
    return Field(
        default,
        pattern=ID_PATTERN,
        max_length=64,
        description="vehicle id (`GET /v1/vehicles`): lowercase letters, digits, `_`, `-`; never a path",
    )


def RegionId(default: str | None = "columbus", what: str = "region"):  # noqa: N802
    description = f"{what} (`GET /v1/regions`): lowercase letters, digits, `_`, `-`"
    if default is None:
        return Field(pattern=ID_PATTERN, max_length=64, description=description)
    return Field(default, pattern=ID_PATTERN, max_length=64, description=description)


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class LatLon(Strict):
    """A point [deg], WGS84."""

    lat_deg: SFloat = Field(
        ge=-90, le=90, allow_inf_nan=False, description="latitude [deg]", examples=[KINNEAR_RD[0]]
    )
    lon_deg: SFloat = Field(
        ge=-180,
        le=180,
        allow_inf_nan=False,
        description="longitude [deg]",
        examples=[KINNEAR_RD[1]],
    )

    def pair(self) -> tuple[float, float]:
        return (self.lat_deg, self.lon_deg)


def _strategy_option_fields() -> dict[str, Any]:
    """One optional request field per strategy option, with the bounds and help of the
    strategy's own options model (:func:`simcore.strategies.option_fields`)."""
    from simcore.strategies import option_fields

    out: dict[str, Any] = {}
    for name, f in option_fields().items():
        bounds = {
            b: getattr(m, b)
            for m in f.field.metadata
            for b in ("ge", "gt", "le", "lt", "max_length")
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
    def _soc(self):
        # the rules and the vehicle's defaults live in simcore.problem.soc_window (one place)
        from simcore.problem import soc_window
        from simcore.vehicle import list_vehicles, load_vehicle

        if (
            self.vehicle not in list_vehicles()
        ):  # catalogue ids only; unknown ones are reported where used
            return self
        soc_window(load_vehicle(self.vehicle), soc_init=self.soc_init, soc_min=self.soc_min)
        return self


class EcoVelocityRequest(Strict):
    """Plan an eco-driving velocity too (DP over distance, simcore.eco_velocity)."""

    time_slack: SFloat = Field(
        0.0,
        ge=0,
        le=1,
        allow_inf_nan=False,
        description="arrive no later than the predicted drive x (1 + time_slack) [-]",
    )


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


class PlanRequest(PlanFields):
    """A trip: origin, destination and the plan options."""

    # the options are PlanOptions' fields, flat (PlanFields); options() is the typed options

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "origin": {"lat_deg": KINNEAR_RD[0], "lon_deg": KINNEAR_RD[1]},
                    "destination": {"lat_deg": NORTH_BROADWAY[0], "lon_deg": NORTH_BROADWAY[1]},
                    "region": "columbus",
                    "strategies": ["ev_cs", "aecms"],
                }
            ]
        },
    )

    origin: LatLon
    destination: LatLon
    via: list[LatLon] = Field(
        default_factory=list, max_length=10, description="waypoints, in order"
    )
    eco_velocity: EcoVelocityRequest | None = Field(
        None,
        description="also plan the CO2-optimal velocity within a time budget and run every strategy on it "
        '(e.g. {"time_slack": 0.05}); the plan gains an "eco" section',
    )

    def options(self) -> PlanOptions:
        """The plan's typed options."""
        return PlanOptions.from_request(self)

    def options_dict(self) -> dict[str, Any]:
        """The plan options as plain JSON data (:meth:`PlanOptions.as_dict`)."""
        return self.options().as_dict()


class ProgressRequest(Strict):
    """Where the vehicle is, its SOC and the time since it set off: re-plan the rest."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            # the position: lat_deg and lon_deg, or distance_m (exactly one of them), as the
            # validator below requires -- stated so a generated client cannot send both
            "oneOf": [
                {
                    "required": ["lat_deg", "lon_deg"],
                    "properties": {
                        "lat_deg": {"not": {"type": "null"}},
                        "lon_deg": {"not": {"type": "null"}},
                        "distance_m": {"type": "null"},
                    },
                },
                {
                    "required": ["distance_m"],
                    "properties": {
                        "distance_m": {"not": {"type": "null"}},
                        "lat_deg": {"type": "null"},
                        "lon_deg": {"type": "null"},
                    },
                },
            ],
            "examples": [
                {"lat_deg": 40.0114, "lon_deg": -83.0364, "soc": 0.8, "time_s": 240},
                {"distance_m": 12000, "soc": 0.6, "time_s": 1500},
            ],
        },
    )

    lat_deg: SFloat | None = Field(
        None, ge=-90, le=90, allow_inf_nan=False, description="latitude [deg]"
    )
    lon_deg: SFloat | None = Field(
        None, ge=-180, le=180, allow_inf_nan=False, description="longitude [deg]"
    )
    distance_m: SFloat | None = Field(
        None,
        ge=0,
        le=2_000_000,
        allow_inf_nan=False,
        description="distance driven along the trip [m] (instead of lat/lon)",
    )
    soc: SFloat = Field(
        ge=0, le=1, allow_inf_nan=False, description="battery state of charge now [-]"
    )
    time_s: SFloat = Field(
        ge=0, le=7 * 86400, allow_inf_nan=False, description="time since the trip started [s]"
    )
    speed_mps: SFloat | None = Field(
        None,
        ge=0,
        le=70,
        allow_inf_nan=False,
        description="speed now [m/s] (default: the plan's eco speed there)",
    )
    horizon_m: SFloat = Field(
        5000.0,
        ge=200,
        le=100_000,
        allow_inf_nan=False,
        description="re-plan the eco velocity this far ahead [m]",
    )

    @model_validator(mode="after")
    def _one_position(self):
        has_ll = self.lat_deg is not None or self.lon_deg is not None
        if has_ll and (self.lat_deg is None or self.lon_deg is None):
            raise ValueError("give both lat_deg and lon_deg (or distance_m instead)")
        if has_ll == (self.distance_m is not None):
            raise ValueError(
                "give the position as lat_deg/lon_deg or as distance_m (exactly one of them)"
            )
        return self


#: Bounds of every sample of a speed profile (JSON or CSV), what each says: a road vehicle's
#: speed [m/s] (100 m/s = 360 km/h, beyond any car on a road), a trip's times [s] (a week), a
#: road grade [rise/run] (simcore's DriveCycle limit, 35 %). Huge but finite values overflowed
#: the power terms to NaN and answered 500 (issue #27).
PROFILE_BOUNDS: dict[str, tuple[float, float, str]] = {
    "time_s": (0.0, 7 * 86400.0, "s (a week)"),
    "speed_mps": (0.0, 100.0, "m/s"),
    "grade": (-0.35, 0.35, "rise/run"),
}


def _bounded_items(name: str):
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
    def _bounded(cls, v: list[float] | None, info):
        if v is None:
            return v
        msg = profile_bounds_error(str(info.field_name), v)
        if msg is not None:
            raise ValueError(msg)
        return v

    @model_validator(mode="after")
    def _lengths(self):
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
    def _one_source(self):
        given = [n for n in ("cycle", "profile", "profile_csv") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of cycle, profile or profile_csv"
                + (f" (got {', '.join(given)})" if given else "")
            )
        return self


class ProblemModel(BaseModel):
    """RFC 9457 problem details."""

    model_config = ConfigDict(extra="allow")
    type: str = Field(examples=["urn:phev-planner:problem:outside-region"])
    title: str
    status: int
    detail: str
    instance: str | None = None
    errors: list[dict[str, Any]] | None = Field(
        None, description="validation errors: field, in, message, type"
    )


class Links(BaseModel):
    """Related resources (paths on this server)."""

    model_config = ConfigDict(extra="allow")
    self: str
    plan: str | None = Field(None, description="the plan (a job: once it succeeded)")
    report: str | None = Field(None, description="the HTML report")
    route: str | None = Field(None, description="the route as GeoJSON")
    route_geojson: str | None = Field(
        None, description="the same as `route` (kept for older clients)"
    )
    trace: str | None = Field(None, description="per-step CSV of the first strategy")
    traces: dict[str, str] | None = Field(None, description="per-step CSV of each strategy")
    eco_trace: str | None = Field(None, description="the eco velocity at 1 Hz (CSV)")
    job: str | None = Field(None, description="the job that computes (computed) the plan")


def _audit_terms_model(unit: str) -> type[BaseModel]:
    from pydantic import create_model

    from simcore.audit import TERM_DESCRIPTIONS, TERMS

    fields: dict[str, Any] = {
        t: (float, Field(description=f"{TERM_DESCRIPTIONS[t]} [{unit}]")) for t in TERMS
    }
    name = "EnergyAuditKwh" if unit == "kWh" else "EnergyAuditWhPerMi"
    return create_model(name, **fields)


EnergyAuditKwh = _audit_terms_model("kWh")
EnergyAuditWhPerMi = _audit_terms_model("Wh/mi")


class EnergyAuditOut(BaseModel):
    """Where the energy went (simcore.audit): every term in kWh and per mile, and the closure
    `fuel + battery = sinks - shortfall + residual` with its relative residual."""

    kwh: EnergyAuditKwh  # type: ignore[valid-type]
    wh_per_mi: EnergyAuditWhPerMi  # type: ignore[valid-type]
    distance_m: float
    residual_relative: float = Field(
        description="residual over the energy supplied (|fuel| + |battery|) [-]"
    )
    closure: str = Field(description="the equation the terms satisfy")


class StrategySummary(BaseModel):
    model_config = ConfigDict(extra="allow")
    strategy: str
    distance_m: float | None = None
    duration_s: float | None = None
    fuel_g: float | None = None
    fuel_gal: float | None = None
    grid_energy_kwh: float | None = None
    co2_g: float | None = None
    co2_g_per_mi: float | None = None
    co2_g_per_km: float | None = None
    soc_initial: float | None = None
    soc_final: float | None = None
    soc_ref_mse: float | None = None
    shortfall_steps: int | None = None
    energy_audit: EnergyAuditOut | None = Field(
        None, description="where the energy went: wheel, braking, losses, closure (kWh, Wh/mi)"
    )


class PlanOut(BaseModel):
    """A stored plan: route, elevation, velocity and each strategy's results."""

    model_config = ConfigDict(extra="allow")
    id: str
    created_at: str = Field(
        description="when the plan was stored (ISO 8601, UTC)",
        examples=["2026-12-14T23:40:00.000Z"],
        json_schema_extra={"format": "date-time"},
    )
    links: Links
    origin: dict[str, float]
    destination: dict[str, float]
    region: str
    options: dict[str, Any]
    route: dict[str, Any]
    elevation: dict[str, Any]
    velocity: dict[str, Any]
    trip: dict[str, Any]
    strategies: dict[str, StrategySummary]
    timings_s: dict[str, float | None]
    attribution: str


class PlanListItem(BaseModel):
    """A stored plan in a listing: what was asked, and links to the rest."""

    id: str
    created_at: str = Field(description="ISO 8601, UTC", json_schema_extra={"format": "date-time"})
    region: str | None
    origin: dict[str, float] | None
    destination: dict[str, float] | None
    via: list[dict[str, float]]
    strategies: list[str]
    round_trips: int | None
    distance_m: float | None
    duration_s: float | None
    links: Links


class PlanList(BaseModel):
    """One page of plans, newest first; follow `links.next` for the next page."""

    items: list[PlanListItem]
    next_cursor: str | None = Field(
        description="pass as `cursor` for the next page; null on the last page"
    )
    links: dict[str, str]


class JobOut(BaseModel):
    """A plan computed in the background."""

    id: str
    kind: str
    status: Literal["queued", "running", "succeeded", "failed"]
    stage: str = Field(
        description="the planner stage running now (route, profile, velocity, strategy <name>, done)"
    )
    progress: float = Field(ge=0, le=1, description="fraction of the stages done [-]")
    created_at: str = Field(description="ISO 8601, UTC", json_schema_extra={"format": "date-time"})
    updated_at: str = Field(description="ISO 8601, UTC", json_schema_extra={"format": "date-time"})
    error: ProblemModel | None = None
    links: Links


class SimulationOut(BaseModel):
    model_config = ConfigDict(extra="allow")
    cycle: dict[str, Any]
    vehicle: str
    results: dict[str, StrategySummary]
    timings_s: dict[str, float]


class RouteProperties(BaseModel):
    model_config = ConfigDict(extra="allow")
    region: str
    cost: str
    length_m: float
    time_s: float
    itinerary: list[dict[str, Any]]
    attribution: str


class RouteFeature(BaseModel):
    """RFC 7946 GeoJSON Feature (a LineString) with length, time, itinerary, attribution."""

    model_config = ConfigDict(extra="allow")
    type: Literal["Feature"]
    geometry: dict[str, Any]
    properties: RouteProperties


class ElevationPolyline(Strict):
    """A polyline to profile; elevation is sampled every ``spacing_m`` along it."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "region": "portland",
                    "spacing_m": 10,
                    "points": [
                        {"lat_deg": 45.5155, "lon_deg": -122.6793},
                        {"lat_deg": 45.5122, "lon_deg": -122.6587},
                    ],
                }
            ]
        },
    )

    region: str = RegionId(None, "region with a DEM (portland, andorra)")
    points: list[LatLon] = Field(
        min_length=2,
        max_length=100_000,
        description="polyline vertices (at most PHEV_MAX_POLYLINE_POINTS, default 5000)",
    )
    spacing_m: SFloat = Field(
        10.0, ge=1, le=1000, allow_inf_nan=False, description="sample spacing [m]"
    )
    allow_gaps: SBool = Field(
        False, description="hold the nearest value where the DEM has no data (else 422)"
    )


class PointElevation(BaseModel):
    lat_deg: float
    lon_deg: float
    elevation_m: float | None


class ElevationOut(BaseModel):
    region: str
    grade_source: str = Field(description='"dem:<file>" (grade from the DEM)')
    ascent_m: float
    descent_m: float
    distance_m: list[float]
    elevation_m: list[float | None]
    grade: list[float | None] = Field(description="rise/run")
    points: list[PointElevation] | None = None
    attribution: str


class CycleInfo(BaseModel):
    model_config = ConfigDict(extra="allow")
    name: str
    kind: str
    duration_s: float
    distance_m: float
    max_speed_mps: float
    n_samples: int
    has_grade: bool
    description: str
    source: str


class CycleDetail(CycleInfo):
    time_s: list[float]
    speed_mps: list[float]
    grade: list[float]


class VehicleInfo(BaseModel):
    model_config = ConfigDict(extra="allow")
    id: str
    name: str


class DemCoverage(BaseModel):
    bounds_deg: list[float] = Field(
        description="the DEM's own [min_lon, min_lat, max_lon, max_lat] [deg]"
    )
    node_share: float = Field(
        description="share of the road graph's nodes with a valid elevation [-]"
    )
    nodes_covered: int
    nodes_outside: int
    nodes_void: int


class RegionInfo(BaseModel):
    model_config = ConfigDict(extra="allow")
    name: str
    bounds_deg: list[float] = Field(
        description="the road network's [min_lon, min_lat, max_lon, max_lat] [deg]"
    )
    attribution: str
    has_dem: bool
    dem: DemCoverage | None = Field(None, description="the DEM's coverage (null without a DEM)")
    source: str = Field("bundled", description='"bundled" or "user" (phev-planner regions add)')


class StrategyOptionInfo(BaseModel):
    """One option of a strategy: type, default (null: computed, see the description), bounds."""

    model_config = ConfigDict(extra="allow")
    type: Literal["float", "int", "bool", "str"]
    default: Any = None
    description: str | None = None
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None


class StrategyInfo(BaseModel):
    name: str
    summary: str = Field(description="what the strategy does, in one line")
    options: dict[str, StrategyOptionInfo]


class Health(BaseModel):
    status: str
    detail: dict[str, Any] = {}
