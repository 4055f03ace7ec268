"""The plan's charts, drawn by matplotlib as SVG that works under a strict Content-Security-Policy.

Each chart comes in two sizes: ``wide`` (a desktop page) and ``narrow`` (a phone: drawn at the
width it is shown, so its text stays at least 11 px on a 390 px screen). Text is real SVG text
(``svg.fonttype = "none"``: searchable, and measurable by the browser tests); matplotlib's
``style`` attributes are rewritten as presentation attributes and its ``<style>`` element is
dropped, so the charts need no inline CSS (``style-src 'self'``). Ids are prefixed per chart,
so several charts inline on one page never share a clip path.

Figures are built with :class:`matplotlib.figure.Figure` (no pyplot state): thread-safe.
"""

from __future__ import annotations

import io
import math
import re
import textwrap
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from app.schemas.plan_document import PlanDocument, PlanStrategy
from app.services.units import Units

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from gis.regions import Region

#: A plan as the charts take it: the typed document, or its JSON (stored or served), which
#: :func:`as_document` validates once.
PlanLike = PlanDocument | Mapping[str, Any]

PLOTS = ("route", "elevation", "velocity", "soc", "co2", "energy", "eco")
SIZES = ("wide", "narrow")
# figure size [in] and base font size [pt] (1 pt = 1 SVG unit; see the module docstring)
FIGSIZE = {"wide": (10.0, 3.9), "narrow": (4.9, 4.3)}
ROUTE_FIGSIZE = {"wide": (10.0, 6.0), "narrow": (4.9, 5.5)}
FONT_PT = {"wide": 10.0, "narrow": 11.5}
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
LINESTYLES = (
    "-",
    (0, (6, 2)),
    (0, (1, 1.5)),
    (0, (6, 2, 1, 2)),
    (0, (3, 1, 1, 1, 1, 1)),
    "-",
    "--",
    ":",
)
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
SAME_SOC = 0.002  # two SOC traces closer than this everywhere are labelled identical [-]
ROAD_STYLE = {
    "major": ("#8f8f8f", 1.5),
    "secondary": ("#ababab", 0.9),
    "minor": ("#cdcdcd", 0.55),
    "service": ("#dedede", 0.4),
}


def _rc(size: str) -> Any:  # matplotlib types the keys as a Literal of every rcParam
    f = FONT_PT[size]
    return {
        "svg.fonttype": "none",
        "svg.hashsalt": "phev-planner",
        "font.size": f,
        "axes.titlesize": f + 0.5,
        "axes.labelsize": f,
        "xtick.labelsize": f,
        "ytick.labelsize": f,
        "legend.fontsize": f,
        "font.family": "DejaVu Sans",
    }


def as_document(plan: PlanLike) -> PlanDocument:
    """The typed plan document of ``plan`` (validated once; a document is returned as it is)."""
    return plan if isinstance(plan, PlanDocument) else PlanDocument.model_validate(plan)


def _figure(size: str, figsize: tuple[float, float] | None = None) -> Figure:
    from matplotlib.figure import Figure

    return Figure(figsize=figsize or FIGSIZE[size], dpi=100, layout="constrained")


_STYLE_ATTR = re.compile(r'style="([^"]*)"')


def _presentation(match: re.Match[str]) -> str:
    attrs = []
    for decl in match.group(1).split(";"):
        if ":" in decl:
            k, v = decl.split(":", 1)
            attrs.append(f'{k.strip()}="{v.strip()}"')
    return " ".join(attrs)


