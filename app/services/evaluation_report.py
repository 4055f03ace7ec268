"""The report page of an evaluation (``/evaluations/{id}``, issue #24 item 3): the status while
it runs, then the distribution of each strategy's CO2 [g/mi] across the realized drives (box
and strip plot, inline SVG at desktop and phone size, drawn as :mod:`app.services.charts`
draws the plan's charts) and the table of means, spreads and regret."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.services.charts import COLORS, _figure, render

SIZES = ("wide", "narrow")

#: What each evaluated strategy is handed (simcore/evaluation.py's module notes, shortened).
STRATEGY_KEY = {
    "ev_cs": "all-electric to the floor, then charge-sustaining; needs no plan",
    "aecms_linear": "A-ECMS on eq. 4.6, the SOC falling linearly with distance to the floor",
    "aecms_energy": "A-ECMS on the predicted drive's energy reference, by distance",
    "aecms_dp": "A-ECMS on the DP plan's SOC path on the predicted drive, by distance",
    "aecms_preview_dp": "60 s preview A-ECMS on the DP path, its preview from the prediction",
    "ecms_dp_factor": "constant-factor ECMS at the DP plan's equivalence factor",
    "aecms_replan": "A-ECMS re-planned every 4 km from the vehicle's distance and SOC",
}
FIGSIZE = {"wide": (10.0, 4.6), "narrow": (4.9, 6.2)}


def distribution_chart(result: dict[str, Any], size: str) -> Any:
    """CO2 [g/mi] of each strategy (and the hindsight DP) on every realized drive: a box (the
    quartiles, whiskers to p5/p95) with the drives as points, the plan's own number (on the
    predicted drive) as a diamond."""
    rows: list[tuple[str, list[float], float | None]] = []
    for name, s in result["strategies"].items():
        rows.append((name, list(s["co2_g_per_mi"]), (s.get("plan") or {}).get("co2_g_per_mi")))
    if "hindsight_dp" in result:
        h = result["hindsight_dp"]
        rows.append(
            ("hindsight DP", list(h["co2_g_per_mi"]), (h.get("plan") or {}).get("co2_g_per_mi"))
        )
    fig = _figure(size, FIGSIZE[size])
    ax = fig.add_subplot()
    y = np.arange(len(rows))[::-1]  # report order from the top
    data = [np.asarray(v, dtype=float) for _, v, _ in rows]
    ax.boxplot(
        data,
        positions=y,
        orientation="horizontal",
        widths=0.55,
        whis=(5, 95),
        showfliers=False,
        medianprops={"color": "#000000"},
        boxprops={"color": "#555555"},
        whiskerprops={"color": "#555555"},
        capprops={"color": "#555555"},
    )
    rng = np.random.default_rng(0)  # jitter of the points only (no data)
    for k, (yy, d) in enumerate(zip(y, data, strict=True)):
        jitter = rng.uniform(-0.18, 0.18, d.size)
        ax.scatter(d, yy + jitter, s=12, color=COLORS[k % len(COLORS)], alpha=0.75, zorder=3)
    plan_x = [p for _, _, p in rows]
    has_plan = [i for i, p in enumerate(plan_x) if p is not None]
    if has_plan:
        ax.scatter(
            [p for p in plan_x if p is not None],
            [y[i] for i in has_plan],
            marker="D",
            s=36,
            facecolor="none",
            edgecolor="#000000",
            zorder=4,
            label="on the predicted drive",
        )
        ax.legend(
            loc="lower right" if size == "wide" else "upper center",
            framealpha=0.9,
            bbox_to_anchor=None if size == "wide" else (0.5, -0.12),
        )
    ax.set_yticks(y, [n for n, _, _ in rows])
    ax.set_xlabel("CO2 [g/mi] on each realized drive")
    ax.grid(axis="x", color="#dddddd")
    ax.set_axisbelow(True)
    return fig


def _percent(x: float | None) -> float | None:
    return None if x is None else 100.0 * x


def page_context(job: dict[str, Any]) -> dict[str, Any]:
    result = job.get("result")
    ctx: dict[str, Any] = {
        "job": job,
        "request": job.get("request") or {},
        "result": result,
        "svgs": {},
        "rows": [],
        "refresh": job["status"] in ("queued", "running"),
    }
    if result:
        ctx["svgs"] = {s: render(distribution_chart(result, s), s, f"ev-{s}-") for s in SIZES}
        h = (result.get("hindsight_dp") or {}).get("stats", {}).get("co2_g_per_mi")
        for name, s in result["strategies"].items():
            st = s["stats"]
            ctx["rows"].append(
                {
                    "name": name,
                    "key": STRATEGY_KEY.get(name, ""),
                    "plan": (s.get("plan") or {}).get("co2_g_per_mi"),
                    "co2": st["co2_g_per_mi"],
                    "soc_end": st["soc_end"]["mean"],
                    "regret": (st.get("regret_g_per_mi") or {}).get("mean"),
                    "regret_percent": _percent((st.get("regret_share") or {}).get("mean")),
                }
            )
        ctx["hindsight"] = h
        rmse = result["speed_rmse_mps"]
        ctx["rmse_mean"] = float(np.mean(rmse)) if rmse else None
    return ctx


def render_page(request: Any, job: dict[str, Any]) -> str:
    """The whole page (``request``: unused, kept for the route's signature)."""
    from app.services.reports import environment

    return environment().get_template("evaluation.html").render(page_context(job))
