"""The report of ``phev-planner reproduce``: ``REPRODUCTION.md``, the studies beside the thesis.

The document is the jinja2 template ``research/templates/reproduction.md.j2``; each of its
sections takes its numbers from one function here (``_intro``, ``_headline``, ...: the tables
and the figures of a study), and the sentences that depend on the results from
:mod:`research.report_prose`. Inputs: the studies' analyses
(:func:`research.studies.analyse_all`), the run's metadata and the figures of
:mod:`research.figures`.

Sections beyond the thesis's studies are Markdown from a function of the report's inputs,
listed in :data:`SECTIONS` (one line each, in the order they appear, before "How to rerun").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from research.decompose import decomposition_section
from research.report_prose import (
    bases_section,
    battery_sentence,
    cd_sentence,
    gain_sentence,
    horizon_sentence,
    noise_sentence,
    report_facts,
    traces_sentence,
)
from research.report_tables import fig, md_table

TEMPLATES = Path(__file__).with_name("templates")


@dataclass(frozen=True)
class ReportInputs:
    """What every section reads: the analyses on the thesis's basis (``an``) and on the wall
    basis (``wall``), the run's metadata, the facts the prose quotes
    (:func:`research.report_prose.report_facts`), the figures' folder relative to the report
    and the per-run data files."""

    an: dict[str, Any]
    wall: dict[str, Any]
    meta: dict[str, Any]
    fx: dict[str, Any]
    figs_rel: str
    data_paths: dict[str, Path]


# --------------------------------------------------------------------- sections after the studies


def _bases(inp: ReportInputs) -> str | None:
    return bases_section(inp.an, inp.wall, inp.fx)


def _eco(inp: ReportInputs) -> str | None:
    if not inp.an.get("eco"):
        return None
    from research.eco import eco_section

    return eco_section(inp.an["eco"])


def _robustness(inp: ReportInputs) -> str | None:
    if not inp.an.get("robustness"):
        return None
    from research.robustness import robustness_section

    return robustness_section(inp.an["robustness"])


#: The sections after "Beyond the thesis", in order: each returns its Markdown (ending in a
#: blank line), or None to leave itself out. A new section is one line here.
SECTIONS: list[Callable[[ReportInputs], str | None]] = [
    _bases,
    _eco,
    _robustness,  # issue #24: robustness to prediction error (research/robustness.py)
]


# --------------------------------------------------------------------- the document


def write_report(
    an: dict[str, Any],
    meta: dict[str, Any],
    figures: list[Path],
    figs_rel: str,
    data_paths: dict[str, Path],
    *,
    facts: dict[str, Any] | None = None,
) -> str:
    """``REPRODUCTION.md``'s text; ``facts`` are :func:`report_facts` (computed when None)."""
    from research.studies import THESIS

    inp = ReportInputs(
        an=an,
        wall=an.get("wall") or {},
        meta=meta,
        fx=report_facts() if facts is None else facts,
        figs_rel=figs_rel,
        data_paths=data_paths,
    )
    rf = meta["route_facts"]
    return _template().render(
        meta=meta,
        fx=inp.fx,
        thesis=THESIS,
        r315=_route_315(rf),
        rh=_route_hilly(rf),
        intro=_intro(inp),
        headline=_headline(inp),
        battery=_battery_size(inp),
        gain=_gain_sweep(inp),
        horizon=_horizon_sweep(inp),
        cd=_charge_depletion(inp),
        beyond=_beyond(inp),
        sections=[s for s in (section(inp) for section in SECTIONS) if s is not None],
    )


@cache
def _template() -> Any:
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=False,  # Markdown, not HTML
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters["fmt"] = format
    env.filters["para"] = _para
    return env.get_template("reproduction.md.j2")


def _para(text: str) -> str:
    """One paragraph: the template's lines joined with spaces, ending in a newline."""
    return " ".join(line.strip() for line in text.strip().splitlines()) + "\n"


def _route_315(rf: dict[str, Any]) -> dict[str, Any]:
    from research.studies import ROUTE_315

    return rf[ROUTE_315]


def _route_hilly(rf: dict[str, Any]) -> dict[str, Any]:
    from research.studies import ROUTE_HILLY

    return rf[ROUTE_HILLY]


# --------------------------------------------------------------------- the thesis's studies


