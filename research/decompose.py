"""Each saving of the reproduction decomposed further (issue #23 item 8).

Section 4.4 of the report compares each strategy's CO2 against EV/CS. Our savings differ from
the thesis's (11 / 15 / 19 % without grade); this module says by how much each factor the
issue names moves them, from the runs the report already makes (no run of its own):

* **engine starts**: the saving less the one both strategies make with free starts
  (:func:`research.studies.cd_comparison_analysis`'s ``improvement_starts_pp``);
* **grid basis**: the saving on the wall basis (battery energy / charger efficiency) less the
  one on the thesis's basis (battery energy at the grid intensity, thesis section 3.3);
* **recorded vs predicted drive**: the mean saving on the bundled recorded 1 Hz traces (the
  thesis drove a recorded Prius trace) less the one on our predicted 315 North drive;
* **grade**: the saving on the hilly Portland route with its DEM grade less the one on the
  same route flat (the thesis's with-grade case used NED elevation, which Columbus lacks).

Every number is a difference of savings in percentage points of EV/CS's CO2 on the same trip.
:func:`decomposition_rows` returns the data, :func:`decomposition_section` the markdown.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["decomposition_rows", "decomposition_section"]

CASE_FLAT = "315_north_no_grade"
CASE_HILL_GRADE = "hilly_with_grade"
CASE_HILL_FLAT = "hilly_no_grade"


def _savings(cd: dict[str, Any], case: str) -> dict[str, dict[str, Any]]:
    return {r["strategy"]: r for r in (cd.get(case) or {}).get("table", [])}


def _num(x: Any) -> float | None:
    if x is None:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(v) else v


def _diff(a: Any, b: Any) -> float | None:
    x, y = _num(a), _num(b)
    return None if x is None or y is None else x - y


def _trace_mean_savings(traces: dict[str, Any]) -> dict[str, float]:
    """Mean saving against EV/CS over the recorded traces, by strategy label [%]."""
    acc: dict[str, list[float]] = {}
    for t in traces.values():
        for label, v in (t.get("improvement_vs_ev_cs_pct") or {}).items():
            x = _num(v)
            if x is not None:
                acc.setdefault(label, []).append(x)
    return {k: sum(v) / len(v) for k, v in acc.items() if v}


def decomposition_rows(an: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per strategy (EV/CS excluded): the saving on 315 North and its parts [pp].

    ``an`` is the analyses of ``phev-planner reproduce`` (``an["cd_comparison"]``,
    ``an["traces"]``, and ``an["wall"]["cd_comparison"]`` for the wall basis).
    """
    cd = an.get("cd_comparison") or {}
    cd_wall = (an.get("wall") or {}).get("cd_comparison") or {}
    flat = _savings(cd, CASE_FLAT)
    flat_wall = _savings(cd_wall, CASE_FLAT)
    hill = _savings(cd, CASE_HILL_GRADE)
    hill_flat = _savings(cd, CASE_HILL_FLAT)
    traces = _trace_mean_savings(an.get("traces") or {})
    rows = []
    for label, r in flat.items():
        if label == "ev_cs":
            continue
        ours = _num(r.get("improvement_vs_ev_cs_pct"))
        thesis = _num(r.get("thesis_improvement_pct"))
        rows.append(
            {
                "strategy": label,
                "thesis_saving_pct": thesis,
                "saving_pct": ours,
                "starts_pp": _num(r.get("improvement_starts_pp")),
                "power_split_pp": _num(r.get("improvement_power_split_pp")),
                "grid_basis_pp": _diff(
                    (flat_wall.get(label) or {}).get("improvement_vs_ev_cs_pct"), ours
                ),
                "recorded_drive_pp": _diff(traces.get(label), ours),
                "grade_pp": _diff(
                    (hill.get(label) or {}).get("improvement_vs_ev_cs_pct"),
                    (hill_flat.get(label) or {}).get("improvement_vs_ev_cs_pct"),
                ),
                "gap_to_thesis_pp": _diff(thesis, ours),
            }
        )
    return rows


def _fmt(x: float | None, signed: bool = True) -> str:
    if x is None:
        return "–"
    return f"{x:+.1f}" if signed else f"{x:.1f}"


def decomposition_section(an: dict[str, Any]) -> str:
    """The markdown of the decomposition (a heading, a table, how to read it)."""
    rows = decomposition_rows(an)
    if not rows:
        return ""
    head = [
        "strategy",
        "thesis saving, no grade [%]",
        "ours, 315 North [%]",
        "of it, starts [pp]",
        "of it, power split [pp]",
        "grid basis: wall − thesis's [pp]",
        "recorded traces − predicted drive [pp]",
        "grade: Portland with − without [pp]",
        "thesis − ours [pp]",
    ]
    lines = [
        "**Each saving decomposed further** (issue #23 item 8; `research/decompose.py`, from the "
        "runs above). Savings against EV/CS on 315 North (distance-matched, no grade), and how "
        "much each factor moves them, in percentage points of EV/CS's CO2: the *starts* and "
        "*power split* parts add up to our saving; *grid basis* is the same comparison priced on "
        "the wall basis less the thesis's basis; *recorded traces* is the mean saving over the "
        "bundled recorded 1 Hz traces (what the thesis drove) less the one on our predicted "
        "drive; *grade* is the saving on the Portland route with its DEM grade less the one on "
        "it flat. A positive number means that factor raises the saving.\n",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in rows:
        lines.append(
            "| "
            + " | ".join(
                [
                    r["strategy"],
                    _fmt(r["thesis_saving_pct"], signed=False),
                    _fmt(r["saving_pct"]),
                    _fmt(r["starts_pp"]),
                    _fmt(r["power_split_pp"]),
                    _fmt(r["grid_basis_pp"]),
                    _fmt(r["recorded_drive_pp"]),
                    _fmt(r["grade_pp"]),
                    _fmt(r["gap_to_thesis_pp"]),
                ]
            )
            + " |"
        )
    lines.append("")
    return "\n".join(lines) + "\n"