def csp_safe_svg(text: str, prefix: str) -> str:
    """Matplotlib SVG -> an ``<svg>`` element with presentation attributes and prefixed ids."""
    start = text.find("<svg")
    text = text[start:] if start >= 0 else text
    text = re.sub(r"\s*<metadata>.*?</metadata>", "", text, count=1, flags=re.S)
    text = re.sub(r"\s*<style[^>]*>.*?</style>", "", text, flags=re.S)
    text = _STYLE_ATTR.sub(_presentation, text)
    text = re.sub(r'\bid="', f'id="{prefix}', text)
    text = text.replace("url(#", f"url(#{prefix}").replace('href="#', f'href="#{prefix}')
    # matplotlib's stylesheet was ``*{stroke-linejoin: round; stroke-linecap: butt}``: inherited here
    return text.replace("<svg ", '<svg stroke-linejoin="round" stroke-linecap="butt" ', 1)


def render(fig: Figure, size: str, prefix: str) -> str:
    import matplotlib

    buf = io.StringIO()
    with matplotlib.rc_context(_rc(size)):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    return csp_safe_svg(buf.getvalue(), prefix)


def _scale_bar(ax: Axes, u: Units, lon0: float, lon1: float, lat: float) -> None:
    """A bar of a round length at the lower left (ground scale at latitude ``lat``)."""
    m_per_deg_lon = math.pi / 180 * 6_371_008.8 * math.cos(math.radians(lat))
    span = u.distance_of((lon1 - lon0) * m_per_deg_lon)
    target = span / 4
    nice = min(
        (x for x in (0.1, 0.2, 0.25, 0.5, 1, 2, 2.5, 5, 10, 20, 50) if x >= target * 0.6),
        default=50,
    )
    length_deg = nice * u.m_per_distance / m_per_deg_lon
    x0 = lon0 + 0.04 * (lon1 - lon0)
    y0 = ax.get_ylim()[0] + 0.05 * (ax.get_ylim()[1] - ax.get_ylim()[0])
    ax.plot([x0, x0 + length_deg], [y0, y0], color="#222", lw=3, solid_capstyle="butt", zorder=6)
    ax.annotate(
        f"{nice:g} {u.distance}",
        (x0 + length_deg / 2, y0),
        xytext=(0, 4),
        textcoords="offset points",
        ha="center",
        va="bottom",
        zorder=6,
    )