def _intro(inp: ReportInputs) -> dict[str, Any]:
    meta, fx = inp.meta, inp.fx
    csv = inp.data_paths["csv"]
    r315, rh = _route_315(meta["route_facts"]), _route_hilly(meta["route_facts"])
    return {
        "mode": "quick (coarse grids, CI)" if meta["quick"] else "full",
        "failures": (
            " Failures: " + "; ".join(map(str, meta["failures"])) if meta["failures"] else ""
        ),
        "csv_rel": f"{csv.parent.name}/{csv.name}",
        "thesis_one_way_mi": fx["trip_mi"] / (2 * fx["rt"]),
        "our_rt_mi": fx["rt"] * 2 * r315["one_way_mi"],
        "max_grade_pct": 100 * rh["max_grade"],
    }


def table_5_1(hs: dict[str, Any], hs_wall: dict[str, Any] | None = None) -> str:
    """Table 5.1 of the thesis beside ours for each trip length of the horizon sweep, and the
    same runs on the wall basis (``hs_wall``) beside them."""
    from research.studies import THESIS

    hs_wall = hs_wall or {}
    head = ["T [s]", "thesis [g/mi]", "thesis Δ"]
    for h in hs.values():
        head += [f"ours, {h['label']} [g/mi]", "Δ"]
    for h in hs_wall.values():
        head += [f"wall basis, {h['label']} [g/mi]"]
    rows = []
    for t in sorted(THESIS["table_5_1_g_per_mi"]):
        row: list[Any] = [
            t,
            THESIS["table_5_1_g_per_mi"][t],
            f"{THESIS['table_5_1_improvement_pct'][t]:+.1f} %",
        ]
        for h in hs.values():
            r = next((x for x in h["table"] if int(x["horizon_s"]) == t), None)
            row += [
                r["co2_g_per_mi"] if r else None,
                f"{r['improvement_pct']:+.1f} %" if r else None,
            ]
        for h in hs_wall.values():
            r = next((x for x in h["table"] if int(x["horizon_s"]) == t), None)
            row += [r["co2_g_per_mi"] if r else None]
        rows.append(row)
    return md_table(head, rows)


def _wall_packs(inp: ReportInputs) -> dict[float, dict[str, Any]]:
    """The wall basis's CO2-objective battery-size rows by pack."""
    return {
        r["pack_kwh"]: r
        for r in (inp.wall.get("battery_size") or {}).get("table", [])
        if r["objective_grid_co2_g_per_kwh"] > 0
    }


def _linearity_table(inp: ReportInputs) -> str:
    """|r| and final SOC by pack and objective, and the wall basis's CO2-objective final SOC."""
    bs = inp.an["battery_size"]["table"]
    bs_wall = _wall_packs(inp)
    packs = sorted({r["pack_kwh"] for r in bs})
    objs = sorted({r["objective_grid_co2_g_per_kwh"] for r in bs}, reverse=True)
    rows = []
    for e in packs:
        row = [e]
        for g in objs:
            r = next(
                (x for x in bs if x["pack_kwh"] == e and x["objective_grid_co2_g_per_kwh"] == g),
                None,
            )
            row += [f"{r['abs_r']:.4f}" if r else None, r["soc_final"] if r else None]
        row += [bs_wall[e]["soc_final"] if e in bs_wall else None]
        rows.append(row)
    head = ["pack [kWh]"]
    for g in objs:
        lab = "CO2 objective" if g > 0 else "fuel objective"
        head += [f"|r|, {lab}", f"final SOC, {lab}"]
    head += ["final SOC, CO2 objective, wall basis"]
    return md_table(head, rows)


def _headline(inp: ReportInputs) -> dict[str, Any]:
    from research.studies import THESIS

    gs = inp.an["gain_sweep"]
    gains = [
        [
            c.upper(),
            f"> {THESIS['kp_threshold'][c]:g}",
            gs[c]["kp_knee"],
            gs[c]["kp_threshold"],
            gs[c]["kp_least_co2"],
        ]
        for c in gs
        if gs[c].get("kp")
    ]
    return {
        "table_5_1": table_5_1(inp.an["horizon_sweep"], inp.wall.get("horizon_sweep") or {}),
        "linearity": _linearity_table(inp),
        "knee_pct": 100 * inp.fx["knee_share"],
        "gains": md_table(
            ["cycle", "thesis", "ours: knee", "ours: flat", "ours: least CO2"], gains
        ),
    }


