"""``POST /v1/simulations``: strategies on a bundled cycle or an uploaded speed/grade profile."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from fastapi import APIRouter, Query, Request
from pydantic import ValidationError
from starlette.concurrency import run_in_threadpool

from app.deps import ApiKeyDep, Services, ServicesDep
from app.problems import ApiProblem, _field, error_message
from app.routes import ERRORS
from app.routes.plans import overloaded
from app.schemas import SimulationOut, SimulationRequest
from app.services.catalogue import ID_PATTERN, get_vehicle
from app.services.jobs import run_simulation
from app.services.preflight import check_dp, check_soc_window, check_steps

if TYPE_CHECKING:
    from concurrent.futures import Future

    from simcore.cycles import DriveCycle

router = APIRouter(
    prefix="/v1",
    tags=["simulations"],
    responses={k: ERRORS[k] for k in (400, 413, 415, 422, 500, 503)},
)


def _strategies_pattern() -> str:
    """A comma-separated list of registered strategy names (the schema says what is accepted)."""
    from simcore.strategies import list_strategies

    name = "(?:" + "|".join(sorted(list_strategies(), key=len, reverse=True)) + ")"
    return rf"^{name}(?:,{name})*$"


STRATEGIES_PATTERN = _strategies_pattern()

# No text/plain: a cross-origin "simple" POST (text/plain, no preflight) must not be parsed.
CSV_MEDIA_TYPES = ("text/csv", "application/csv")
JSON_MEDIA_TYPES = ("application/json",)

OPENAPI_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {"$ref": "#/components/schemas/SimulationRequest"},
                "examples": {
                    "bundled cycle": {"value": {"cycle": "udds", "strategies": ["ev_cs", "aecms"]}},
                    "JSON profile": {
                        "value": {
                            "profile": {
                                "time_s": [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10],
                                "speed_mps": [0, 2, 4, 6, 8, 10, 10, 8, 5, 2, 0],
                            },
                            "strategies": ["ev_cs"],
                        }
                    },
                },
            },
            "text/csv": {
                "schema": {"type": "string"},
                "example": "time_s,speed_mps,grade\n0,0,0\n1,2,0\n2,4,0.01\n3,5,0.01\n4,3,0\n5,0,0\n",
            },
        },
    }
}


def _validation(exc: ValidationError) -> ApiProblem:
    errors = [
        {
            "field": _field(tuple(e["loc"])),
            "in": "body",
            "message": error_message(e),
            "type": e["type"],
        }
        for e in exc.errors()
    ]
    return ApiProblem(
        422,
        "validation-error",
        "Invalid request",
        "; ".join(f"{x['field']}: {x['message']}" for x in errors),
        errors=errors,
    )


def select_options(name: str, opts: dict[str, Any]) -> dict[str, Any]:
    from simcore.strategies import select_options as select

    return select(name, opts)


def _build_cycle(req: SimulationRequest, max_points: int) -> DriveCycle:
    from simcore.cycles import DriveCycle, load_cycle, load_cycle_csv

    if req.cycle is not None:
        cycle = load_cycle(req.cycle)
    elif req.profile is not None:
        p = req.profile
        check_steps(len(p.time_s), max_points, "the profile")
        grade = np.asarray(p.grade if p.grade is not None else np.zeros(len(p.time_s)), dtype=float)
        cycle = DriveCycle(
            "profile",
            np.asarray(p.time_s, dtype=float),
            np.asarray(p.speed_mps, dtype=float),
            grade,
        )
    else:
        assert req.profile_csv is not None
        rows = req.profile_csv.count("\n")
        check_steps(rows, max_points, "the CSV profile")
        cycle = load_cycle_csv(
            req.profile_csv if "\n" in req.profile_csv else req.profile_csv + "\n", name="profile"
        )
    if req.round_trip:
        cycle = cycle.round_trip()
    if req.repeat > 1:
        check_steps(
            cycle.time_s.size * req.repeat, max_points, f"the cycle repeated {req.repeat} times"
        )
        cycle = cycle.repeat(req.repeat)
    check_steps(int(cycle.time_s.size), max_points, "the cycle")
    _check_bounds(
        cycle, "cycle" if req.cycle else "profile" if req.profile is not None else "profile_csv"
    )
    return cycle


def _check_bounds(cycle: DriveCycle, field: str) -> None:
    """The bounds of ``Profile`` on the cycle as it will run (a CSV profile, after ``repeat``
    and ``round_trip``): 422 naming the first sample outside them."""
    from app.schemas import profile_bounds_error

    for name, values in (
        ("time_s", cycle.time_s),
        ("speed_mps", cycle.speed_mps),
        ("grade", cycle.grade),
    ):
        msg = profile_bounds_error(name, values)
        if msg is not None:
            raise ApiProblem(
                422,
                "validation-error",
                "Invalid request",
                f"{field}: {msg}",
                errors=[{"field": field, "in": "body", "message": msg, "type": "bounds"}],
            )


async def _queue(
    raw: bytes,
    svc: Services,
    ctype: str,
    strategies: str | None,
    vehicle: str | None,
    api_key: str | None = None,
) -> tuple[Future[Any], SimulationRequest, DriveCycle]:
    """Parse and check the body, build the cycle and queue the work; (future, request, cycle)."""
    s = svc.settings
    try:
        if ctype in CSV_MEDIA_TYPES:
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise ApiProblem(
                    400, "malformed-csv", "Malformed CSV", f"the body is not UTF-8 text: {exc}"
                ) from None
            data: dict[str, Any] = {"profile_csv": text}
            if strategies:
                data["strategies"] = [x.strip() for x in strategies.split(",") if x.strip()]
            if vehicle:
                data["vehicle"] = vehicle
            req = SimulationRequest.model_validate(data)
        else:
            try:
                req = SimulationRequest.model_validate_json(raw or b"null")
            except ValidationError as exc:
                if any(e["type"] == "json_invalid" for e in exc.errors()):
                    raise ApiProblem(
                        400,
                        "malformed-json",
                        "Malformed JSON",
                        f"the request body is not valid JSON: {exc.errors()[0]['msg']}",
                    ) from None
                raise
    except ValidationError as exc:
        raise _validation(exc) from None
    from app.services.user_vehicles import check_owner

    await run_in_threadpool(check_owner, svc.store, req.vehicle, api_key)  # the key's own only
    veh = await run_in_threadpool(
        get_vehicle, req.vehicle
    )  # a catalogue id, checked before queuing
    check_soc_window(veh, req.soc_init, req.soc_min)
    cycle = await run_in_threadpool(_build_cycle, req, s.max_profile_points)
    check_dp(req.strategies, req.strategy_option("soc_points"), int(cycle.time_s.size), s)
    opts = req.model_dump(mode="json")  # strategy names as plain strings
    per_strategy = [(name, select_options(name, opts)) for name in opts["strategies"]]
    problem_kw = {
        k: opts[k]
        for k in (
            "soc_init",
            "soc_min",
            "grid_co2_g_per_kwh",
            "control_step_w",
            "co2_basis",
            "charger_efficiency",
        )
        if opts.get(k) is not None
    }
    fut = svc.runner.submit(
        run_simulation, cycle, req.vehicle, per_strategy, problem_kw, req.include_trace
    )
    return fut, req, cycle


@router.post(
    "/simulations",
    response_model=SimulationOut,
    summary="Simulate strategies on a drive cycle",
    openapi_extra=OPENAPI_BODY,
)
async def create_simulation(
    request: Request,
    svc: ServicesDep,
    api_key: ApiKeyDep,
    strategies: Annotated[
        str | None,
        Query(
            description="text/csv bodies: comma-separated strategies (`GET /v1/strategies`)",
            max_length=200,
            pattern=STRATEGIES_PATTERN,
        ),
    ] = None,
    vehicle: Annotated[
        str | None,
        Query(
            description="text/csv bodies: vehicle id (`GET /v1/vehicles`)",
            max_length=64,
            pattern=ID_PATTERN,
        ),
    ] = None,
) -> Any:
    """Run each strategy on a bundled cycle (`cycle`), a JSON profile (`profile`: `time_s`,
    `speed_mps`, optional `grade`) or a CSV profile (`profile_csv`, or the whole body as
    `text/csv` with the options in the query string). A profile the vehicle cannot follow is
    a 422 unless `allow_shortfall` is true."""
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if (
        ctype not in CSV_MEDIA_TYPES
        and ctype not in JSON_MEDIA_TYPES
        and not ctype.endswith("+json")
    ):
        raise ApiProblem(
            415,
            "unsupported-media-type",
            "Unsupported media type",
            f"send the body as application/json or text/csv, not {ctype or 'without a Content-Type'!r}",
        )
    raw = await request.body()  # bounded in size and time by the middleware
    slot = svc.admission.try_acquire(svc.settings.max_pending)  # no await between check and reserve
    if slot is None:
        raise overloaded(svc)
    try:
        fut, req, cycle = await _queue(raw, svc, ctype, strategies, vehicle, api_key)
    except BaseException:
        slot.release()
        raise
    slot.release_when_done(fut)
    s = svc.settings
    res = await svc.runner.wait(fut, s.request_timeout_s)
    if res is None:
        raise ApiProblem(
            503,
            "request-timeout",
            "Simulation took too long",
            f"the simulation did not finish within {s.request_timeout_s} s (PHEV_REQUEST_TIMEOUT_S); "
            "use a shorter cycle, fewer strategies or a smaller DP grid",
        )
    if not res["ok"]:
        p = res["problem"]
        raise ApiProblem(  # with its extras: a bug's error_id, ...
            p["status"],
            p["type"].rsplit(":", 1)[-1],
            p["title"],
            p["detail"],
            **{
                k: v
                for k, v in p.items()
                if k not in ("type", "title", "status", "detail", "instance")
            },
        )
    short = {n: r["shortfall_steps"] for n, r in res["results"].items() if r.get("shortfall_steps")}
    if short and not req.allow_shortfall:
        name, steps = next(iter(short.items()))
        raise ApiProblem(
            422,
            "profile-cannot-be-followed",
            "The vehicle cannot follow the profile",
            f"with {name}, the vehicle falls short of the requested speed/grade at {steps} step(s) "
            f"({res['results'][name]['shortfall_energy_j'] / 1000:.1f} kJ missing): lower the speed, "
            "acceleration or grade, or send allow_shortfall=true to get the results anyway",
            shortfall_steps=short,
        )
    return {
        "cycle": {
            "name": cycle.name,
            "duration_s": float(cycle.duration_s),
            "distance_m": float(cycle.total_distance_m),
            "n_samples": int(cycle.time_s.size),
        },
        "vehicle": req.vehicle,
        "results": res["results"],
        "timings_s": res["timings_s"],
    }