def route_chart(plan: PlanLike, u: Units, size: str, region: Region | None = None) -> Figure:
    """The route over the surrounding roads of its region (drawn from the region's graph)."""
    plan = as_document(plan)
    fig = _figure(size, ROUTE_FIGSIZE[size])
    ax = fig.add_subplot()
    coords = np.asarray(plan.route.geojson.geometry.coordinates, dtype=float)
    lon, lat = coords[:, 0], coords[:, 1]
    lon0, lon1, lat0, lat1 = lon.min(), lon.max(), lat.min(), lat.max()
    clat = 0.5 * (lat0 + lat1)
    k = math.cos(math.radians(clat))
    # frame: the route plus a margin, widened to the figure's aspect at equal ground scale
    w, h = ROUTE_FIGSIZE[size]
    aspect = w / h * (0.92 if size == "wide" else 1.0)
    half_w = max((lon1 - lon0) * k, 0.004) * 0.56
    half_h = max(lat1 - lat0, 0.004) * 0.56
    half_w, half_h = max(half_w, half_h * aspect), max(half_h, half_w / aspect)
    clon = 0.5 * (lon0 + lon1)
    box = (clon - half_w / k, clat - half_h, clon + half_w / k, clat + half_h)
    if region is not None:
        from gis.roadmap import road_lines

        tol = max(1.0, 2 * half_w * 111_000 / 1500)  # about a pixel
        lines = road_lines(region.graph, ("service", "minor", "secondary", "major"), tol, box)
        labelled = next(
            (g for g in ("major", "secondary", "minor", "service") if lines.get(g)), None
        )
        for g, parts in lines.items():
            if parts:  # one line per group, NaN between roads: one SVG path, not thousands
                color, lw = ROAD_STYLE[g]
                gap = np.full((1, 2), np.nan)
                xy = np.concatenate([q for part in parts for q in (part, gap)])
                ax.plot(
                    xy[:, 0],
                    xy[:, 1],
                    color=color,
                    lw=lw,
                    zorder=1,
                    solid_capstyle="round",
                    label="roads (OpenStreetMap)" if g == labelled else None,
                )
    ax.plot(lon, lat, color="white", lw=6, zorder=3, solid_capstyle="round")
    ax.plot(
        lon,
        lat,
        color="#1f5fbf",
        lw=3.2,
        zorder=4,
        solid_capstyle="round",
        label=f"route by {plan.route.cost}, {u.distance_of(plan.route.length_m):.2f} {u.distance}",
    )
    via = plan.options.via
    if via:
        ax.plot(
            [p[1] for p in via],
            [p[0] for p in via],
            "D",
            color="#ff7f0e",
            mec="white",
            ms=8,
            zorder=5,
            label="via",
        )
    ax.plot(lon[:1], lat[:1], "o", color="#2ca02c", mec="white", ms=10, zorder=5, label="origin")
    ax.plot(
        lon[-1:], lat[-1:], "s", color="#d62728", mec="white", ms=9, zorder=5, label="destination"
    )
    ax.set_xlim(box[0], box[2])
    ax.set_ylim(box[1], box[3])
    ax.set_aspect(1.0 / k)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_facecolor("#f8f8f5")
    _scale_bar(ax, u, box[0], box[2], clat)
    if size == "narrow":  # below the map, where it hides no road
        ax.legend(
            loc="upper center",
            bbox_to_anchor=(0.5, -0.01),
            ncols=2,
            frameon=False,
            columnspacing=1.0,
            handlelength=1.5,
        )
    else:
        ax.legend(loc="upper left", framealpha=0.92)
    attribution = plan.attribution
    if size == "narrow":
        attribution = "\n".join(textwrap.fill(part, 44) for part in attribution.split("; "))
    ax.text(
        0.995,
        0.005,
        attribution,
        transform=ax.transAxes,
        color="#333",
        ha="right",
        va="bottom",
        zorder=7,
        bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "none", "pad": 2},
    )
    return fig


def elevation_chart(plan: PlanLike, u: Units, size: str) -> Figure:
    e = as_document(plan).elevation
    no_dem = e.grade_source == "none"
    fig = _figure(
        size, (FIGSIZE[size][0], 1.5) if no_dem else None
    )  # a message needs no chart's height
    ax = fig.add_subplot()
    if no_dem:
        ax.set_axis_off()
        ax.text(
            0.5,
            0.58,
            "No elevation data for this region",
            ha="center",
            va="center",
            fontsize=FONT_PT[size] + 3,
            transform=ax.transAxes,
        )
        ax.text(
            0.5,
            0.38,
            "(no DEM bundled: the plan used a flat road, grade 0)",
            ha="center",
            va="center",
            transform=ax.transAxes,
            color="#444",
        )
        return fig
    d = np.asarray(e.distance_m, dtype=float) / u.m_per_distance
    ax.plot(
        d,
        np.asarray(e.elevation_m, dtype=float) / u.m_per_elevation,
        color=COLORS[0],
        lw=1.6,
        label="elevation (left)",
    )
    ax.set_xlabel(f"distance [{u.distance}]")
    ax.set_ylabel(f"elevation [{u.elevation}]")
    ax2 = ax.twinx()
    ax2.plot(
        d,
        100 * np.asarray(e.grade, dtype=float),
        color=COLORS[1],
        lw=0.9,
        ls=(0, (4, 1.5)),
        label="grade (right)",
    )
    ax2.axhline(0, color="#999", lw=0.6)
    ax2.set_ylabel("grade [%]")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", framealpha=0.9)
    up, down = e.ascent_m / u.m_per_elevation, e.descent_m / u.m_per_elevation
    ax.set_title(f"ascent {up:.0f} {u.elevation}, descent {down:.0f} {u.elevation}")
    return fig


