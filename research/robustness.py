"""The "robustness to prediction error" study of ``reproduce`` (issue #24; thesis §5.2 future
work): each strategy run on realized drives of 315 North and of a hill trip, with the plan made
on the predicted drive, against the DP in hindsight.

The evaluation itself is the app's (:func:`app.services.evaluation.evaluate_trip`, passed in as
:data:`Evaluate`: research never imports the app); this module chooses the trips and writes the
report section from the results (the JSON shape of issue #24 item 4).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

Point = tuple[float, float]
#: ``evaluate(region, origin, destination, via, round_trips, realizations, seed)`` -> the
#: evaluation's JSON (:func:`app.services.evaluation.evaluate_route`).
Evaluate = Callable[[str, Point, Point, Sequence[Point], "int | None", int, int], dict[str, Any]]

#: Downtown Portland (SW Broadway at SW Main) up the West Hills to Council Crest.
PORTLAND_CREST = ("portland", (45.5189, -122.6780), (45.4986, -122.7083))

#: Readable names of the evaluated strategies (simcore.evaluation.EVALUATED_STRATEGIES).
LABELS = {
    "ev_cs": "EV/CS (rule-based)",
    "aecms_linear": "A-ECMS, eq. 4.6 reference",
    "aecms_energy": "A-ECMS, predicted-energy reference",
    "aecms_dp": "A-ECMS, the DP plan's SOC path",
    "aecms_preview_dp": "preview A-ECMS (60 s of the prediction), DP path",
    "ecms_dp_factor": "ECMS at the DP plan's factor",
    "aecms_replan": "A-ECMS re-planned every 4 km on the prediction",
}


def robustness_runs(
    evaluate: Evaluate,
    thesis_315: Mapping[str, Any],
    quick: bool = False,
    realizations: int = 20,
    seed: int = 1,
) -> list[dict[str, Any]]:
    """Evaluate 315 North x4 and Portland Council Crest x4 (quick: 2 realizations, 1 round trip)."""
    T = thesis_315
    n, rt = (2, 1) if quick else (realizations, 4)
    out = []
    for label, region, a, b, via in (
        ("315 North", T["region"], T["origin"], T["destination"], list(T["via"])),
        ("Portland Council Crest", *PORTLAND_CREST, []),
    ):
        r = evaluate(region, a, b, via, rt, n, seed)
        r["label"] = f"{label} ×{rt}"
        out.append(r)
    return out


def _mean(x: Sequence[float]) -> float:
    return sum(x) / len(x)


def trip_table(r: Mapping[str, Any]) -> str:
    """One trip's table: per strategy the plan's CO2, the realized spread, end SOC and regret."""
    rows = [
        "| strategy | plan g/mi | realized mean ± sd | p5 / p95 | end SOC | regret g/mi | regret % |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, s in r["strategies"].items():
        st = s["stats"]
        c, reg, sh = st["co2_g_per_mi"], st["regret_g_per_mi"], st["regret_share"]
        rows.append(
            f"| {LABELS.get(name, name)} | {s['plan']['co2_g_per_mi']:.1f} | "
            f"{c['mean']:.1f} ± {c['sd']:.1f} | {c['p5']:.1f} / {c['p95']:.1f} | "
            f"{st['soc_end']['mean']:.3f} | {reg['mean']:.1f} | {100 * sh['mean']:.1f} |"
        )
    h = r["hindsight_dp"]
    hc = h["stats"]["co2_g_per_mi"]
    rows.append(
        f"| DP in hindsight (the bound) | {h['plan']['co2_g_per_mi']:.1f} | "
        f"{hc['mean']:.1f} ± {hc['sd']:.1f} | {hc['p5']:.1f} / {hc['p95']:.1f} | "
        f"{_mean(h['soc_end']):.3f} | 0 | 0 |"
    )
    return "\n".join(rows)


def findings(r: Mapping[str, Any]) -> list[str]:
    """The sentences the issue asks for, from one trip's numbers."""
    s = r["strategies"]
    ev_plan = s["ev_cs"]["plan"]["co2_g_per_mi"]
    dp_plan = r["hindsight_dp"]["plan"]["co2_g_per_mi"]
    ev = s["ev_cs"]["stats"]["co2_g_per_mi"]["mean"]
    h = r["hindsight_dp"]["stats"]["co2_g_per_mi"]["mean"]
    best = min((k for k in s if k != "ev_cs"), key=lambda k: s[k]["stats"]["co2_g_per_mi"]["mean"])
    b = s[best]["stats"]["co2_g_per_mi"]["mean"]
    adv_plan = ev_plan - dp_plan
    out = [
        f"On the predicted drive the DP saves {adv_plan:.1f} g/mi ({100 * adv_plan / ev_plan:.1f} %) "
        f"against EV/CS. On the realized drives the DP in hindsight saves {ev - h:.1f} g/mi "
        f"({100 * (ev - h) / ev:.1f} %) — what a perfect forecast would be worth — and the best "
        f"strategy the vehicle can run on the plan, {LABELS.get(best, best)}, saves {ev - b:.1f} g/mi "
        f"({100 * (ev - b) / ev:.1f} %): {100 * (ev - b) / (ev - h):.0f} % of the hindsight "
        "advantage survives the prediction error."
        if ev - h > 0
        else "The DP in hindsight saves nothing against EV/CS on these drives."
    ]
    lin = s["aecms_linear"]["stats"]["co2_g_per_mi"]["mean"]
    dpr = s["aecms_dp"]["stats"]["co2_g_per_mi"]["mean"]
    en = s["aecms_energy"]["stats"]["co2_g_per_mi"]["mean"]
    wins = sum(
        a < c
        for a, c in zip(
            s["aecms_dp"]["co2_g_per_mi"], s["aecms_linear"]["co2_g_per_mi"], strict=True
        )
    )
    out.append(
        f"The cloud's SOC reference (the DP plan's path) against eq. 4.6 on drives it did not "
        f"foresee: A-ECMS {dpr:.1f} against {lin:.1f} g/mi on average (lower on {wins} of "
        f"{len(s['aecms_dp']['co2_g_per_mi'])} drives); the predicted-energy reference {en:.1f}."
    )
    rmse = r["speed_rmse_mps"]
    out.append(
        f"Prediction error: speed RMSE {_mean(rmse):.2f} m/s on the distance grid "
        f"(range {min(rmse):.2f}–{max(rmse):.2f}); trip time {_mean(r['duration_s']):.0f} s against "
        f"{r['trip']['predicted_duration_s']:.0f} s predicted."
    )
    return out


def robustness_section(results: Sequence[Mapping[str, Any]]) -> str:
    """The report section "Robustness to prediction error" (markdown)."""
    L = ["## Robustness to prediction error (issue #24; thesis §5.2 future work)\n"]
    L.append(
        "The plan is made on the predicted drive; the vehicle drives a realized one "
        "(`simcore/velocity/realize.py`: signal states with a cycle and queues, the driver's "
        "launches, braking and cruise speed with spreads fitted to the recorded traces; "
        "docs/VELOCITY.md). Each strategy runs on each realized drive with only what the plan "
        "handed it (`simcore/evaluation.py`): the references by distance, the preview from the "
        "prediction on its own schedule, the DP plan's factor. The bound is the DP in hindsight "
        "on each realized drive (free end, priced like every strategy); regret = CO2 − that "
        "bound, per drive.\n"
    )
    for r in results:
        L.append(
            f"### {r.get('label', r['trip']['region'])}: {r['realizations']} realized drives, "
            f"seed {r['seed']}, variability ×{r.get('variability_scale', 1.0):g}\n"
        )
        L.append(trip_table(r) + "\n")
        L.extend(f"- {x}" for x in findings(r))
        L.append("")
    return "\n".join(L) + "\n"
