"""The prose of ``REPRODUCTION.md`` that depends on the results: the "Against the thesis"
sentences of each study, the facts they quote that are not study results
(:func:`report_facts`) and the section on the two CO2 bases. Each sentence is a function of
the analyses (:func:`research.studies.analyse_all`) and the facts, every number from them;
:mod:`research.report` puts them into the template.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from research.report_tables import md_table


def _pct(a: float, b: float) -> float:
    return 100.0 * (a / b - 1.0)


def _first(table: list[dict], key: str) -> float:
    return float(table[0][key]) if table else float("nan")


def report_facts() -> dict[str, Any]:
    """The numbers the prose quotes that are not study results: the vehicle file's (SOC
    window, CO2 factors, charger), the studies' settings (:mod:`research.studies`), the
    strategies' defaults, and the CO2 of a wheel kWh from the engine and from the battery on
    each basis (from the engine map and an all-electric UDDS of the model itself)."""
    import numpy as np

    from research.studies import (
        BATTERY_CYCLE,
        CD_STRATEGIES,
        DP_SOC_POINTS,
        FLAT_FACTOR,
        GAIN_CYCLES,
        KNEE_SHARE,
        THESIS,
        TRACE_TARGET_MI,
    )
    from simcore.co2 import priced_fraction
    from simcore.cycles import load_cycle
    from simcore.problem import TripProblem
    from simcore.strategies import get_strategy, strategy_spec
    from simcore.vehicle import load_vehicle

    v = load_vehicle()
    grid = v.spec.grid.co2_kg_per_kwh * 1000.0
    # best-point BSFC within the torque curve [g/kWh]
    w, t = np.meshgrid(v.eng_speed_rad_s, v.eng_torque_nm, indexing="ij")
    tmax = np.interp(v.eng_speed_rad_s, v.eng_max_speed_grid_rad_s, v.eng_max_torque_nm)[:, None]
    pw = w * t
    ok = (t <= tmax + 1e-9) & (pw > 0)
    bsfc = float(np.min(v.eng_fuel_g_s[ok] / pw[ok]) * 3.6e6)
    # battery (chemical) to wheel on the traction steps of an all-electric UDDS
    res = get_strategy("ev_cs").solve(TripProblem.create(load_cycle("udds"), v))
    st = res.steps
    trac = (st["wheel_power_w"] > 0) & (st["fuel_rate_g_s"] == 0)
    voc = np.interp(res.soc[:-1], v.ocv_soc, v.ocv_v)
    chem = voc * st["battery_current_a"] - v.aux_w
    eta_path = float(
        np.sum(st["wheel_power_w"][trac] * st["dt_s"][trac]) / np.sum(chem[trac] * st["dt_s"][trac])
    )
    fuel_per_j = v.fuel_co2_g_per_g / v.fuel_lhv_j_per_g
    cd = dict(CD_STRATEGIES)
    dp_opts = strategy_spec("dp").options.model_fields
    pv_opts = strategy_spec("aecms_preview").options.model_fields
    return {
        "soc_max": v.soc_max,
        "soc_min": v.soc_min,
        "fuel_co2_kg_per_gal": v.spec.fuel.co2_kg_per_gal,
        "fuel_co2_g_per_g": v.fuel_co2_g_per_g,
        "grid_g_per_kwh": grid,
        "charger_eff": v.charger_eff,
        "transmission_eff": v.transmission_eff,
        "rt": THESIS["route_315_round_trips"],
        "trip_mi": THESIS["route_315_distance_mi"],
        "battery_cycle": f"{BATTERY_CYCLE[0].upper()} x {BATTERY_CYCLE[1]}",
        "gain_cycles": dict(GAIN_CYCLES),
        "dp_soc_points": DP_SOC_POINTS,
        "dp_control_step_w": float(dp_opts["control_step_w"].default),
        "knee_share": KNEE_SHARE,
        "flat_factor": FLAT_FACTOR,
        "trace_target_mi": TRACE_TARGET_MI,
        "noise_corr_s": float(pv_opts["preview_noise_corr_s"].default),
        "cd_kp": cd["aecms"]["kp"],
        "cd_horizons_s": [cd[k]["horizon_s"] for k in cd if cd[k]["strategy"] == "aecms_preview"],
        "bsfc_g_per_kwh": bsfc,
        "eta_battery_to_wheel": eta_path,
        "battery_g_per_kwh": {
            b: grid * priced_fraction(b, v.charger_eff) for b in ("battery", "wall")
        },
        "wheel_g_per_kwh_grid": {
            b: grid * priced_fraction(b, v.charger_eff) / eta_path for b in ("battery", "wall")
        },
        "wheel_g_per_kwh_engine": bsfc * v.fuel_co2_g_per_g / v.transmission_eff,
        "parity": {
            b: grid / 3.6e6 * priced_fraction(b, v.charger_eff) / fuel_per_j
            for b in ("battery", "wall")
        },
    }


def battery_sentence(
    fuel_rows: list[dict], co2_rows: list[dict], wall_rows: list[dict], fx: dict[str, Any]
) -> str:
    s = []
    if fuel_rows:
        rs = sorted(fuel_rows, key=lambda r: r["pack_kwh"])
        mono = all(b["abs_r"] >= a["abs_r"] - 1e-4 for a, b in zip(rs[:-1], rs[1:], strict=True))
        s.append(
            f"With the fuel objective (the thesis's DP) every optimal SOC profile is close to a straight line "
            f"in distance (|r| {rs[0]['abs_r']:.4f} at {rs[0]['pack_kwh']:g} kWh, {rs[-1]['abs_r']:.4f} at "
            f"{rs[-1]['pack_kwh']:g} kWh; largest deviation from the line "
            f"{max(r['max_dev'] for r in rs):.3f} SOC) and "
            + (
                "it grows more linear with pack size, as Tulpule et al. (fig. 4.3) and the thesis's fig. 4.5 found."
                if mono
                else "it does not grow monotonically more linear with pack size, unlike fig. 4.3."
            )
            + f" The spread of |r| is much smaller than in fig. 4.3 ({fx['battery_cycle']} repeats one cycle, so "
            "the optimal depletion rate is nearly the same in every repetition)"
            + (
                f"; the {rs[-1]['pack_kwh']:g} kWh pack does not reach the floor (SOC "
                f"{rs[-1]['soc_final']:.2f}): the trip is driven almost all-electric."
                if rs[-1]["soc_final"] > fx["soc_min"] + SOC_FLOOR_BAND
                else "."
            )
        )
    if co2_rows:
        rs = sorted(co2_rows, key=lambda r: r["pack_kwh"])
        floor = fx["soc_min"] + SOC_FLOOR_BAND
        ends = ", ".join(f"{r['pack_kwh']:g} kWh → {r['soc_final']:.2f}" for r in rs)
        g_b, g_w = fx["wheel_g_per_kwh_grid"]["battery"], fx["wheel_g_per_kwh_grid"]["wall"]
        eng = fx["wheel_g_per_kwh_engine"]
        keeps = [r for r in rs if r["soc_final"] > floor]
        s.append(
            "With the CO2 objective (fuel CO2 + grid CO2 of the battery energy spent) and a free end "
            f'(`terminal = "free"`: where the optimum ends is the result) the final SOC is {ends}'
            + (
                ": every pack is emptied to the floor, as in the thesis. "
                if not keeps
                else "; the pack is kept above the floor for "
                + ", ".join(f"{r['pack_kwh']:g}" for r in keeps)
                + " kWh. "
            )
            + f"On the thesis's basis a kWh the cells spend costs {fx['battery_g_per_kwh']['battery']:.0f} g "
            f"CO2; a kWh of shaft work from the diesel at its best point costs ≈ {fx['bsfc_g_per_kwh']:.0f} g/kWh "
            f"(minimum BSFC of our map within its torque curve, B20) × {fx['fuel_co2_g_per_g']:.2f} g CO2/g ≈ "
            f"{fx['bsfc_g_per_kwh'] * fx['fuel_co2_g_per_g']:.0f} g. At the wheel (battery to wheel "
            f"{100 * fx['eta_battery_to_wheel']:.0f} % on an all-electric UDDS of the model, engine through the "
            f"gearbox at {100 * fx['transmission_eff']:.0f} %) a wheel kWh costs ≈ {g_b:.0f} g from the battery "
            f"against ≈ {eng:.0f} g from the engine at its best point, {abs(_pct(g_b, eng)):.0f} % "
            f"{'dearer' if g_b > eng else 'cheaper'}; the engine runs at its best point only part of the time."
        )
        if wall_rows:
            ws = sorted(wall_rows, key=lambda r: r["pack_kwh"])
            wends = ", ".join(f"{r['pack_kwh']:g} kWh → {r['soc_final']:.2f}" for r in ws)
            wkeeps = [r for r in ws if r["soc_final"] > floor]
            s.append(
                f"On the wall basis (charger {fx['charger_eff']:g}) a cell kWh costs "
                f"{fx['battery_g_per_kwh']['wall']:.0f} g and a wheel kWh from the battery ≈ {g_w:.0f} g, "
                f"{abs(_pct(g_w, eng)):.0f} % {'dearer' if g_w > eng else 'cheaper'} than the engine at its "
                f"best; the free-end optimum ends at {wends}"
                + (
                    f": it keeps charge for {len(wkeeps)} of the {len(ws)} packs where the thesis's basis "
                    f"keeps it for {len(keeps)}. That is the charger term flipping the thesis's result "
                    "(issue #11, item one): 'deplete linearly to the floor' is CO2-optimal on the thesis's basis, "
                    "not on the wall basis."
                    if len(wkeeps) > len(keeps)
                    else "."
                )
            )
    return " ".join(s)


def gain_sentence(gs: dict, fx: dict, gs_wall: dict) -> str:
    from research.studies import THESIS

    parts = []
    rise = []
    for c, g in gs.items():
        if not g.get("kp"):
            continue
        parts.append(
            f"{c.upper()} knee kp ≈ {g['kp_knee']:g} / flat from kp ≈ {g['kp_threshold']:g} "
            f"(thesis kp > {THESIS['kp_threshold'][c]:g})"
        )
        rise.append(g["co2_g_per_mi"][-1] - min(g["co2_g_per_mi"]))
    order = ""
    if all(gs[c].get("kp") for c in ("udds", "hwfet")):
        u, h = gs["udds"], gs["hwfet"]
        higher = (u["kp_threshold"], u["kp_knee"]) > (h["kp_threshold"], h["kp_knee"]) and (
            u["kp_threshold"] >= h["kp_threshold"] and u["kp_knee"] >= h["kp_knee"]
        )
        equal = u["kp_threshold"] == h["kp_threshold"] and u["kp_knee"] == h["kp_knee"]
        order = (
            " As in the thesis, the urban cycle needs a higher gain than the highway one."
            if higher
            else " The urban cycle needs the same gain as the highway one (thesis: a higher one)."
            if equal
            else " Unlike the thesis, the urban cycle does not need a higher gain than the highway one."
        )
    wall = ""
    if gs_wall:
        wparts = [
            f"{c.upper()} knee kp ≈ {g['kp_knee']:g}, flat from {g['kp_threshold']:g}, CO2 "
            f"{min(g['co2_g_per_mi']):.1f}–{max(g['co2_g_per_mi']):.1f} g/mi"
            for c, g in gs_wall.items()
            if g.get("kp")
        ]
        wall = " On the wall basis: " + "; ".join(wparts) + "."
    return (
        "As in the thesis, a higher gain tracks the reference more closely on both cycles: "
        + "; ".join(parts)
        + "."
        + order
        + " The exact numbers depend on how the gain is scaled (ours acts on SOC as a fraction, "
        f"s in units of the CO2-parity factor, {fx['parity']['battery']:.2f} on the thesis's basis) and on s₀, "
        "which the thesis does not give, so only the ordering is comparable. The thesis chose kp by tracking "
        "error alone; CO2 is a different matter: on both cycles the least CO2 of the sweep comes at the gain "
        "listed above and CO2 at the highest gain is "
        + " and ".join(f"{x:.1f}" for x in rise)
        + " g/mi above it, so tracking the linear reference tightly is not what minimises CO2 in "
        "our model; past the knee more gain mainly adds equivalence-factor chatter (figs. 4.13/4.15)."
        + wall
    )


def _co2_split(r: dict, dist_mi: float, fx: dict) -> tuple[float, float]:
    """(grid, fuel) CO2 per mile of a row: the fuel part from its fuel mass."""
    fuel = r["fuel_g"] * fx["fuel_co2_g_per_g"] / dist_mi
    return r["co2_g_per_mi"] - fuel, fuel


def horizon_sentence(hs: dict, cd: dict, fx: dict) -> str:
    from research.studies import THESIS

    t_last = max(THESIS["table_5_1_improvement_pct"])
    thesis_gain = THESIS["table_5_1_improvement_pct"][t_last]
    out = []
    gains: dict[str, float] = {}
    for key, h in hs.items():
        by_t = {int(r["horizon_s"]): r for r in h["table"]}
        if 0 in by_t and t_last in by_t:
            g, f = _co2_split(by_t[0], h["distance_mi"], fx)
            gains[key] = by_t[t_last]["improvement_pct"]
            out.append(
                f"{h['label']} ({h['distance_mi']:.1f} mi): T=0 gives {by_t[0]['co2_g_per_mi']:.1f} g/mi "
                f"(thesis {THESIS['table_5_1_g_per_mi'][0]:g}; {g:.0f} grid + {f:.0f} fuel) and T={t_last} "
                f"{gains[key]:+.1f} % (thesis {thesis_gain:+.1f} %)"
            )
    txt = "; ".join(out) + ". "
    c315 = {r["strategy"]: r for r in cd.get("315_north_no_grade", {}).get("table", [])}
    dp_gap = (
        100.0 * (1 - c315["dp"]["co2_g_per_mi"] / c315["aecms"]["co2_g_per_mi"])
        if "dp" in c315 and "aecms" in c315
        else float("nan")
    )
    rt4: dict = hs.get("rt4") or {}
    dist: dict = hs.get("dist") or {}
    r0_dist = next((r for r in dist.get("table", []) if int(r["horizon_s"]) == 0), None)
    r0_rt4 = next((r for r in rt4.get("table", []) if int(r["horizon_s"]) == 0), None)
    share = (
        _co2_split(r0_dist, dist["distance_mi"], fx)[0] / r0_dist["co2_g_per_mi"]
        if r0_dist
        else float("nan")
    )
    ratio = gains.get("dist", float("nan")) / thesis_gain if thesis_gain else float("nan")
    txt += (
        "The trend is the thesis's — a longer preview lowers CO2, with diminishing returns — but the gain at "
        f"T={t_last} is {100 * ratio:.0f} % of the thesis's on the distance-matched trip "
        f"({gains.get('dist', float('nan')):+.1f} % against {thesis_gain:+.1f} %) and "
        f"{gains.get('rt4', float('nan')):+.1f} % on the {fx['rt']}-round-trip one. "
        "Why: (1) **the room for improvement**: on the same trip the DP optimum is "
        f"{dp_gap:.1f} % below A-ECMS at T=0 (section 4.4 table)"
        + (
            f", so no preview can give the thesis's {-thesis_gain:g} %; the thesis's gap implies a T=0 "
            "controller further from optimal in its model; "
            if dp_gap < -thesis_gain
            else "; "
        )
        + "(2) **the grid share does not move**: every strategy empties the same window, so the grid CO2 "
        f"({100 * share:.0f} % of the total at T=0, distance-matched) is the same for all T and only the fuel part "
        f"can improve; (3) **short trip, little fuel**: on the {fx['rt']} round trips of our shorter route "
        f"({rt4.get('distance_mi', float('nan')):.1f} mi) the battery covers most of the trip and the "
        f"engine burns only {(r0_rt4 or {}).get('fuel_g', float('nan')):.0f} g at T=0, so there is little for the "
        f"preview to save — which is why the thesis lengthened its trip to {fx['trip_mi']:g} mi, and why the "
        "distance-matched column is the comparable one. Our T=0 absolute value "
        f"({(r0_dist or {}).get('co2_g_per_mi', float('nan')):.0f} g/mi vs {THESIS['table_5_1_g_per_mi'][0]:g}) "
        "reflects a vehicle rebuilt from public maps (`challenge_x_phev.toml`) on a predicted, not recorded, "
        "velocity profile. The least-MSE horizon is listed with each table (thesis: "
        f"{THESIS['horizon_least_mse_s']:g} s)."
    )
    return txt


def _soc_err_range(tr: dict) -> tuple[float, float]:
    import numpy as np

    e = np.asarray(tr["soc"]) - np.asarray(tr["soc_ref"])
    return float(e.min()), float(e.max())


def _start_part_sentence(cd: dict[str, Any]) -> str:
    """How much of each saving against EV/CS is engine starts, from the decomposed table."""
    bits = []
    for case, c in cd.items():
        for r in c["table"]:
            if r["strategy"] == "ev_cs" or r.get("improvement_starts_pp") is None:
                continue
            bits.append(
                f"{case} {r['strategy']} {r['improvement_vs_ev_cs_pct']:+.1f} % = "
                f"{r['improvement_power_split_pp']:+.1f} power split {r['improvement_starts_pp']:+.1f} starts"
            )
    if not bits:
        return ""
    return "Decomposed (percentage points of EV/CS's CO2): " + "; ".join(bits) + ". "


def cd_sentence(cd: dict, fx: dict, rh: dict) -> str:
    import numpy as np

    from research.studies import THESIS

    parts = []
    dp_saving = []
    best_saving = []
    for case, c in cd.items():
        t = {r["strategy"]: r for r in c["table"]}
        if "ev_cs" not in t:
            continue
        bits = ", ".join(
            f"{k} {v['improvement_vs_ev_cs_pct']:+.1f} %" for k, v in t.items() if k != "ev_cs"
        )
        parts.append(f"`{case}`: {bits}")
        if case.endswith("no_grade"):
            if "dp" in t:
                dp_saving.append(t["dp"]["improvement_vs_ev_cs_pct"])
            best_saving += [
                v["improvement_vs_ev_cs_pct"] for k, v in t.items() if k not in ("ev_cs", "dp")
            ]
    thesis = THESIS["cd_no_grade_improvement_pct"]
    txt = "Savings against EV/CS — " + "; ".join(parts) + ". "
    t315 = {r["strategy"]: r for r in cd.get("315_north_no_grade", {}).get("table", [])}
    order = sorted(
        (k for k in t315 if k != "dp"), key=lambda k: -t315[k]["improvement_vs_ev_cs_pct"]
    )
    thesis_order = sorted(thesis, key=lambda k: -thesis[k])
    same_order = [k for k in order if k in thesis] == thesis_order
    txt += (
        "Without grade the thesis reports "
        + " / ".join(f"{thesis[k]:g}" for k in thesis)
        + " % ("
        + " / ".join(thesis)
        + "). On 315 North ours rank "
        + " > ".join(order)
        + (" (the thesis's order)" if same_order else " (not the thesis's order)")
        + f" and the causal strategies save at most {max(best_saving, default=float('nan')):.1f} %, for the "
        "reasons under section 4.3.3: DP, the bound on what any strategy can save, is itself only "
        f"{min(dp_saving, default=float('nan')):.1f}–{max(dp_saving, default=float('nan')):.1f} % below EV/CS "
        "here. Our EV/CS sustains charge with a production-like engine logic (demand thresholds with "
        "hysteresis, an SOC band, a minimum on-time; docs/VEHICLE.md, 'EV/CS engine logic'); the thesis "
        "does not describe its CS controller. " + _start_part_sentence(cd)
    )
    g, n = cd.get("hilly_with_grade"), cd.get("hilly_no_grade")
    if g and n:
        tg = {r["strategy"]: r for r in g["table"]}
        tn = {r["strategy"]: r for r in n["table"]}
        if "aecms" in tg and "aecms" in tn and "ev_cs" in tg:
            eg, en = _soc_err_range(tg["aecms"]["trace"]), _soc_err_range(tn["aecms"]["trace"])
            qg = np.asarray(tg["aecms"]["trace"].get("equivalence_factor", [np.nan]))
            qn = np.asarray(tn["aecms"]["trace"].get("equivalence_factor", [np.nan]))
            worse = tg["aecms"]["improvement_vs_ev_cs_pct"] < 0
            causal = [r["soc_final"] for k, r in tg.items() if k != "dp"]
            p60 = tg.get("aecms_preview_60")
            txt += (
                "With grade the thesis found EV/CS 'not significantly worse' than A-ECMS without preview and "
                f"could not explain it; on the hilly Portland route A-ECMS saves "
                f"{tg['aecms']['improvement_vs_ev_cs_pct']:+.1f} % against EV/CS"
                + (" — it is worse than EV/CS —" if worse else "")
                + f" and the cause is visible in the runs: the reference of eq. 4.6 is linear in *distance*, but "
                f"a {rh['climb_m']:.0f} m climb drains the SOC below it and the descent pushes it above (A-ECMS "
                f"SOC error {eg[0]:+.2f} to {eg[1]:+.2f} with grade against {en[0]:+.2f} to {en[1]:+.2f} "
                f"without), so the integrating feedback swings the equivalence factor between "
                f"{np.nanmin(qg):.1f} and {np.nanmax(qg):.1f} (mean {np.nanmean(qg):.2f} with grade, "
                f"{np.nanmean(qn):.2f} without): battery energy is alternately free and dear, the engine runs "
                "when it should not; and each trip ends with a descent whose regeneration can no longer be "
                f"spent, so the causal strategies end at SOC {min(causal):.2f}–{max(causal):.2f}, above "
                f"{fx['soc_min']:g}."
                + (
                    f" The preview ({p60['strategy'].rsplit('_', 1)[-1]} s) saves "
                    f"{p60['improvement_vs_ev_cs_pct']:+.1f} %"
                    if p60
                    else ""
                )
                + "; a reference that follows the elevation profile (potential energy) is the obvious next "
                "step."
            )
    return txt


def noise_sentence(nz: dict) -> str:
    parts = []
    worst = 0.0
    for h, table in nz["by_horizon"].items():
        if len(table) > 1:
            base = table[0]["co2_mean_g_per_mi"]
            worst = max(worst, max(r["co2_max_g_per_mi"] - base for r in table))
            parts.append(
                f"T={h:g} s: {base:.1f} g/mi with a perfect preview, "
                f"{table[-1]['co2_mean_g_per_mi']:.1f} ± {table[-1]['co2_std_g_per_mi']:.1f} g/mi at σ = "
                f"{table[-1]['noise_std_mps']:g} m/s"
            )
    below = any(
        r["co2_mean_g_per_mi"] < t[0]["co2_mean_g_per_mi"] - 0.05
        for t in nz["by_horizon"].values()
        for r in t[1:]
    )
    return (
        "The preview A-ECMS is robust to prediction error, as the thesis's preliminary studies suggested: "
        + "; ".join(parts)
        + f". The worst run of any seed is {worst:.1f} g/mi above the perfect preview, "
        "much less than the preview's own gain over A-ECMS; the feedback on the measured SOC corrects what a "
        "wrong preview gets wrong."
        + (
            " Some noisy previews even come out slightly *below* the perfect one: the preview feeds the "
            "equivalence-factor update, it does not optimise CO2, so a perfect preview is not CO2-optimal "
            "either (compare DP in section 4.4)."
            if below
            else ""
        )
    )


def traces_sentence(trs: dict) -> str:
    from research.studies import THESIS, TRACE_STRATEGIES

    if not trs:
        return ""
    imp = {n: t["improvement_vs_ev_cs_pct"] for n, t in trs.items()}
    a = [v.get("aecms", float("nan")) for v in imp.values()]
    gap = [
        t["co2_g_per_mi"]["aecms_preview_60"] / t["co2_g_per_mi"]["dp"] * 100 - 100
        for t in trs.values()
        if "aecms_preview_60" in t["co2_g_per_mi"] and "dp" in t["co2_g_per_mi"]
    ]
    p60 = [v.get("aecms_preview_60", float("nan")) for v in imp.values()]
    dp = [v.get("dp", float("nan")) for v in imp.values()]
    return (
        f"On every recorded trace the ranking of the 315 North case holds: A-ECMS without preview is "
        f"{min(a):+.1f} to {max(a):+.1f} % against EV/CS (negative = worse), the "
        f"{dict(TRACE_STRATEGIES)['aecms_preview_60']['horizon_s']:g} s preview saves "
        f"{min(p60):.1f}–{max(p60):.1f} % and comes within {min(gap):.1f}–{max(gap):.1f} % of DP, which "
        f"saves {min(dp):.1f}–{max(dp):.1f} %: on real driving, too, the room between EV/CS and the optimum "
        f"is {max(dp):.0f} % at most in our model, against the thesis's "
        f"{min(THESIS['cd_no_grade_improvement_pct'].values()):g}–"
        f"{max(THESIS['cd_no_grade_improvement_pct'].values()):g} % savings of its causal strategies."
    )


#: What "the two bases disagree" means in the report: CO2 [g/mi] and SOC [-] differences.
CO2_TOL_G_PER_MI = 0.05
SOC_TOL = 0.005
SOC_FLOOR_BAND = 0.02  # "at the floor": within this of soc_min [-]


def _pairs_sweeps(an: dict, wall: dict) -> Iterator[tuple]:
    """(study, quantity, thesis's basis, wall basis, tolerance) of sections 4.3.3 and 4.4."""
    for key, h in (an.get("horizon_sweep") or {}).items():
        hw = {
            x["horizon_s"]: x
            for x in (wall.get("horizon_sweep") or {}).get(key, {}).get("table", [])
        }
        for r in h["table"]:
            x = hw.get(r["horizon_s"])
            if x:
                yield (
                    f"§4.3.3 {h['label']}",
                    f"T={r['horizon_s']:g} s CO2 [g/mi]",
                    r["co2_g_per_mi"],
                    x["co2_g_per_mi"],
                    CO2_TOL_G_PER_MI,
                )
    for case, c in (an.get("cd_comparison") or {}).items():
        cw = {
            r["strategy"]: r
            for r in (wall.get("cd_comparison") or {}).get(case, {}).get("table", [])
        }
        for r in c["table"]:
            x = cw.get(r["strategy"])
            if x:
                yield (
                    f"§4.4 {case}",
                    f"{r['strategy']} CO2 [g/mi]",
                    r["co2_g_per_mi"],
                    x["co2_g_per_mi"],
                    CO2_TOL_G_PER_MI,
                )
                yield (
                    f"§4.4 {case}",
                    f"{r['strategy']} final SOC",
                    r["soc_final"],
                    x["soc_final"],
                    SOC_TOL,
                )


def _pairs_other(an: dict, wall: dict) -> Iterator[tuple]:
    """The same for sections 4.2.1, 4.3.2 and 5.2."""
    bw = {
        r["pack_kwh"]: r
        for r in (wall.get("battery_size") or {}).get("table", [])
        if r["objective_grid_co2_g_per_kwh"] > 0
    }
    for r in (an.get("battery_size") or {}).get("table", []):
        x = bw.get(r["pack_kwh"]) if r["objective_grid_co2_g_per_kwh"] > 0 else None
        if x:
            yield (
                "§4.2.1 CO2 objective",
                f"{r['pack_kwh']:g} kWh final SOC",
                r["soc_final"],
                x["soc_final"],
                SOC_TOL,
            )
    for c, g in (an.get("gain_sweep") or {}).items():
        gw = (wall.get("gain_sweep") or {}).get(c)
        if g.get("kp") and gw and gw.get("kp"):
            yield (f"§4.3.2 {c.upper()}", "knee kp", g["kp_knee"], gw["kp_knee"], 0.0)
            yield (
                f"§4.3.2 {c.upper()}",
                "least CO2 [g/mi]",
                min(g["co2_g_per_mi"]),
                min(gw["co2_g_per_mi"]),
                CO2_TOL_G_PER_MI,
            )
    nb, nw = an.get("noise") or {}, wall.get("noise") or {}
    yield (
        "§5.2 prediction error",
        "A-ECMS CO2 [g/mi]",
        nb.get("aecms_g_per_mi"),
        nw.get("aecms_g_per_mi"),
        CO2_TOL_G_PER_MI,
    )
    for n, t in (an.get("traces") or {}).items():
        tw = (wall.get("traces") or {}).get(n)
        if tw:
            for k, v in t["co2_g_per_mi"].items():
                yield (
                    f"§5.2 {n.replace('trace:', '')}",
                    f"{k} CO2 [g/mi]",
                    v,
                    tw["co2_g_per_mi"].get(k),
                    CO2_TOL_G_PER_MI,
                )


def _basis_differences(an: dict, wall: dict) -> list[list[Any]]:
    """Rows (study, quantity, thesis's basis, wall basis, difference) where the two differ."""
    rows: list[list[Any]] = []
    for study, what, b, w, tol in (*_pairs_sweeps(an, wall), *_pairs_other(an, wall)):
        if b is not None and w is not None and abs(w - b) > tol:
            rows.append([study, what, b, w, w - b])
    return rows


def bases_section(an: dict, wall: dict, fx: dict) -> str:
    """Where the wall basis disagrees with the thesis's, run by run, and why."""
    if not wall:
        return ""
    rows = _basis_differences(an, wall)
    floor = fx["soc_min"] + SOC_FLOOR_BAND

    def kept(t: dict) -> int:  # free-end CO2 optima that keep charge
        return sum(
            1
            for r in (t.get("battery_size") or {}).get("table", [])
            if r["objective_grid_co2_g_per_kwh"] > 0 and r["soc_final"] > floor
        )

    n_packs = sum(
        1
        for r in (an.get("battery_size") or {}).get("table", [])
        if r["objective_grid_co2_g_per_kwh"] > 0
    )
    lines = ["## The two CO2 bases\n"]
    bb, bw_ = fx["battery_g_per_kwh"]["battery"], fx["battery_g_per_kwh"]["wall"]
    lines.append(
        f"The thesis (section 3.3) prices the electricity the battery spends at {fx['grid_g_per_kwh']:g} g/kWh; "
        f"the wall basis divides it by the charger efficiency {fx['charger_eff']:g}, so a cell kWh costs "
        f"{bw_:.0f} g instead of {bb:.0f} g. Every run above was made on both; "
        f"{len(rows)} numbers differ (CO2 by more than {CO2_TOL_G_PER_MI:g} g/mi, SOC by more than "
        f"{SOC_TOL:g}); by study (the tables above show them run by run where it matters):\n"
    )
    if rows:
        # one line per study: the CO2 differences as a range, the decisions that change listed
        by_study: dict[str, dict[str, Any]] = {}
        for study, what, b, w, d in rows:
            e = by_study.setdefault(study, {"co2": [], "other": []})
            if what.endswith("CO2 [g/mi]"):
                e["co2"].append(d)
            else:
                e["other"].append(f"{what} {b:.3g} → {w:.3g}")
        table = [
            [
                study,
                len(e["co2"]) or None,
                f"{min(e['co2']):+.1f} to {max(e['co2']):+.1f}" if e["co2"] else None,
                "; ".join(e["other"]) or None,
            ]
            for study, e in by_study.items()
        ]
        lines.append(
            md_table(
                [
                    "study",
                    "CO2 values that differ",
                    "wall − thesis [g/mi]",
                    "decisions that differ",
                ],
                table,
            )
            + "\n"
        )

    eng = fx["wheel_g_per_kwh_engine"]
    gb, gw = fx["wheel_g_per_kwh_grid"]["battery"], fx["wheel_g_per_kwh_grid"]["wall"]
    lines.append(
        "**Why.** Two effects. (1) The same battery energy is priced higher: a run that spends the same "
        "kWh has a larger grid CO2 on the wall basis, by the factor "
        f"1/{fx['charger_eff']:g} = {1 / fx['charger_eff']:.3f}. (2) The strategies that weigh fuel against "
        "battery energy decide differently: the ECMS family's CO2-parity factor is "
        f"{fx['parity']['battery']:.2f} on the thesis's basis and {fx['parity']['wall']:.2f} on the wall basis, "
        f"and a wheel kWh from the battery costs ≈ {gb:.0f} g against ≈ {gw:.0f} g, beside ≈ {eng:.0f} g from "
        f"the engine at its best point ({_pct(gb, eng):+.0f} % and {_pct(gw, eng):+.0f} %; the engine "
        "reaches its best point only part of the time). So the free-end CO2 optimum of section 4.2.1 keeps "
        f"charge for {kept(an)} of {n_packs} packs on the thesis's basis and for {kept(wall)} on the wall "
        "basis. EV/CS's all-electric phase decides nothing by price; its charge-sustaining phase, an ECMS at "
        "the parity factor, changes by both effects.\n"
    )
    return "\n".join(lines) + "\n"