def _battery_size(inp: ReportInputs) -> dict[str, Any]:
    fx, bs = inp.fx, inp.an["battery_size"]["table"]
    rows = [
        [
            r["pack_kwh"],
            "CO2" if r["objective_grid_co2_g_per_kwh"] > 0 else "fuel",
            f"{r['abs_r']:.4f}",
            f"{r['r2']:.4f}",
            r["max_dev"],
            r["soc_final"],
            r["fuel_g"],
            r["co2_default_grid_g_per_mi"],
        ]
        for r in bs
    ]
    head = [
        "pack [kWh]",
        "objective",
        "|r|",
        "r²",
        "max dev from line",
        "final SOC",
        "fuel [g]",
        f"CO2 at {fx['grid_g_per_kwh']:g} g/kWh [g/mi]",
    ]
    fuel_rows = [r for r in bs if r["objective_grid_co2_g_per_kwh"] == 0]
    co2_rows = [r for r in bs if r["objective_grid_co2_g_per_kwh"] > 0]
    return {
        "soc_points": fx["dp_soc_points"][inp.meta["quick"]],
        "control_step_kw": fx["dp_control_step_w"] / 1000,
        "distance_mi": float(bs[0]["distance_mi"]) if bs else float("nan"),
        "table": md_table(head, rows),
        "fig_soc": fig(inp.figs_rel, "fig4_5_battery_size_soc", "optimal SOC by pack"),
        "fig_linearity": fig(inp.figs_rel, "fig4_3_battery_size_linearity", "linearity by pack"),
        "against": battery_sentence(fuel_rows, co2_rows, list(_wall_packs(inp).values()), fx),
    }


def _gain_sweep(inp: ReportInputs) -> dict[str, Any]:
    gs = inp.an["gain_sweep"]
    cycles = " and ".join(
        f"{c.upper()} x {n} ({gs[c]['distance_mi']:.1f} mi)"
        for c, n in inp.fx["gain_cycles"].items()
        if c in gs
    )
    tables = []
    for c, g in gs.items():
        if not g.get("kp"):
            continue
        rows = [
            [k, m, co, sf]
            for k, m, co, sf in zip(
                g["kp"], g["mse"], g["co2_g_per_mi"], g["soc_final"], strict=True
            )
        ]
        tables.append(
            (
                c.upper(),
                g["distance_mi"],
                md_table(["kp", "SOC MSE", "CO2 [g/mi]", "final SOC"], rows),
            )
        )
    figs = inp.figs_rel
    return {
        "cycles": cycles,
        "tables": tables,
        "fig_soc": fig(figs, "fig4_12_14_gain_sweep_soc", "SOC by gain"),
        "fig_eqf": fig(figs, "fig4_13_15_gain_sweep_eqf", "equivalence factor by gain"),
        "fig_mse": fig(figs, "fig4_16_17_gain_sweep_mse", "MSE by gain"),
        "against": gain_sentence(gs, inp.fx, inp.wall.get("gain_sweep") or {}),
    }


_HORIZON_HEAD = [
    "T [s]",
    "CO2 [g/mi]",
    "Δ vs T=0 [%]",
    "thesis [g/mi]",
    "thesis Δ [%]",
    "fuel [g]",
    "grid [kWh]",
    "final SOC",
    "SOC MSE",
    "wall basis [g/mi]",
]


def _horizon_sweep(inp: ReportInputs) -> dict[str, Any]:
    hs, hs_wall = inp.an["horizon_sweep"], inp.wall.get("horizon_sweep") or {}
    trips = []
    for key, h in hs.items():
        hw = {int(x["horizon_s"]): x for x in (hs_wall.get(key) or {}).get("table", [])}
        rows = [
            [
                r["horizon_s"],
                r["co2_g_per_mi"],
                r["improvement_pct"],
                r["thesis_g_per_mi"],
                r["thesis_improvement_pct"],
                r["fuel_g"],
                r["grid_energy_kwh"],
                r["soc_final"],
                r["soc_ref_mse"],
                hw[int(r["horizon_s"])]["co2_g_per_mi"] if int(r["horizon_s"]) in hw else None,
            ]
            for r in h["table"]
        ]
        trips.append(
            {
                "label": h["label"],
                "distance_mi": h["distance_mi"],
                "least_mse_s": h["horizon_least_mse_s"],
                "table": md_table(_HORIZON_HEAD, rows),
            }
        )
    figs = inp.figs_rel
    return {
        "trips": trips,
        "fig_soc": fig(figs, "fig4_18_horizon_soc", "SOC error by horizon"),
        "fig_mse": fig(figs, "fig4_19_horizon_mse", "MSE by horizon"),
        "fig_co2": fig(figs, "fig4_20_horizon_co2", "CO2 by horizon"),
        "against": horizon_sentence(hs, inp.an["cd_comparison"], inp.fx),
    }


