"""The thesis's chapter 4 studies and the beyond-thesis ones, as grids of run points and analyses.

A study is a function that lists its run points (``*_points``, :func:`research.points.point`)
and a function that turns the rows into plain data (``*_analysis``): tables and series for the
report and the figures of ``phev-planner reproduce``.

Studies (thesis chapter 4; reference numbers in :data:`THESIS`):

* :func:`battery_size_points` -- section 4.2.1, figs. 4.3/4.5: DP on UDDS x 6, pack sizes.
* :func:`gain_sweep_points` -- section 4.3.2, figs. 4.12-4.17: A-ECMS kp sweep, UDDS and HWFET.
* :func:`horizon_sweep_points` -- section 4.3.3, figs. 4.18-4.20, Table 5.1: preview horizon.
* :func:`cd_comparison_points` -- section 4.4, figs. 4.21-4.23: EV/CS, A-ECMS, preview, DP.
* :func:`noise_points`, :func:`trace_points` -- section 5.2 future work: prediction error, real
  recorded traces.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from research.points import point

# --------------------------------------------------------------------------------------------
# The thesis's numbers
# --------------------------------------------------------------------------------------------

THESIS: dict[str, Any] = {
    # Table 5.1 (section 5.1): CO2 [g/mi] by prediction length T [s], 315 North, kp = 2
    "table_5_1_g_per_mi": {0: 164.0, 15: 154.0, 30: 152.0, 60: 148.0, 90: 146.0},
    "table_5_1_improvement_pct": {0: 0.0, 15: -6.1, 30: -7.3, 60: -9.8, 90: -11.0},
    # section 4.4 without grade: CO2 improvement vs EV/CS [%]
    "cd_no_grade_improvement_pct": {
        "aecms": 11.0,
        "aecms_preview_30": 15.0,
        "aecms_preview_60": 19.0,
    },
    # section 4.3.2: gain above which the SOC MSE is low
    "kp_threshold": {"udds": 2.0, "hwfet": 1.0},
    "kp_chosen": 2.0,
    # section 4.3.3: horizon with the least MSE
    "horizon_least_mse_s": 60.0,
    # section 4.2.2 / Table 4.1: 4 round trips, 40.63 mi, 2.7 h
    "route_315_distance_mi": 40.63,
    "route_315_round_trips": 4,
    "packs_kwh": {"Prius PHV 2012": 4.4, "Challenge X": 9.34, "Volt": 16.0},
}

#: What each report number is priced on: the thesis's basis (battery energy at the grid
#: intensity, section 3.3) and, beside it where the two disagree, the wall basis.
CO2_BASES = ("battery", "wall")
#: The CO2 objective's grid intensity of the battery-size study, and the fuel objective's.
GRID_OBJECTIVE_G_PER_KWH = 567.0
BATTERY_CYCLE = ("udds", 6)  # the battery-size study's cycle and repetitions
DP_SOC_POINTS = {True: 401, False: 1401}  # quick, full
KNEE_SHARE = 0.95  # kp_knee: share of the MSE reduction kept
FLAT_FACTOR = 2.0  # kp_threshold: MSE within this factor of its minimum
TRACE_TARGET_MI = 40.0  # recorded traces repeated to about this distance

ROUTE_315 = "route:315_north"
ROUTE_HILLY = "route:portland_council_crest"
HORIZONS_THESIS_S = (0.0, 15.0, 30.0, 60.0, 90.0)
#: The thesis's A-ECMS: eq. 4.7's update on eq. 4.6's linear reference. The strategies'
#: defaults follow the road instead (issue #23 item 3, docs/VEHICLE.md); the reproduction
#: keeps the thesis's law.
THESIS_LAW: dict[str, Any] = {"soc_reference": "linear", "feedback": "eq47"}


# --------------------------------------------------------------------------------------------
# Section 4.2.1: battery size
# --------------------------------------------------------------------------------------------


def battery_size_points(quick: bool = False) -> list[dict[str, Any]]:
    """DP on UDDS x 6 for several packs, with two objectives.

    ``grid_co2_g_per_kwh`` = 567 (the thesis's CO2 metric: fuel plus the grid CO2 of the
    battery energy, with a free end: where the optimum ends is the result) and 0 (fuel alone;
    battery energy free down to ``soc_min``: the fuel minimisation of thesis section 4.2).
    """
    packs = (4.4, 9.34, 16.0) if quick else (4.4, 6.0, 9.34, 12.0, 16.0, 20.0)
    soc_points = DP_SOC_POINTS[quick]
    objectives = (GRID_OBJECTIVE_G_PER_KWH, 0.0)
    return [
        point(
            study="battery_size",
            cycle=BATTERY_CYCLE[0],
            repeat=BATTERY_CYCLE[1],
            strategy="dp",
            pack_kwh=e,
            soc_points=soc_points,
            grid_co2_g_per_kwh=g,
            # the CO2 optimum with a free end: does it empty the pack? (the fuel objective
            # prices no battery energy, so it empties it anyway: the default floor end)
            terminal="free" if g > 0 else None,
        )
        for g in objectives
        for e in packs
    ]


def linearity(distance_m: np.ndarray, soc: np.ndarray) -> dict[str, float]:
    """How linear an SOC profile is in distance.

    Returns Pearson's correlation coefficient ``r`` of SOC with distance (-1 for a perfectly
    linear depletion; the thesis's fig. 4.3 quantity, as a magnitude), ``r2`` of the
    least-squares line, and ``max_dev`` / ``rms_dev`` [-] the largest / RMS SOC deviation
    from that line.
    """
    d = np.asarray(distance_m, dtype=float)
    s = np.asarray(soc, dtype=float)
    if np.ptp(s) < 1e-9:
        return {"r": float("nan"), "r2": float("nan"), "max_dev": 0.0, "rms_dev": 0.0}
    r = float(np.corrcoef(d, s)[0, 1])
    a, b = np.polyfit(d, s, 1)
    dev = s - (a * d + b)
    return {
        "r": r,
        "r2": r * r,
        "max_dev": float(np.max(np.abs(dev))),
        "rms_dev": float(np.sqrt(np.mean(dev**2))),
    }


def battery_size_analysis(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per pack and objective: linearity of the optimal SOC and the CO2."""
    table = []
    for r in rows:
        if r.get("status", "ok") != "ok":
            continue
        tr = r["trace"]
        lin = linearity(tr["distance_m"], tr["soc"])
        table.append(
            {
                "pack_kwh": r["pack_kwh"],
                "objective_grid_co2_g_per_kwh": r["grid_co2_g_per_kwh"],
                "abs_r": abs(lin["r"]),
                "r2": lin["r2"],
                "max_dev": lin["max_dev"],
                "soc_final": r["soc_final"],
                "co2_default_grid_g_per_mi": r["co2_default_grid_g_per_mi"],
                "fuel_g": r["fuel_g"],
                "distance_mi": r["distance_mi"],
                "trace": tr,
            }
        )
    table.sort(key=lambda x: (-x["objective_grid_co2_g_per_kwh"], x["pack_kwh"]))
    return {"table": table}