def velocity_chart(plan: PlanLike, u: Units, size: str) -> Figure:
    doc = as_document(plan)
    v = doc.velocity
    fig = _figure(size)
    ax = fig.add_subplot()
    t_min = np.asarray(v.time_s, dtype=float) / 60
    ax.plot(
        t_min,
        np.asarray(v.speed_mps, dtype=float) / u.mps_per_speed,
        color=COLORS[0],
        lw=1.0,
        label="predicted",
    )
    eco = doc.eco.velocity if doc.eco is not None else None  # the plan's eco velocity
    if eco is not None and eco.time_s and eco.speed_mps:
        ax.plot(
            np.asarray(eco.time_s, dtype=float) / 60,
            np.asarray(eco.speed_mps, dtype=float) / u.mps_per_speed,
            color=COLORS[2],
            lw=1.0,
            ls=(0, (5, 2)),
            label="eco",
        )
    ax.set_xlabel("time [min]")
    ax.set_ylabel(f"speed [{u.speed}]")
    ax.set_ylim(bottom=0)
    ax.set_title(f"{v.duration_s / 60:.1f} min, {u.distance_of(v.distance_m):.2f} {u.distance}")
    ax.legend(loc="upper right", framealpha=0.9)
    return fig


def identical_soc(strategies: Mapping[str, PlanStrategy]) -> dict[str, str]:
    """Strategy -> the earlier strategy whose SOC trace it follows within :data:`SAME_SOC`
    (``strategies``: a plan's, :attr:`PlanDocument.strategies`)."""
    same: dict[str, str] = {}
    seen: list[tuple[str, np.ndarray]] = []
    for name, s in strategies.items():
        soc = np.asarray([] if s.soc_trace is None else s.soc_trace.soc, dtype=float)
        for other, osoc in seen:
            if (
                osoc.shape == soc.shape
                and soc.size
                and float(np.max(np.abs(osoc - soc))) < SAME_SOC
            ):
                same[name] = same.get(other, other)
                break
        seen.append((name, soc))
    return same


