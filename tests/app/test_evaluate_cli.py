"""``phev-planner evaluate`` (issue #24 items 3 and 4): the JSON shape, the bound, the errors."""

from __future__ import annotations

import json

from app.cli import main

TRIP = ["--from", "39.9981,-83.0400", "--to", "40.0309,-83.0291", "--soc-init", "0.3"]


def test_evaluate_json_has_the_issues_shape_and_the_bound_holds(capsys):
    rc = main(["evaluate", *TRIP, "--realizations", "2", "--seed", "3", "--workers", "0", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    assert r["realizations"] == 2 and r["seed"] == 3
    assert set(r["strategies"]) == {
        "ev_cs",
        "aecms_linear",
        "aecms_energy",
        "aecms_dp",
        "aecms_preview_dp",
        "ecms_dp_factor",
        "aecms_replan",
    }
    h = r["hindsight_dp"]["co2_g_per_mi"]
    assert len(h) == 2 and len(r["speed_rmse_mps"]) == 2
    assert all(x > 0 for x in r["speed_rmse_mps"])
    for name, s in r["strategies"].items():
        assert len(s["co2_g_per_mi"]) == 2 and len(s["soc_end"]) == 2, name
        assert all(hb <= c for hb, c in zip(h, s["co2_g_per_mi"], strict=True)), name
        assert all(x >= 0.25 - 1e-9 for x in s["soc_end"]), name


def test_evaluate_without_variability_gives_the_plans_numbers(capsys):
    argv = ["evaluate", *TRIP, "--realizations", "1", "--seed", "5", "--workers", "0"]
    rc = main([*argv, "--variability-scale", "0", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    for name, s in r["strategies"].items():
        assert s["co2_g_per_mi"] == [s["plan"]["co2_g_per_mi"]], name
        assert s["soc_end"] == [s["plan"]["soc_end"]], name
    assert r["hindsight_dp"]["co2_g_per_mi"] == [r["hindsight_dp"]["plan"]["co2_g_per_mi"]]
    assert r["speed_rmse_mps"] == [0.0]
    assert r["distance_m"] == [r["trip"]["predicted_distance_m"]]


def test_evaluate_within_the_all_electric_range(capsys):
    """From a full battery one round trip of 315 North (10 km) lies within the all-electric range: the DP plan's
    co-state is negative there (it made the constant-factor ECMS refuse its factor, a 500),
    the factor is clipped to 0, and the bound still holds."""
    argv = ["evaluate", "--thesis-315", "--round-trips", "1"]
    rc = main([*argv, "--realizations", "1", "--seed", "2", "--workers", "0", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    h = r["hindsight_dp"]["co2_g_per_mi"][0]
    assert r["plan"]["dp_equivalence_factor"] < 0.0
    for name, s in r["strategies"].items():
        assert h <= s["co2_g_per_mi"][0], name


def test_evaluate_refuses_bad_counts_with_a_message(capsys):
    assert main(["evaluate", *TRIP, "--realizations", "0", "--workers", "0"]) == 2
    assert "realizations must be 1" in capsys.readouterr().err
    assert main(["evaluate", *TRIP, "--variability-scale", "9", "--workers", "0"]) == 2
    assert "variability_scale must be 0" in capsys.readouterr().err
