"""The plan report: an HTML page a person reads (Jinja2 template ``report.html``), with the
SVG charts of :mod:`app.services.charts` inline.

The page works offline and under a strict Content-Security-Policy: one stylesheet from
``/static``, no script, no inline style, no font or other external resource. Each chart is
inline twice, at desktop and at phone width (CSS shows one), so chart text stays readable on
a 390 px screen. One unit system per page (``?units=si|us``; default: US for regions in the
US, SI elsewhere).

Charts (also served alone at ``/v1/plans/{id}/plots/{name}.svg``): ``route`` (the route over
the region's roads), ``elevation`` (elevation and grade against distance, or "no elevation
data"), ``velocity`` (predicted speed against time), ``soc`` (each strategy's SOC against
distance, with SOC_ref), ``co2`` (CO2 per distance of each strategy, fuel and grid parts),
``eco`` (predicted and eco speed against distance, when the plan has an eco velocity).
"""

from __future__ import annotations

import datetime as dt
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.schemas.plan_document import ChargeDepletion, PlanDocument
from app.services.charts import PLOTS, SIZES, PlanLike, as_document, chart_svg, identical_soc
from app.services.units import UNIT_SYSTEMS, Units, units_for

if TYPE_CHECKING:
    import jinja2

    from gis.regions import Region

TEMPLATES = Path(__file__).resolve().parents[1] / "templates"
CAPTIONS = {
    "route": "Route over the region's roads",
    "elevation": "Elevation and grade along the route",
    "velocity": "Predicted velocity",
    "soc": "State of charge against distance",
    "co2": "CO2 per distance by strategy",
    "energy": "Energy audit: where each strategy's fuel and battery energy went, per distance",
    "eco": "Predicted and eco velocity against distance, with the limits and the stops",
}
SOC_REF_TEXT = (
    "SOC_ref is the reference the adaptive strategies track: a straight line from the initial SOC "
    "to the lowest allowed SOC over the trip's distance (thesis eq. 4.6), so the battery is used up "
    "evenly and reaches its floor as the trip ends. EV/CS ignores it (electric first, then charge "
    "sustaining); DP needs no reference (it optimises the whole trip at once)."
)
__all__ = [
    "PLOTS",
    "SIZES",
    "UNIT_SYSTEMS",
    "PlanLike",
    "UnknownPlotError",
    "as_document",
    "environment",
    "plot_svg",
    "report_html",
    "report_plots",
]


class UnknownPlotError(LookupError):
    def __init__(self, name: str) -> None:
        super().__init__(f"unknown plot {name!r}; plots: {', '.join(PLOTS)}")


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """The Jinja2 environment of the pages (autoescape on for every template)."""
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["fmt"] = lambda x, spec: "n/a" if x is None else format(x, spec)
    from app.services.labels import elevation_source, strategy_label, strategy_tip

    env.globals.update(
        strategy_label=strategy_label, strategy_tip=strategy_tip, elevation_source=elevation_source
    )
    return env


def _region(name: str) -> Region | None:
    from gis.regions import load_region

    try:
        return load_region(name)
    except Exception:  # noqa: BLE001 -- a plan of a region no longer installed: no roads drawn
        return None


def plan_units(plan: PlanLike, system: str | None) -> Units:
    region = _region(as_document(plan).region)
    return units_for(system, getattr(region, "country", None))


def report_plots(plan: PlanLike) -> tuple[str, ...]:
    """The charts the report shows: the eco velocity only when the plan has one."""
    eco = as_document(plan).eco
    return tuple(n for n in PLOTS if n != "eco" or eco is not None)


def plot_svg(plan: PlanLike, name: str, units: Units, size: str = "wide") -> str:
    """One chart as an ``<svg>`` element (no XML prolog)."""
    if name not in PLOTS:
        raise UnknownPlotError(name)
    doc = as_document(plan)
    region = _region(doc.region) if name == "route" else None
    return chart_svg(doc, name, units, size, region)


def _rows(plan: PlanDocument, u: Units) -> list[dict[str, Any]]:
    same = identical_soc(plan.strategies)
    rows = []
    for name, s in plan.strategies.items():
        rows.append(
            {
                "name": name,
                "same_as": same.get(name),
                "co2_rate": u.co2_rate_of(s.co2_g_per_mi),
                "co2_mass": (s.co2_g or 0.0) / 1000.0 / u.kg_per_mass,
                "fuel": None if s.fuel_gal is None else s.fuel_gal * u.gal_to_fuel,
                "grid_kwh": s.grid_energy_kwh,
                "soc_final": s.soc_final,
                "soc_ref_mse": s.soc_ref_mse,
                "shortfall_steps": s.shortfall_steps or 0,
            }
        )
    return rows


def _mass(co2_g: float | None, u: Units) -> float | None:
    return None if co2_g is None else co2_g / 1000.0 / u.kg_per_mass


