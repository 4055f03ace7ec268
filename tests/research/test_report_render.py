"""``REPRODUCTION.md`` from the jinja2 template is byte for byte the document the f-string
``write_report`` wrote (issue #22 item 5).

:func:`inputs` builds what ``reproduce`` hands to ``write_report`` (the analyses on both bases,
the run's metadata, the figures' folder, the data paths, and the facts of
:func:`research.report_prose.report_facts`), with every key the report reads and seeded random
numbers; ``variant=True`` takes the other side of each condition of the old function (a full
run with failed runs, a Columbus DEM, no wall basis, no eco section, other signs and orders).
``data/REPRODUCTION-quick.md`` and ``data/REPRODUCTION-variant.md`` are what the f-string
``research/report.py`` of c99bedf wrote from exactly these inputs (its ``report_facts`` replaced
by the same facts), so the comparison is against the old code, not against the new one.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import pytest

DATA = Path(__file__).with_name("data")
STRATEGIES = ("ev_cs", "aecms", "aecms_preview_30", "aecms_preview_60", "dp")


def _facts() -> dict[str, Any]:
    return {
        "soc_max": 0.9,
        "soc_min": 0.25,
        "fuel_co2_kg_per_gal": 10.15,
        "fuel_co2_g_per_g": 3.02,
        "grid_g_per_kwh": 770.0,
        "charger_eff": 0.86,
        "transmission_eff": 0.93,
        "rt": 4,
        "trip_mi": 40.63,
        "battery_cycle": "UDDS x 6",
        "gain_cycles": {"udds": 6, "hwfet": 4},
        "dp_soc_points": {True: 401, False: 1401},
        "dp_control_step_w": 500.0,
        "knee_share": 0.95,
        "flat_factor": 2.0,
        "trace_target_mi": 40.0,
        "noise_corr_s": 10.0,
        "cd_kp": 2.0,
        "cd_horizons_s": [30.0, 60.0],
        "bsfc_g_per_kwh": 212.4,
        "eta_battery_to_wheel": 0.81,
        "battery_g_per_kwh": {"battery": 770.0, "wall": 895.3},
        "wheel_g_per_kwh_grid": {"battery": 950.6, "wall": 1105.4},
        "wheel_g_per_kwh_engine": 689.7,
        "parity": {"battery": 2.61, "wall": 3.03},
    }


def _analyses(rng: random.Random, variant: bool) -> dict[str, Any]:
    from research.studies import THESIS

    def u(lo: float, hi: float) -> float:
        return rng.uniform(lo, hi)

    horizons = sorted(THESIS["table_5_1_g_per_mi"])
    hs = {
        key: {
            "label": label,
            "distance_mi": u(15, 45),
            "horizon_least_mse_s": float(rng.choice(horizons)),
            "table": [
                {
                    "horizon_s": float(t),
                    "co2_g_per_mi": u(140, 190),
                    "improvement_pct": 0.0 if t == 0 else -u(0, 8),
                    "thesis_g_per_mi": THESIS["table_5_1_g_per_mi"][t],
                    "thesis_improvement_pct": THESIS["table_5_1_improvement_pct"][t],
                    "fuel_g": u(50, 2000),
                    "grid_energy_kwh": u(5, 7),
                    "soc_final": u(0.25, 0.27),
                    "soc_ref_mse": u(1e-5, 1e-3),
                }
                for t in horizons
            ],
        }
        for key, label in (("rt4", "4 round trips"), ("dist", "distance-matched"))
    }
    packs = (4.67, 9.34, 18.68)
    bs = [
        {
            "pack_kwh": e,
            "objective_grid_co2_g_per_kwh": g,
            "abs_r": u(0.95, 1.0),
            "r2": u(0.9, 1.0),
            "max_dev": u(0.001, 0.05),
            "soc_final": 0.25
            + (u(0.03, 0.3) if (e == packs[-1] or (variant and g > 0)) else u(0, 0.01)),
            "fuel_g": u(100, 3000),
            "co2_default_grid_g_per_mi": u(150, 250),
            "distance_mi": 44.6,
        }
        for g in (770.0, 0.0)
        for e in packs
    ]
    kp = [0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0]
    gs = {
        c: {
            "kp": kp,
            "mse": sorted((u(1e-5, 1e-2) for _ in kp), reverse=True),
            "co2_g_per_mi": [u(180, 200) for _ in kp],
            "soc_final": [u(0.25, 0.3) for _ in kp],
            "kp_knee": rng.choice(kp[1:]),
            "kp_threshold": rng.choice(kp[1:]),
            "kp_least_co2": rng.choice(kp),
            "distance_mi": u(40, 46),
        }
        for c in ("udds", "hwfet")
    }
    n = 50
    cd = {}
    for case in ("315_north_no_grade", "hilly_with_grade", "hilly_no_grade"):
        rows = []
        for k in STRATEGIES:
            row: dict[str, Any] = {
                "strategy": k,
                "co2_g_per_mi": u(150, 200),
                "improvement_vs_ev_cs_pct": 0.0 if k == "ev_cs" else u(-3, 15),
                "improvement_power_split_pp": None if k == "ev_cs" else u(-2, 10),
                "improvement_starts_pp": None if k == "ev_cs" else u(-1, 5),
                "improvement_free_starts_pct": None if k == "ev_cs" else u(0, 12),
                "thesis_improvement_pct": THESIS["cd_no_grade_improvement_pct"].get(k),
                "engine_starts": rng.randint(0, 90),
                "engine_starts_free": rng.randint(0, 90),
                "fuel_g": u(100, 3000),
                "grid_energy_kwh": u(5, 7),
                "soc_final": u(0.25, 0.35),
            }
            if k == "aecms":
                row["trace"] = {
                    "soc": [u(0.25, 0.9) for _ in range(n)],
                    "soc_ref": [u(0.25, 0.9) for _ in range(n)],
                    "equivalence_factor": [u(1, 5) for _ in range(n)],
                }
            rows.append(row)
        if variant and case == "hilly_with_grade":
            rows = [r for r in rows if r["strategy"] != "aecms_preview_60"]
            rows[1]["improvement_vs_ev_cs_pct"] = -abs(rows[1]["improvement_vs_ev_cs_pct"]) - 1
        cd[case] = {"distance_mi": u(40, 42), "table": rows}
    noise = {
        "aecms_g_per_mi": u(180, 190),
        "by_horizon": {
            h: [
                {
                    "noise_std_mps": s,
                    "n": 1 if s == 0 else 3,
                    "co2_mean_g_per_mi": u(170, 180),
                    "co2_std_g_per_mi": 0.0 if s == 0 else u(0, 1),
                    "co2_min_g_per_mi": u(165, 175),
                    "co2_max_g_per_mi": u(175, 185),
                    "mse_mean": u(1e-5, 1e-3),
                }
                for s in (0.0, 0.5, 1.0, 2.0)
            ]
            for h in (30.0, 60.0)
        },
    }
    traces = {
        f"trace:{name}": {
            "distance_mi": u(30, 45),
            "co2_g_per_mi": {k: u(150, 220) for k in STRATEGIES},
            "improvement_vs_ev_cs_pct": {k: u(-3, 12) for k in STRATEGIES if k != "ev_cs"},
        }
        for name in ("cmap_1", "tsdc_2")
    }
    return {
        "horizon_sweep": hs,
        "battery_size": {"table": bs},
        "gain_sweep": gs,
        "cd_comparison": cd,
        "noise": noise,
        "traces": traces,
    }


def _eco_rows(rng: random.Random) -> list[dict[str, Any]]:
    return [
        {
            "route": route,
            "distance_mi": rng.uniform(5, 25),
            "time_slack": slack,
            "strategy": k,
            "predicted_g_per_mi": rng.uniform(150, 200),
            "eco_g_per_mi": rng.uniform(140, 190),
            "saved_percent": rng.uniform(0, 10),
            "predicted_time_s": rng.uniform(900, 2500),
            "eco_time_s": rng.uniform(900, 2600),
            "time_budget_met": rng.random() > 0.2,
            "equivalence_factor": rng.uniform(2, 3),
            "grid_refined": rng.choice((1, 1, 3)),
        }
        for route in ("315 North", "Portland Council Crest")
        for slack in (0.0, 0.05, 0.1)
        for k in ("ev_cs", "aecms")
    ]


def inputs(variant: bool = False) -> dict[str, Any]:
    """What ``reproduce`` passes to ``write_report``, with seeded numbers."""
    from research.studies import ROUTE_315, ROUTE_HILLY

    rng = random.Random(22 + variant)
    an = _analyses(rng, variant)
    if not variant:
        an["wall"] = _analyses(rng, variant)
        an["eco"] = _eco_rows(rng)
    meta = {
        "quick": not variant,
        "n_runs": 412,
        "n_failed": 2 if variant else 0,
        "where": "a local Dask cluster",
        "batch_elapsed_s": rng.uniform(50, 500),
        "n_batches": 24,
        "total_elapsed_s": rng.uniform(500, 900),
        "python": "3.11.7",
        "machine": "x86_64, 2 worker(s)",
        "failures": (
            [("battery_size", "udds", "dp", "infeasible"), ("noise", ROUTE_315, "aecms", "timeout")]
            if variant
            else []
        ),
        "route_facts": {
            ROUTE_315: {"one_way_mi": rng.uniform(3, 4), "has_dem": variant},
            ROUTE_HILLY: {
                "one_way_mi": rng.uniform(3, 4),
                "climb_m": rng.uniform(200, 300),
                "max_grade": rng.uniform(0.1, 0.15),
                "has_dem": True,
            },
        },
    }
    return {
        "an": an,
        "meta": meta,
        "figures": [],
        "figs_rel": "figures",
        "data_paths": {
            "csv": Path("/out/data/runs.csv"),
            "parquet": Path("/out/data/runs.parquet"),
        },
        "fx": _facts(),
    }


def render(inputs: dict[str, Any]) -> str:
    from research.report import write_report

    return write_report(
        inputs["an"],
        inputs["meta"],
        inputs["figures"],
        inputs["figs_rel"],
        inputs["data_paths"],
        facts=inputs["fx"],
    )


@pytest.fixture(autouse=True)
def _without_the_decomposition(monkeypatch, request):
    """The goldens are c99bedf's report, which had no decomposition section (#23 item 8 came
    after, tests/research/test_decompose.py tests it): these comparisons leave it out, and
    ``test_the_decomposition_follows_the_charge_depletion_study`` puts it back."""
    if "decomposition" not in request.node.name:
        import research.report as report

        monkeypatch.setattr(report, "decomposition_section", lambda an: "")


@pytest.mark.parametrize("name", ["quick", "variant"])
def test_the_template_writes_the_old_report_byte_for_byte(name):
    expected = (DATA / f"REPRODUCTION-{name}.md").read_bytes()
    got = render(inputs(variant=name == "variant")).encode("utf-8")
    if got != expected:  # the first differing line, for the failure message
        for i, (a, b) in enumerate(zip(got.splitlines(), expected.splitlines(), strict=False)):
            assert a == b, f"line {i + 1} differs"
    assert got == expected


def test_a_section_hook_lands_before_how_to_rerun(monkeypatch):
    """A section added to research.report.SECTIONS appears after the studies, before 'How to
    rerun'; one that returns None leaves no trace."""
    import research.report as report

    monkeypatch.setattr(
        report,
        "SECTIONS",
        [*report.SECTIONS, lambda inp: "## A new study\n\nIts text.\n", lambda inp: None],
    )
    text = render(inputs())
    base = (DATA / "REPRODUCTION-quick.md").read_text(encoding="utf-8")
    head, tail = base.split("## How to rerun", 1)
    assert text == head + "## A new study\n\nIts text.\n\n## How to rerun" + tail


def test_the_decomposition_follows_the_charge_depletion_study():
    """With #23 item 8's section, the old report gains exactly that section, as its own
    paragraph right after the charge-depletion study's 'Against the thesis' sentence."""
    from research.decompose import decomposition_section

    inp = inputs()
    section = decomposition_section(inp["an"])
    assert section.startswith("**Each saving decomposed further**")
    base = (DATA / "REPRODUCTION-quick.md").read_text(encoding="utf-8")
    head, tail = base.split("## Beyond the thesis", 1)
    assert render(inp) == head + section.rstrip("\n") + "\n\n## Beyond the thesis" + tail