def soc_chart(plan: PlanLike, u: Units, size: str) -> Figure:
    strategies = as_document(plan).strategies
    fig = _figure(size)
    ax = fig.add_subplot()
    same = identical_soc(strategies)
    ref_drawn = False
    n = len(strategies)
    for i, (name, s) in enumerate(strategies.items()):
        tr = s.soc_trace
        if tr is None:
            continue
        d = np.asarray(tr.distance_m, dtype=float) / u.m_per_distance
        if not ref_drawn and tr.soc_ref:
            ax.plot(
                d,
                np.asarray(tr.soc_ref, dtype=float),
                color="#888",
                lw=4,
                alpha=0.45,
                label="SOC_ref (linear in distance)",
                zorder=1,
            )
            ref_drawn = True
        label = f"{name} (same as {same[name]})" if name in same else name
        step = max(len(d) // 6, 1)
        every = (step * i // max(n, 1), step)  # staggered markers: coinciding lines still show each
        ax.plot(
            d,
            np.asarray(tr.soc, dtype=float),
            color=COLORS[i % len(COLORS)],
            lw=1.5,
            ls=LINESTYLES[i % len(LINESTYLES)],
            marker=MARKERS[i % len(MARKERS)],
            markevery=every,
            ms=6,
            label=label,
            zorder=2 + i,
        )
    ax.set_xlabel(f"distance [{u.distance}]")
    ax.set_ylabel("SOC [-]")
    ax.legend(
        loc="lower left", framealpha=0.9
    )  # SOC falls from the upper left: this corner stays clear
    return fig


def co2_chart(plan: PlanLike, u: Units, size: str) -> Figure:
    doc = as_document(plan)
    fig = _figure(size)
    ax = fig.add_subplot()
    names = list(doc.strategies)
    dist = max(u.distance_of(doc.trip.distance_m), 1e-9)
    fuel = [(doc.strategies[n].fuel_co2_g or 0.0) / dist for n in names]
    grid = [(doc.strategies[n].grid_co2_g or 0.0) / dist for n in names]
    x = np.arange(len(names))
    ax.bar(x, fuel, color="#7f7f7f", label="fuel (tailpipe)")
    # the grid term's meaning follows the plan's CO2 basis (thesis 3.3 by default)
    wall = doc.co2 is not None and doc.co2.basis == "wall"
    grid_label = "grid (recharge at the wall)" if wall else "battery energy spent (grid intensity)"
    ax.bar(x, grid, bottom=fuel, color="#2ca02c", label=grid_label)
    for i in range(len(names)):
        ax.text(i, fuel[i] + grid[i], f"{fuel[i] + grid[i]:.0f}", ha="center", va="bottom")
    ax.set_xticks(x, names, rotation=20 if size == "narrow" and len(names) > 3 else 0)
    ax.set_ylabel(f"CO2 [{u.co2_rate}]")
    top = max([f + g for f, g in zip(fuel, grid, strict=True)] + [1.0])
    ax.set_ylim(0, top * 1.3)
    ax.legend(loc="upper right", framealpha=0.9, ncols=2 if size == "wide" else 1)
    return fig


def eco_chart(plan: PlanLike, u: Units, size: str) -> Figure:
    """Predicted and eco speed against distance, with the posted limit and the stops (the eco
    velocity of the plan, when it has one)."""
    eco = as_document(plan).eco
    fig = _figure(size, None if eco is not None else (FIGSIZE[size][0], 1.5))
    ax = fig.add_subplot()
    if eco is None:
        ax.set_axis_off()
        ax.text(
            0.5,
            0.5,
            "No eco velocity in this plan (plan with eco_velocity)",
            ha="center",
            va="center",
            transform=ax.transAxes,
        )
        return fig
    ch = eco.chart

    def dist(xs: Any) -> np.ndarray:
        return np.asarray(xs, dtype=float) / u.m_per_distance

    def speed(xs: Any) -> np.ndarray:
        return np.asarray(xs, dtype=float) / u.mps_per_speed

    ax.step(
        dist(ch.speed_limit.distance_m),
        speed(ch.speed_limit.speed_mps),
        where="post",
        color="#999",
        lw=1.0,
        label="speed limit",
    )
    ax.plot(
        dist(ch.predicted.distance_m),
        speed(ch.predicted.speed_mps),
        color=COLORS[0],
        lw=1.0,
        label=f"predicted ({eco.predicted_time_s / 60:.1f} min)",
    )
    ax.plot(
        dist(ch.eco.distance_m),
        speed(ch.eco.speed_mps),
        color=COLORS[2],
        lw=1.3,
        ls=(0, (5, 1.5)),
        label=f"eco ({eco.eco_time_s / 60:.1f} min)",
    )
    if ch.stop_distance_m:
        ax.plot(
            dist(ch.stop_distance_m),
            np.zeros(len(ch.stop_distance_m)),
            "v",
            color=COLORS[1],
            ms=6,
            label="stop",
            clip_on=False,
        )
    ax.set_xlabel(f"distance [{u.distance}]")
    ax.set_ylabel(f"speed [{u.speed}]")
    ax.set_ylim(bottom=0)
    saved = ", ".join(
        f"{n} {v.percent:.1f} %" for n, v in eco.co2_saved.items() if v.percent is not None
    )
    sep = "\n" if size == "narrow" else "; "
    laps = ch.laps
    lap = f"{sep}round trip 1 of {laps} (the others repeat its road)" if laps > 1 else ""
    if laps > 1 and ch.lap_m:
        ax.set_xlim(0, float(dist(ch.lap_m)))
    ax.set_title(
        f"time slack {eco.time_slack:g}" + (f"{sep}CO2 saved: {saved}" if saved else "") + lap
    )
    fig.legend(
        loc="outside lower center", ncols=4 if size == "wide" else 2, frameon=False
    )  # off the lines
    return fig


#: The energy chart's segments: (audit term, label, colour); each is >= 0 (a sink).
ENERGY_SEGMENTS = (
    ("aero", "aero drag", "#1f77b4"),
    ("rolling", "rolling", "#aec7e8"),
    ("grade_up", "climbing", "#8c564b"),
    ("friction_brakes", "friction brakes", "#d62728"),
    ("engine_drag", "engine drag (BAS regen)", "#ff9896"),
    ("driveline", "driveline", "#9467bd"),
    ("motor", "rear motor", "#2ca02c"),
    ("starter_alternator", "starter-alt.", "#98df8a"),
    ("battery_i2r", "battery I²R", "#17becf"),
    ("engine", "engine (fuel - work)", "#7f7f7f"),
    ("accessories", "accessories", "#ff7f0e"),
)


def energy_chart(plan: PlanLike, u: Units, size: str) -> Figure:
    """Where each strategy's energy went (:mod:`simcore.audit`): one horizontal stacked bar
    per strategy, the sinks in Wh per distance unit; the sources (fuel, battery, descents and
    the kinetic energy returned) are written beside each bar."""
    doc = as_document(plan)
    fig = _figure(size, (FIGSIZE[size][0], FIGSIZE[size][1] + (0.6 if size == "narrow" else 0.0)))
    ax = fig.add_subplot()
    # the audit's terms are generated fields (simcore.audit.TERMS): read by name
    audits: dict[str, Any] = {
        n: s.energy_audit.kwh for n, s in doc.strategies.items() if s.energy_audit
    }
    names = list(audits)
    if not names:
        ax.text(0.5, 0.5, "no energy audit in this plan", ha="center", va="center")
        ax.set_axis_off()
        return fig
    dist = max(u.distance_of(doc.trip.distance_m), 1e-9)
    y = np.arange(len(names))[::-1]
    left = np.zeros(len(names))
    for term, label, color in ENERGY_SEGMENTS:
        wh = np.array([getattr(audits[n], term) * 1000.0 / dist for n in names])
        wh = np.maximum(wh, 0.0)
        if not np.any(wh > 0):
            continue
        ax.barh(y, wh, left=left, color=color, label=label, height=0.6)
        left += wh
    for i, n in enumerate(names):
        k = audits[n]
        fuel, batt = k.fuel * 1000.0 / dist, k.battery * 1000.0 / dist
        # what the sinks draw on besides fuel and battery: descents and kinetic energy given back
        back = -(k.grade_down + min(k.kinetic, 0.0)) * 1000.0 / dist
        ax.text(
            left[i],
            y[i],
            f" fuel {fuel:.0f} + battery {batt:.0f}"
            + (f" + descents {back:.0f}" if back > 0.5 else ""),
            va="center",
            ha="left",
        )
    ax.set_yticks(y, names)
    ax.set_xlabel(f"energy [Wh/{u.distance}]")
    ax.set_xlim(0, max(left.max(), 1.0) * (1.45 if size == "wide" else 1.9))
    fig.legend(loc="outside lower center", ncols=4 if size == "wide" else 2, framealpha=0.9)
    return fig


def chart_svg(plan: PlanLike, name: str, u: Units, size: str, region: Region | None = None) -> str:
    """One chart as an ``<svg>`` element (no XML prolog)."""
    import matplotlib

    plan = as_document(plan)
    with matplotlib.rc_context(_rc(size)):
        if name == "route":
            fig = route_chart(plan, u, size, region)
        else:
            fig = {
                "elevation": elevation_chart,
                "velocity": velocity_chart,
                "soc": soc_chart,
                "co2": co2_chart,
                "energy": energy_chart,
                "eco": eco_chart,
            }[name](plan, u, size)
    return render(fig, size, prefix=f"{name}-{size}-")
