"""The plan report: an HTML page a person reads, with SVG charts drawn by matplotlib.

Charts (also served alone at ``/v1/plans/{id}/plots/{name}.svg``): ``route`` (the route's
shape, lon/lat), ``elevation`` (elevation and grade against distance), ``velocity`` (speed
against time), ``soc`` (each strategy's SOC against distance, with SOC_ref), ``co2`` (CO2 per
mile of each strategy, fuel and grid parts), ``eco`` (predicted and eco speed against distance with
the limits and the stops, when the plan has an eco velocity). Text is drawn as paths (``svg.fonttype =
"path"``) and the page holds no script and links no font or stylesheet: it renders offline.
Figures are built with :class:`matplotlib.figure.Figure` (no pyplot state), so rendering is
thread-safe.
"""

from __future__ import annotations

import html
import io
import math
import re
from typing import Any

PLOTS = ("route", "elevation", "velocity", "soc", "co2", "eco")
M_PER_KM = 1000.0
MPS_PER_MPH = 0.44704
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")


class UnknownPlotError(LookupError):
    def __init__(self, name: str) -> None:
        super().__init__(f"unknown plot {name!r}; plots: {', '.join(PLOTS)}")


def _figure(w: float = 7.0, h: float = 3.2):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=100, layout="constrained")
    return fig


def _svg(fig) -> str:
    import matplotlib

    buf = io.StringIO()
    with matplotlib.rc_context({"svg.fonttype": "path", "svg.hashsalt": "phev-planner"}):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    text = buf.getvalue()
    start = text.find("<svg")
    text = text[start:] if start >= 0 else text
    return re.sub(r"\s*<metadata>.*?</metadata>", "", text, count=1, flags=re.S)