_CD_HEAD = [
    "strategy",
    "CO2 [g/mi]",
    "saving vs EV/CS [%]",
    "of it, power split [pp]",
    "of it, engine starts [pp]",
    "saving, free starts [%]",
    "thesis saving (no grade) [%]",
    "starts",
    "starts (free)",
    "fuel [g]",
    "grid [kWh]",
    "final SOC",
    "wall basis CO2 [g/mi]",
    "wall basis final SOC",
]


def _charge_depletion(inp: ReportInputs) -> dict[str, Any]:
    from research.studies import CD_CASES

    cd, cd_wall = inp.an["cd_comparison"], inp.wall.get("cd_comparison") or {}
    tables = []
    for case, c in cd.items():
        cw = {r["strategy"]: r for r in (cd_wall.get(case) or {}).get("table", [])}
        rows = [
            [
                r["strategy"],
                r["co2_g_per_mi"],
                r["improvement_vs_ev_cs_pct"],
                r.get("improvement_power_split_pp"),
                r.get("improvement_starts_pp"),
                r.get("improvement_free_starts_pct"),
                r["thesis_improvement_pct"],
                r.get("engine_starts"),
                r.get("engine_starts_free"),
                r["fuel_g"],
                r["grid_energy_kwh"],
                r["soc_final"],
                cw[r["strategy"]]["co2_g_per_mi"] if r["strategy"] in cw else None,
                cw[r["strategy"]]["soc_final"] if r["strategy"] in cw else None,
            ]
            for r in c["table"]
        ]
        tables.append((case, c["distance_mi"], md_table(_CD_HEAD, rows)))
    rh = _route_hilly(inp.meta["route_facts"])
    return {
        "horizons": " and ".join(f"{t:g}" for t in inp.fx["cd_horizons_s"]),
        "cases": "; ".join(
            f"`{k}` = {v['cycle'].replace('route:', '')}, grade {'on' if v['use_grade'] else 'off'}"
            for k, v in CD_CASES.items()
        ),
        "tables": tables,
        "fig_soc": fig(inp.figs_rel, "fig4_21_cd_soc", "charge-depletion profiles"),
        "fig_co2": fig(inp.figs_rel, "fig4_22_23_cd_co2", "CO2 by strategy"),
        "against": cd_sentence(cd, inp.fx, rh),
        # issue #23 item 8: each saving decomposed (research/decompose.py)
        "decomposition": (
            ("\n" + dec.rstrip("\n") + "\n") if (dec := decomposition_section(inp.an)) else ""
        ),
    }


def _beyond(inp: ReportInputs) -> dict[str, Any]:
    nz, trs = inp.an["noise"], inp.an["traces"]
    noise_tables = []
    for h, table in nz["by_horizon"].items():
        rows = [
            [
                r["noise_std_mps"],
                r["n"],
                r["co2_mean_g_per_mi"],
                r["co2_std_g_per_mi"],
                r["co2_min_g_per_mi"],
                r["co2_max_g_per_mi"],
                r["mse_mean"],
            ]
            for r in table
        ]
        head = ["σ [m/s]", "seeds", "CO2 mean [g/mi]", "std", "min", "max", "SOC MSE mean"]
        noise_tables.append((h, md_table(head, rows)))
    labels = list(next(iter(trs.values()))["co2_g_per_mi"]) if trs else []
    rows = [
        [n.replace("trace:", ""), t["distance_mi"], *[t["co2_g_per_mi"].get(lab) for lab in labels]]
        for n, t in trs.items()
    ]
    figs = inp.figs_rel
    return {
        "noise_tables": noise_tables,
        "aecms_g_per_mi": nz.get("aecms_g_per_mi"),
        "fig_noise": fig(figs, "fig_beyond_prediction_error", "CO2 against prediction error"),
        "noise_sentence": noise_sentence(nz),
        "traces_table": md_table(
            ["trace", "distance [mi]", *[f"{lab} [g/mi]" for lab in labels]], rows
        ),
        "fig_traces": fig(figs, "fig_beyond_recorded_traces", "strategies on recorded traces"),
        "traces_sentence": traces_sentence(trs),
    }
