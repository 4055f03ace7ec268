"""The decomposition of each saving (issue #23 item 8), on hand-made analyses."""

from __future__ import annotations

import pytest

from research.decompose import decomposition_rows, decomposition_section


def _row(strategy: str, saving: float, starts: float | None = None, thesis: float | None = None):
    return {
        "strategy": strategy,
        "improvement_vs_ev_cs_pct": saving,
        "improvement_starts_pp": starts,
        "improvement_power_split_pp": None if starts is None else saving - starts,
        "thesis_improvement_pct": thesis,
    }


AN = {
    "cd_comparison": {
        "315_north_no_grade": {
            "table": [
                _row("ev_cs", 0.0, 0.0),
                _row("aecms", 2.0, -2.5, 11.0),
                _row("dp", 12.5, 0.5),
            ]
        },
        "hilly_with_grade": {"table": [_row("ev_cs", 0.0), _row("aecms", -8.0), _row("dp", 9.0)]},
        "hilly_no_grade": {"table": [_row("ev_cs", 0.0), _row("aecms", 0.5), _row("dp", 11.5)]},
    },
    "wall": {
        "cd_comparison": {
            "315_north_no_grade": {
                "table": [_row("ev_cs", 0.0), _row("aecms", 1.5), _row("dp", 10.0)]
            }
        }
    },
    "traces": {
        "a": {"improvement_vs_ev_cs_pct": {"ev_cs": 0.0, "aecms": 4.0, "dp": 14.0}},
        "b": {"improvement_vs_ev_cs_pct": {"ev_cs": 0.0, "aecms": 6.0, "dp": 16.0}},
    },
}


def test_each_part_is_the_difference_of_two_savings():
    rows = {r["strategy"]: r for r in decomposition_rows(AN)}
    assert set(rows) == {"aecms", "dp"}  # the baseline has nothing to decompose
    a = rows["aecms"]
    assert a["starts_pp"] + a["power_split_pp"] == pytest.approx(a["saving_pct"])
    assert a["grid_basis_pp"] == pytest.approx(1.5 - 2.0)
    assert a["recorded_drive_pp"] == pytest.approx(5.0 - 2.0)  # mean of 4 and 6
    assert a["grade_pp"] == pytest.approx(-8.0 - 0.5)
    assert a["gap_to_thesis_pp"] == pytest.approx(11.0 - 2.0)
    d = rows["dp"]
    assert d["grid_basis_pp"] == pytest.approx(-2.5)
    assert d["recorded_drive_pp"] == pytest.approx(2.5)
    assert d["grade_pp"] == pytest.approx(-2.5)
    assert d["gap_to_thesis_pp"] is None  # the thesis has no DP saving


def test_section_shows_missing_parts_as_a_dash():
    an = {"cd_comparison": AN["cd_comparison"]}  # no wall basis, no traces
    md = decomposition_section(an)
    line = next(ln for ln in md.splitlines() if ln.startswith("| aecms "))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[5] == "–" and cells[6] == "–" and cells[7] == "-8.5"
    assert decomposition_section({}) == ""