# --------------------------------------------------------------------------------------------
# Section 4.3.2: gain sweep
# --------------------------------------------------------------------------------------------

GAIN_CYCLES = {"udds": 6, "hwfet": 4}  # repetitions: ~45 and ~41 mi (blended, like the 40 mi trips)


def gain_sweep_points(quick: bool = False) -> list[dict[str, Any]]:
    """A-ECMS on UDDS x 6 and HWFET x 4 over a range of kp."""
    kps = (
        (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
        if quick
        else (0.0, 0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0)
    )
    return [
        point(study="gain_sweep", cycle=c, repeat=n, strategy="aecms", kp=k, **THESIS_LAW)
        for c, n in GAIN_CYCLES.items()
        for k in kps
    ]


def kp_threshold(kp: list[float], mse: list[float], factor: float = FLAT_FACTOR) -> float:
    """Smallest gain from which the SOC MSE stays within ``factor`` x its minimum over the sweep.

    This is how we read the thesis's "a gain greater than ... is desirable" off an MSE curve
    that flattens: the knee past which more gain buys little tracking.
    """
    k = np.asarray(kp, dtype=float)
    m = np.asarray(mse, dtype=float)
    order = np.argsort(k)
    k, m = k[order], m[order]
    ok = m <= factor * np.min(m)
    for i in range(k.size):
        if ok[i:].all():
            return float(k[i])
    return float(k[-1])


def kp_knee(kp: list[float], mse: list[float], share: float = KNEE_SHARE) -> float:
    """Smallest gain from which the SOC MSE keeps ``share`` of its whole reduction over the
    sweep (MSE <= min + (1 - share) (MSE(smallest kp) - min))."""
    k = np.asarray(kp, dtype=float)
    m = np.asarray(mse, dtype=float)
    order = np.argsort(k)
    k, m = k[order], m[order]
    limit = m.min() + (1.0 - share) * (m[0] - m.min())
    for i in range(k.size):
        if (m[i:] <= limit).all():
            return float(k[i])
    return float(k[-1])


def gain_sweep_analysis(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for cyc in GAIN_CYCLES:
        rs = sorted(
            (r for r in rows if r["cycle"] == cyc and r.get("status", "ok") == "ok"),
            key=lambda r: r["kp"],
        )
        kp = [r["kp"] for r in rs]
        mse = [r["soc_ref_mse"] for r in rs]
        out[cyc] = {
            "kp": kp,
            "mse": mse,
            "co2_g_per_mi": [r["co2_g_per_mi"] for r in rs],
            "soc_final": [r["soc_final"] for r in rs],
            "traces": [r["trace"] for r in rs],
            "kp_threshold": kp_threshold(kp, mse) if rs else float("nan"),
            "kp_knee": kp_knee(kp, mse) if rs else float("nan"),
            "kp_least_co2": kp[int(np.argmin([r["co2_g_per_mi"] for r in rs]))]
            if rs
            else float("nan"),
            "distance_mi": rs[0]["distance_mi"] if rs else float("nan"),
        }
    return out


# --------------------------------------------------------------------------------------------
# Section 4.3.3: horizon sweep on 315 North (Table 5.1)
# --------------------------------------------------------------------------------------------


def _trip_315(variant: str) -> dict[str, Any]:
    """The 315 North trip: ``"rt4"`` = 4 round trips (thesis), ``"dist"`` = round trips
    repeated to the thesis's 40.63 mi (our extract's one-way route is shorter)."""
    base = {"cycle": ROUTE_315, "round_trip": True}
    if variant == "rt4":
        return {**base, "repeat": THESIS["route_315_round_trips"]}
    return {**base, "target_distance_mi": THESIS["route_315_distance_mi"]}


def horizon_sweep_points(quick: bool = False) -> list[dict[str, Any]]:
    """Preview A-ECMS (kp = 2, perfect preview) on 315 North for T in the thesis's set (and
    more in the full run), on both trip lengths."""
    hs = (
        HORIZONS_THESIS_S
        if quick
        else (0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0, 90.0, 120.0, 180.0)
    )
    pts = []
    for v in ("rt4", "dist"):
        for h in hs:
            pts.append(
                point(
                    study="horizon_sweep",
                    strategy="aecms_preview",
                    kp=2.0,
                    horizon_s=h,
                    **THESIS_LAW,
                    **_trip_315(v),
                )
            )
    return pts


def horizon_sweep_analysis(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for v, label in (("rt4", "4 round trips"), ("dist", "distance-matched")):
        rs = [
            r
            for r in rows
            if r.get("status", "ok") == "ok"
            and r["study"] == "horizon_sweep"
            and (
                (r["repeat"] == THESIS["route_315_round_trips"] and r["target_distance_mi"] is None)
                if v == "rt4"
                else r["target_distance_mi"] is not None
            )
        ]
        rs.sort(key=lambda r: r["horizon_s"])
        if not rs:
            continue
        base = next((r for r in rs if r["horizon_s"] == 0.0), rs[0])
        table = []
        for r in rs:
            t = r["horizon_s"]
            table.append(
                {
                    "horizon_s": t,
                    "co2_g_per_mi": r["co2_g_per_mi"],
                    "fuel_g": r["fuel_g"],
                    "grid_energy_kwh": r["grid_energy_kwh"],
                    "soc_ref_mse": r["soc_ref_mse"],
                    "soc_final": r["soc_final"],
                    "improvement_pct": 100.0 * (r["co2_g_per_mi"] / base["co2_g_per_mi"] - 1.0),
                    "thesis_g_per_mi": THESIS["table_5_1_g_per_mi"].get(int(t)),
                    "thesis_improvement_pct": THESIS["table_5_1_improvement_pct"].get(int(t)),
                }
            )
        mses = [r["soc_ref_mse"] for r in rs]
        out[v] = {
            "label": label,
            "distance_mi": rs[0]["distance_mi"],
            "table": table,
            "horizon_least_mse_s": rs[int(np.argmin(mses))]["horizon_s"],
            "traces": {r["horizon_s"]: r["trace"] for r in rs},
        }
    return out


# --------------------------------------------------------------------------------------------
# Section 4.4: charge-depletion strategies
# --------------------------------------------------------------------------------------------

CD_STRATEGIES: tuple[tuple[str, dict[str, Any]], ...] = (
    ("ev_cs", {"strategy": "ev_cs"}),
    ("aecms", {"strategy": "aecms", "kp": 2.0, **THESIS_LAW}),
    ("aecms_preview_30", {"strategy": "aecms_preview", "kp": 2.0, "horizon_s": 30.0, **THESIS_LAW}),
    ("aecms_preview_60", {"strategy": "aecms_preview", "kp": 2.0, "horizon_s": 60.0, **THESIS_LAW}),
    ("dp", {"strategy": "dp"}),
)

#: The section 4.4 cases: name -> trip (the with-grade case needs a DEM: Columbus has none).
CD_CASES: dict[str, dict[str, Any]] = {
    "315_north_no_grade": {**_trip_315("dist"), "use_grade": False},
    "hilly_with_grade": {
        "cycle": ROUTE_HILLY,
        "round_trip": True,
        "target_distance_mi": THESIS["route_315_distance_mi"],
        "use_grade": True,
    },
    "hilly_no_grade": {
        "cycle": ROUTE_HILLY,
        "round_trip": True,
        "target_distance_mi": THESIS["route_315_distance_mi"],
        "use_grade": False,
    },
}


def cd_comparison_points(quick: bool = False) -> list[dict[str, Any]]:
    soc_points = DP_SOC_POINTS[quick]
    pts = []
    for case, trip in CD_CASES.items():
        for label, s in CD_STRATEGIES:
            # the full run's DP refines its grid until it converges (issue #23 item 2)
            extra = {"soc_points": soc_points, "refine": not quick} if s["strategy"] == "dp" else {}
            pts.append(point(study=f"cd:{case}:{label}", **trip, **s, **extra))
            # the same run with free engine starts: the saving's start part (issue #23 item 8)
            pts.append(
                point(study=f"cdfree:{case}:{label}", **trip, **s, **extra, engine_start_fuel_g=0.0)
            )
    return pts


def cd_comparison_analysis(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for case in CD_CASES:
        rs = {
            r["study"].split(":")[2]: r
            for r in rows
            if r["study"].startswith(f"cd:{case}:") and r.get("status", "ok") == "ok"
        }
        if not rs:
            continue
        free = {
            r["study"].split(":")[2]: r
            for r in rows
            if r["study"].startswith(f"cdfree:{case}:") and r.get("status", "ok") == "ok"
        }
        base = rs.get("ev_cs")
        base_free = free.get("ev_cs")
        table = []
        for label, _ in CD_STRATEGIES:
            r = rs.get(label)
            if r is None:
                continue
            imp = 100.0 * (1.0 - r["co2_g_per_mi"] / base["co2_g_per_mi"]) if base else float("nan")
            # the saving decomposed (percent of EV/CS's CO2 with starts): the power-split part is
            # what is left with free starts, the start part the rest
            f = free.get(label)
            split = (
                100.0 * (base_free["co2_g_per_mi"] - f["co2_g_per_mi"]) / base["co2_g_per_mi"]
                if base and base_free and f
                else None
            )
            free_imp = (
                100.0 * (1.0 - f["co2_g_per_mi"] / base_free["co2_g_per_mi"])
                if base_free and f
                else None
            )
            table.append(
                {
                    "strategy": label,
                    "co2_g_per_mi": r["co2_g_per_mi"],
                    "fuel_g": r["fuel_g"],
                    "grid_energy_kwh": r["grid_energy_kwh"],
                    "soc_final": r["soc_final"],
                    "improvement_vs_ev_cs_pct": imp,
                    "improvement_power_split_pp": split,
                    "improvement_starts_pp": None if split is None else imp - split,
                    "improvement_free_starts_pct": free_imp,
                    "engine_starts": r.get("engine_starts"),
                    "engine_starts_free": None if f is None else f.get("engine_starts"),
                    "thesis_improvement_pct": THESIS["cd_no_grade_improvement_pct"].get(label)
                    if case.endswith("no_grade")
                    else None,
                    "trace": r["trace"],
                }
            )
        out[case] = {"distance_mi": next(iter(rs.values()))["distance_mi"], "table": table}
    return out


# --------------------------------------------------------------------------------------------
# Beyond the thesis (section 5.2): prediction error, recorded traces
# --------------------------------------------------------------------------------------------


def noise_points(quick: bool = False) -> list[dict[str, Any]]:
    """Preview A-ECMS on 315 North (distance-matched) with an erroneous preview: a seeded
    Ornstein-Uhlenbeck speed error of standard deviation sigma (:mod:`simcore.strategies.preview`)."""
    sigmas = (0.0, 1.0, 3.0) if quick else (0.0, 0.5, 1.0, 2.0, 3.0, 5.0)
    seeds = (0, 1) if quick else (0, 1, 2, 3, 4)
    horizons = (60.0,) if quick else (30.0, 60.0)
    pts = [point(study="noise", strategy="aecms", kp=2.0, **THESIS_LAW, **_trip_315("dist"))]
    for h in horizons:
        for s in sigmas:
            for seed in seeds if s > 0 else (0,):
                pts.append(
                    point(
                        study="noise",
                        strategy="aecms_preview",
                        kp=2.0,
                        horizon_s=h,
                        preview_noise_std_mps=s,
                        seed=seed,
                        **THESIS_LAW,
                        **_trip_315("dist"),
                    )
                )
    return pts


def noise_analysis(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if r["study"] == "noise" and r.get("status", "ok") == "ok"]
    base = next((r for r in ok if r["strategy"] == "aecms"), None)
    out: dict[str, Any] = {
        "aecms_g_per_mi": base["co2_g_per_mi"] if base else None,
        "by_horizon": {},
    }
    for h in sorted({r["horizon_s"] for r in ok if r["strategy"] == "aecms_preview"}):
        table = []
        for s in sorted({r["preview_noise_std_mps"] for r in ok if r["horizon_s"] == h}):
            vals = [
                r["co2_g_per_mi"]
                for r in ok
                if r["horizon_s"] == h and r["preview_noise_std_mps"] == s
            ]
            mses = [
                r["soc_ref_mse"]
                for r in ok
                if r["horizon_s"] == h and r["preview_noise_std_mps"] == s
            ]
            table.append(
                {
                    "noise_std_mps": s,
                    "n": len(vals),
                    "co2_mean_g_per_mi": float(np.mean(vals)),
                    "co2_std_g_per_mi": float(np.std(vals)),
                    "co2_min_g_per_mi": float(np.min(vals)),
                    "co2_max_g_per_mi": float(np.max(vals)),
                    "mse_mean": float(np.mean(mses)),
                }
            )
        out["by_horizon"][h] = table
    return out


TRACE_STRATEGIES = CD_STRATEGIES


def trace_points(quick: bool = False) -> list[dict[str, Any]]:
    """Every strategy on each bundled recorded trace, repeated to about 40 mi."""
    from simcore.cycles import list_cycles

    names = [c["name"] for c in list_cycles() if c["kind"] == "trace"]
    if quick:
        names = names[:2]
    pts = []
    for n in names:
        for label, s in TRACE_STRATEGIES:
            extra = {"soc_points": DP_SOC_POINTS[quick]} if s["strategy"] == "dp" else {}
            pts.append(
                point(
                    study=f"trace:{label}",
                    cycle=n,
                    target_distance_mi=TRACE_TARGET_MI,
                    **s,
                    **extra,
                )
            )
    return pts


def trace_analysis(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for r in rows:
        if not r["study"].startswith("trace:") or r.get("status", "ok") != "ok":
            continue
        label = r["study"].split(":", 1)[1]
        ent = out.setdefault(r["cycle"], {"distance_mi": r["distance_mi"], "co2_g_per_mi": {}})
        ent["co2_g_per_mi"][label] = r["co2_g_per_mi"]
    for ent in out.values():
        base = ent["co2_g_per_mi"].get("ev_cs")
        ent["improvement_vs_ev_cs_pct"] = {
            k: (100.0 * (1 - v / base) if base else math.nan)
            for k, v in ent["co2_g_per_mi"].items()
        }
    return out


# --------------------------------------------------------------------------------------------
# All studies
# --------------------------------------------------------------------------------------------

STUDIES: dict[
    str,
    tuple[Callable[[bool], list[dict[str, Any]]], Callable[[list[dict[str, Any]]], dict[str, Any]]],
] = {
    "battery_size": (battery_size_points, battery_size_analysis),
    "gain_sweep": (gain_sweep_points, gain_sweep_analysis),
    "horizon_sweep": (horizon_sweep_points, horizon_sweep_analysis),
    "cd_comparison": (cd_comparison_points, cd_comparison_analysis),
    "noise": (noise_points, noise_analysis),
    "traces": (trace_points, trace_analysis),
}


def study_of(row: dict[str, Any]) -> str:
    """The :data:`STUDIES` key a row belongs to (from its ``study`` label)."""
    s = row["study"]
    if s.startswith(("cd:", "cdfree:")):
        return "cd_comparison"
    if s.startswith("trace:"):
        return "traces"
    return s


def all_points(quick: bool = False) -> list[dict[str, Any]]:
    """Every study's points, in :data:`STUDIES` order, on each basis of :data:`CO2_BASES`
    (a run whose grid intensity is 0 prices no battery energy: only on the first basis)."""
    pts = []
    for basis in CO2_BASES:
        for make, _ in STUDIES.values():
            for p in make(quick):
                if basis != CO2_BASES[0] and p.get("grid_co2_g_per_kwh") == 0.0:
                    continue
                pts.append({**p, "co2_basis": basis})
    return pts


def analyse_all(rows: list[dict[str, Any]], basis: str = CO2_BASES[0]) -> dict[str, dict[str, Any]]:
    """Each study's analysis of its own rows on one CO2 basis (a fuel-objective run, grid
    intensity 0, is the same on every basis and joins each)."""
    on = [
        r
        for r in rows
        if r.get("co2_basis", CO2_BASES[0]) == basis or r.get("grid_co2_g_per_kwh") == 0.0
    ]
    return {
        name: analyse([r for r in on if study_of(r) == name])
        for name, (_, analyse) in STUDIES.items()
    }