def _eco_rows(plan: PlanDocument, u: Units) -> list[dict[str, Any]]:
    """The eco table: each strategy's CO2 on the predicted and on the eco velocity."""
    eco = plan.eco
    if eco is None:
        return []
    rows = []
    for name, e in eco.strategies.items():
        pred = plan.strategies.get(name)
        saved = eco.co2_saved.get(name)
        rows.append(
            {
                "name": name,
                "predicted": None if pred is None else _mass(pred.co2_g, u),
                "eco": _mass(e.co2_g, u),
                "eco_rate": u.co2_rate_of(e.co2_g_per_mi),
                "saved_percent": None if saved is None else saved.percent,
                "soc_final": e.soc_final,
            }
        )
    return rows


def derived_co2_basis(plan: PlanDocument) -> str | None:
    """The CO2 factors the plan used, read back from its own totals (fuel CO2 / fuel volume,
    grid CO2 / wall energy), when the plan does not state them itself."""
    fuel = next(
        (
            s.fuel_co2_g / s.fuel_gal
            for s in plan.strategies.values()
            if s.fuel_gal is not None and s.fuel_gal > 1e-6 and s.fuel_co2_g is not None
        ),
        None,
    )
    grid = next(
        (
            s.grid_co2_g / s.grid_energy_kwh
            for s in plan.strategies.values()
            if s.grid_energy_kwh is not None
            and s.grid_energy_kwh > 1e-6
            and s.grid_co2_g is not None
        ),
        None,
    )
    parts = []
    if fuel is not None:
        parts.append(f"fuel {fuel / 1000:.2f} kg CO2 per gallon burned")
    if grid is not None:
        parts.append(f"grid {grid:.0f} g CO2 per kWh that the grid term prices")
    return ("CO2 counts " + " and ".join(parts) + " (thesis 3.3).") if parts else None


def charge_depletion_sentences(cd: ChargeDepletion | None) -> list[str]:
    """What the plan's charge-depletion block means, as sentences a person reads.

    ``cd`` is the plan's ``charge_depletion`` (:meth:`Plan.charge_depletion_json`; a plan
    stored with a plain text there reads it as ``note``, :mod:`app.documents`).
    """
    if cd is None:
        return []
    out = []
    floor = cd.soc_ref_end
    ae_end = cd.all_electric_end_soc
    if cd.within_all_electric_range:
        out.append(
            "This trip is within the all-electric range: driven on the battery alone it would end "
            f"at SOC {ae_end:.2f}, above the floor, so no strategy can deplete to the floor and the "
            "SOC reference ends where all-electric driving ends."
            if ae_end is not None
            else "This trip is within the all-electric range: the battery cannot be depleted to the "
            "floor on it."
        )
    elif floor is not None:
        tail = (
            f" (all-electric driving would reach SOC {max(ae_end, 0.0):.2f} before the end)"
            if ae_end is not None
            else ""
        )
        out.append(
            "This trip is longer than the all-electric range"
            + tail
            + f", so the charge-depletion plan spends the battery down to the floor, SOC {floor:.2f}."
        )
    if cd.dp_terminal == "floor" and cd.dp_terminal_reached is not None:
        out.append(
            "The DP plan ends at the floor."
            if cd.dp_terminal_reached
            else "The DP plan does not reach the floor on this trip."
        )
    if cd.equivalence_factor is not None:
        out.append(
            f"Equivalence factor of the DP plan (its co-state, for an on-board A-ECMS): "
            f"s = {cd.equivalence_factor:.3f}."
        )
    if cd.note:
        out.append(cd.note)
    return out


def report_context(
    plan_id: str,
    created_at: float,
    plan: PlanLike,
    svgs: dict[tuple[str, str], str],
    u: Units,
) -> dict[str, Any]:
    doc = as_document(plan)
    r, trip = doc.route, doc.trip
    roads = " → ".join(dict.fromkeys(i.name or i.ref or "(unnamed)" for i in r.itinerary))
    best = min(doc.strategies.items(), key=lambda kv: kv[1].co2_g or float("inf"))[0]
    figures = [
        {
            "name": n,
            "caption": CAPTIONS[n],
            "wide": svgs[(n, "wide")],
            "narrow": svgs[(n, "narrow")],
        }
        for n in report_plots(doc)
    ]
    caption = doc.co2.caption if doc.co2 is not None else None
    return {
        "plan_id": plan_id,
        "plan": doc,
        "u": u,
        "route": r,
        "trip": trip,
        "roads": roads,
        "when": dt.datetime.fromtimestamp(created_at, dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "rows": _rows(doc, u),
        "eco_rows": _eco_rows(doc, u),
        "best": best,
        "figures": figures,
        "soc_ref_text": SOC_REF_TEXT,
        "other_units": "us" if u.system == "si" else "si",
        "no_dem": doc.elevation.grade_source == "none",
        "co2_basis": " ".join(
            t if t.endswith(".") else t + "." for t in (caption, derived_co2_basis(doc)) if t
        ),
        "charge_depletion": " ".join(charge_depletion_sentences(doc.charge_depletion)),
        "base": f"/v1/plans/{plan_id}",
    }


def report_html(
    plan_id: str,
    created_at: float,
    plan: PlanLike,
    svgs: dict[tuple[str, str], str],
    u: Units,
) -> str:
    """The whole report page; ``svgs`` maps (chart, size) to its ``<svg>`` element."""
    return (
        environment()
        .get_template("report.html")
        .render(report_context(plan_id, created_at, plan, svgs, u))
    )