def _route(plan: dict[str, Any]):
    fig = _figure(5.0, 4.0)
    ax = fig.add_subplot()
    coords = plan["route"]["geojson"]["geometry"]["coordinates"]
    lon = [c[0] for c in coords]
    lat = [c[1] for c in coords]
    ax.plot(lon, lat, color=COLORS[0], lw=2)
    ax.plot(lon[:1], lat[:1], "o", color="#2ca02c", label="origin")
    ax.plot(lon[-1:], lat[-1:], "s", color="#d62728", label="destination")
    ax.set_xlabel("longitude [deg]")
    ax.set_ylabel("latitude [deg]")
    # equal ground distances on both axes; plain degrees, no offset notation
    ax.set_aspect(1.0 / max(0.2, math.cos(math.radians(sum(lat) / len(lat)))), adjustable="datalim")
    ax.ticklabel_format(useOffset=False, style="plain")
    ax.locator_params(axis="x", nbins=3)
    ax.set_title(f"Route by {plan['route']['cost']}: {plan['route']['length_m'] / M_PER_KM:.2f} km")
    ax.legend(loc="best", fontsize=8)
    ax.text(0.99, 0.01, plan.get("attribution", ""), transform=ax.transAxes, fontsize=6, color="#555",
            ha="right", va="bottom", bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none", "pad": 1})
    return fig


def _elevation(plan: dict[str, Any]):
    e = plan["elevation"]
    fig = _figure()
    ax = fig.add_subplot()
    d_km = [x / M_PER_KM for x in e["distance_m"]]
    ax.plot(d_km, e["elevation_m"], color=COLORS[0], label="elevation")
    ax.set_xlabel("distance [km]")
    ax.set_ylabel("elevation [m]")
    ax2 = ax.twinx()
    ax2.plot(d_km, [100 * g for g in e["grade"]], color=COLORS[1], lw=0.8, label="grade")
    ax2.set_ylabel("grade [%]")
    src = e["grade_source"]
    ax.set_title(f"Elevation and grade (source: {src}; ascent {e['ascent_m']:.0f} m, descent {e['descent_m']:.0f} m)",
                 fontsize=9)
    return fig


def _velocity(plan: dict[str, Any]):
    v = plan["velocity"]
    fig = _figure()
    ax = fig.add_subplot()
    ax.plot([t / 60 for t in v["time_s"]], [s / MPS_PER_MPH for s in v["speed_mps"]], color=COLORS[0], lw=0.9)
    ax.set_xlabel("time [min]")
    ax.set_ylabel("speed [mph]")
    ax.set_title(f"Predicted velocity ({v['duration_s'] / 60:.1f} min, {v['distance_m'] / M_PER_KM:.2f} km)")
    return fig


def _soc(plan: dict[str, Any]):
    fig = _figure()
    ax = fig.add_subplot()
    ref_drawn = False
    for i, (name, s) in enumerate(plan["strategies"].items()):
        tr = s.get("soc_trace") or {}
        d_km = [x / M_PER_KM for x in tr.get("distance_m", [])]
        if not ref_drawn and tr.get("soc_ref"):
            ax.plot(d_km, tr["soc_ref"], "k--", lw=1, label="SOC_ref")
            ref_drawn = True
        ax.plot(d_km, tr.get("soc", []), color=COLORS[i % len(COLORS)], lw=1.2, label=name)
    ax.set_xlabel("distance [km]")
    ax.set_ylabel("SOC [-]")
    ax.set_title("State of charge of each strategy against distance")
    ax.legend(loc="best", fontsize=8)
    return fig


def _co2(plan: dict[str, Any]):
    fig = _figure()
    ax = fig.add_subplot()
    names = list(plan["strategies"])
    dist_mi = max(plan["trip"]["distance_mi"] or 0.0, 1e-9)
    fuel = [(plan["strategies"][n].get("fuel_co2_g") or 0.0) / dist_mi for n in names]
    grid = [(plan["strategies"][n].get("grid_co2_g") or 0.0) / dist_mi for n in names]
    ax.bar(names, fuel, color="#7f7f7f", label="fuel")
    ax.bar(names, grid, bottom=fuel, color="#2ca02c", label="grid")
    for i, n in enumerate(names):
        total = plan["strategies"][n].get("co2_g_per_mi") or 0.0
        ax.text(i, fuel[i] + grid[i], f"{total:.0f}", ha="center", va="bottom", fontsize=8)
    ax.set_ylabel("CO2 [g/mi]")
    ax.set_title("CO2 per mile by strategy")
    ax.legend(loc="best", fontsize=8)
    return fig


def _eco(plan: dict[str, Any]):
    """Predicted vs eco speed against distance, with the posted limit and the stops."""
    eco = plan.get("eco")
    fig = _figure()
    ax = fig.add_subplot()
    if not eco:
        ax.text(0.5, 0.5, "no eco velocity in this plan (plan with eco_velocity)", ha="center", va="center",
                transform=ax.transAxes)
        ax.set_axis_off()
        return fig
    ch = eco["chart"]

    def km(xs):
        return [x / M_PER_KM for x in xs]

    def mph(xs):
        return [x / MPS_PER_MPH for x in xs]

    ax.step(km(ch["speed_limit"]["distance_m"]), mph(ch["speed_limit"]["speed_mps"]), where="post", color="#999",
            lw=0.9, label="speed limit")
    ax.plot(km(ch["predicted"]["distance_m"]), mph(ch["predicted"]["speed_mps"]), color=COLORS[0], lw=0.9,
            label=f"predicted ({eco['predicted_time_s'] / 60:.1f} min)")
    ax.plot(km(ch["eco"]["distance_m"]), mph(ch["eco"]["speed_mps"]), color=COLORS[2], lw=1.1,
            label=f"eco ({eco['eco_time_s'] / 60:.1f} min)")
    if ch["stop_distance_m"]:
        ax.plot(km(ch["stop_distance_m"]), [0.0] * len(ch["stop_distance_m"]), "v", color=COLORS[1], ms=4,
                label="stop")
    ax.set_xlabel("distance [km]")
    ax.set_ylabel("speed [mph]")
    saved = ", ".join(f"{n} {v['percent']:.1f} %" for n, v in eco["co2_saved"].items() if v.get("percent") is not None)
    ax.set_title(f"Predicted and eco velocity (time slack {eco['time_slack']:g}; CO2 saved: {saved})", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    return fig


_DRAW = {"route": _route, "elevation": _elevation, "velocity": _velocity, "soc": _soc, "co2": _co2, "eco": _eco}


def plot_svg(plan: dict[str, Any], name: str) -> str:
    """One chart as an SVG document (no XML prolog)."""
    if name not in _DRAW:
        raise UnknownPlotError(name)
    return _svg(_DRAW[name](plan))


def _fmt(x: Any, spec: str) -> str:
    return "n/a" if x is None else format(x, spec)


def report_html(plan_id: str, created_at: float, plan: dict[str, Any], svgs: dict[str, str]) -> str:
    """The whole report page (inline SVG, inline CSS, no script)."""
    import datetime as dt

    e = html.escape
    r, trip = plan["route"], plan["trip"]
    roads = " → ".join(dict.fromkeys(i.get("name") or i.get("ref") or "(unnamed)" for i in r["itinerary"]))
    rows = []
    for name, s in plan["strategies"].items():
        rows.append(
            f"<tr><th scope=row>{e(name)}</th><td>{_fmt(s.get('co2_g_per_mi'), '.1f')}</td>"
            f"<td>{_fmt((s.get('co2_g') or 0) / 1000, '.2f')}</td><td>{_fmt(s.get('fuel_gal'), '.3f')}</td>"
            f"<td>{_fmt(s.get('grid_energy_kwh'), '.2f')}</td><td>{_fmt(s.get('soc_final'), '.3f')}</td>"
            f"<td>{_fmt(s.get('soc_ref_mse'), '.2e')}</td></tr>")
    when = dt.datetime.fromtimestamp(created_at, dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    o, d = plan["origin"], plan["destination"]
    figures = "\n".join(
        f'<figure id="plot-{n}"><figcaption>{e(cap)} (<a href="plots/{n}.svg">SVG</a>)</figcaption>{svgs[n]}</figure>'
        for n, cap in (("route", "Route"), ("elevation", "Elevation and grade"), ("velocity", "Predicted velocity"),
                       ("soc", "State of charge against distance, with SOC_ref"), ("co2", "CO2 by strategy"))
        + ((("eco", "Predicted and eco velocity against distance, with the limits and the stops"),)
           if plan.get("eco") else ()))
    rt = f", {trip['round_trips']} round trips" if trip.get("round_trips") else ""
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>Trip plan {e(plan_id)} · phev-planner</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 1.5rem auto; max-width: 60rem; color: #222; padding: 0 1rem; }}
table {{ border-collapse: collapse; margin: 1rem 0; }}
th, td {{ border: 1px solid #ccc; padding: 0.3rem 0.6rem; text-align: right; }}
th[scope=row], thead th {{ text-align: left; background: #f4f4f4; }}
figure {{ margin: 1.5rem 0; }} figure svg {{ max-width: 100%; height: auto; }}
dl {{ display: grid; grid-template-columns: max-content auto; gap: 0.2rem 1rem; }} dt {{ font-weight: 600; }}
.attribution {{ font-size: 0.85rem; color: #555; }}
</style></head>
<body>
<h1>Trip plan {e(plan_id)}</h1>
<dl>
<dt>Region</dt><dd>{e(plan['region'])}</dd>
<dt>From</dt><dd>{o['lat_deg']:.5f}, {o['lon_deg']:.5f}</dd>
<dt>To</dt><dd>{d['lat_deg']:.5f}, {d['lon_deg']:.5f}</dd>
<dt>Route</dt><dd>{r['length_m'] / 1000:.2f} km by {e(r['cost'])}: {e(roads)}</dd>
<dt>Trip</dt><dd>{trip['distance_m'] / 1000:.2f} km ({trip['distance_mi']:.2f} mi), {trip['duration_s'] / 60:.1f} min{rt}</dd>
<dt>Grade</dt><dd>{e(plan['elevation']['grade_source'])}</dd>
<dt>Planned</dt><dd>{when}</dd>
</dl>
<h2>Results</h2>
<table id="results">
<thead><tr><th>strategy</th><th>CO2 [g/mi]</th><th>CO2 [kg]</th><th>fuel [gal]</th><th>grid [kWh]</th><th>SOC end</th><th>SOC MSE vs ref</th></tr></thead>
<tbody>
{''.join(rows)}
</tbody></table>
<h2>Charts</h2>
{figures}
<p class="attribution">{e(plan.get('attribution', ''))}. JSON: <a href="/v1/plans/{e(plan_id)}">/v1/plans/{e(plan_id)}</a>,
route: <a href="route.geojson">GeoJSON</a>.</p>
</body></html>
"""
