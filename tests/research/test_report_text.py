"""The prose of ``reproduce`` cannot go stale (issue 11 item 8).

1. No number is written into the report's text by hand: every string literal of
   :mod:`research.report`, :mod:`research.report_prose`, :mod:`research.report_tables` and
   :mod:`research.eco`, and the text of the report's template outside its tags, is scanned
   for numbers, and each must be a
   reference (a section, figure, equation or table of the thesis; a figure file name; a
   citation; the example command), never a result or a setting.
2. Changing an input changes the sentence: the same analysis with one number moved gives a
   text that quotes the moved number.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SOURCES = (
    "research/report.py",
    "research/report_prose.py",
    "research/report_tables.py",
    "research/eco.py",
)
TEMPLATES = tuple(
    sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "research" / "templates").glob("*.j2"))
)

#: What a number in the prose may be without coming from data (each is a reference or a
#: mathematical fact, not a result).
ALLOWED = [
    r"Energy Policy 38\(2\), 762–769, 2010",  # the Barkenbus citation ...
    r"by about 10 % on average",  # ... and what it says (a literature value, quoted)
    r"--kp 1,2,4 --horizon-s 0,30,60",  # the example command of "How to rerun"
    r"--repeat 4",
    r"#+ ?\d+(\.\d+)*",  # headings "## 4.2.1"
    r"(figs?\.|eq\.|Table|section|sections|chapter|thesis|issue #|§) ?\d+(\.\d+)*"
    r"([–/-]\d+(\.\d+)*)*(, \d+(\.\d+)*)*",  # references to the thesis and the issues
    r"fig\d+(_\d+)*_[a-z_0-9]+",  # figure file names
    r"315[ _][Nn]orth",  # the route's name (Ohio State Route 315)
    r"\(\d\)",  # enumeration (1), (2), (3)
    r"1 = a straight line",  # the definition of |r|
    r"1 Hz",  # the drive cycles' sample rate
    r"∝ 1/capacity",  # a proportionality
    r"\b1/",  # 1/x
    r"\(1 \+ slack\)",  # the time budget's formula
    r"T=0",  # the baseline horizon (no preview)
]
NUMBER = re.compile(r"(?<![\w.])\d+([.,]\d+)*")


def _literals(path: Path) -> list[tuple[int, str]]:
    """String constants of a module, f-string parts included, format specs excluded,
    docstrings excluded."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docs.add(id(body[0].value))
    specs = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FormattedValue) and node.format_spec is not None:
            for sub in ast.walk(node.format_spec):
                specs.add(id(sub))
    out = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Constant)
            and isinstance(node.value, str)
            and id(node) not in docs
            and id(node) not in specs
        ):
            out.append((node.lineno, node.value))
    return out


def _bare_numbers(text: str) -> list[str]:
    for pat in ALLOWED:
        text = re.sub(pat, " ", text)
    return [m.group(0) for m in NUMBER.finditer(text)]


@pytest.mark.parametrize("source", SOURCES)
def test_no_hand_written_numbers_in_the_report_prose(source):
    found = [
        (line, num, text[:70])
        for line, text in _literals(ROOT / source)
        for num in _bare_numbers(text)
    ]
    assert found == [], f"numbers written by hand in {source} (line, number, text): {found}"


def _template_text(path: Path) -> list[tuple[int, str]]:
    """A template's lines with its tags ({{ }}, {% %}, {# #}) taken out."""
    text = re.sub(
        r"\{\{.*?\}\}|\{%.*?%\}|\{#.*?#\}", " ", path.read_text(encoding="utf-8"), flags=re.S
    )
    return list(enumerate(text.splitlines(), start=1))


@pytest.mark.parametrize("template", TEMPLATES)
def test_no_hand_written_numbers_in_the_report_template(template):
    found = [
        (line, num, text[:70])
        for line, text in _template_text(ROOT / template)
        for num in _bare_numbers(text)
    ]
    assert found == [], f"numbers written by hand in {template} (line, number, text): {found}"


def test_the_template_scan_sees_the_text_not_the_tags(tmp_path):
    t = tmp_path / "t.md.j2"
    t.write_text('{{ x|fmt(".1f") }} g/mi, about 184 g/mi {# 12 #}{% if y > 3 %}7{% endif %}')
    assert [n for _, s in _template_text(t) for n in _bare_numbers(s)] == ["184", "7"]


def test_the_scan_finds_a_hand_written_number():
    """The check itself: a literal like the old '≈184 g/mi' is caught, a reference is not."""
    assert _bare_numbers("Our T=0 absolute value (≈184 g/mi vs 164)") == ["184", "164"]
    assert _bare_numbers("the 4 round trips (24.9 mi)") == ["4", "24.9"]
    assert _bare_numbers("## 4.3.3 Horizon sweep (figs. 4.18–4.20, Table 5.1), eq. 4.6") == []


def _horizon_inputs(t0_g_per_mi: float, rt4_fuel_g: float):
    from research.studies import THESIS

    def table(base: float, fuel: float):
        return [
            {
                "horizon_s": float(t),
                "co2_g_per_mi": base * (1 + 0.001 * i),
                "improvement_pct": -0.1 * i,
                "fuel_g": fuel,
                "grid_energy_kwh": 6.0,
                "soc_final": 0.25,
                "soc_ref_mse": 1e-4,
            }
            for i, t in enumerate(sorted(THESIS["table_5_1_g_per_mi"]))
        ]

    hs = {
        "rt4": {"label": "4 round trips", "distance_mi": 20.0, "table": table(150.0, rt4_fuel_g)},
        "dist": {
            "label": "distance-matched",
            "distance_mi": 40.0,
            "table": table(t0_g_per_mi, 900.0),
        },
    }
    cd = {
        "315_north_no_grade": {
            "table": [
                {"strategy": "aecms", "co2_g_per_mi": 180.0},
                {"strategy": "dp", "co2_g_per_mi": 170.0},
            ]
        }
    }
    return hs, cd


def test_the_horizon_sentence_follows_its_inputs():
    from research.report_prose import horizon_sentence

    fx = {"fuel_co2_g_per_g": 3.0, "rt": 4, "trip_mi": 40.63}
    a = horizon_sentence(*_horizon_inputs(183.7, 95.0), fx)
    b = horizon_sentence(*_horizon_inputs(171.2, 140.0), fx)
    assert a != b
    assert "184 g/mi" in a and "171 g/mi" in b  # the T=0 value of the distance-matched trip
    assert "95 g at T=0" in a and "140 g at T=0" in b  # the fuel of the short trip
    assert "5.6 % below A-ECMS" in a  # DP's gap: 1 - 170/180, from the cd table
