"""research.robustness: the report section from an evaluation's JSON (issue #24)."""

from __future__ import annotations

from research.robustness import findings, robustness_runs, robustness_section
from simcore.evaluation import EVALUATED_STRATEGIES, summarize


def _run(scale: float) -> dict:
    """A made-up realization: each strategy k g/mi above a hindsight DP of 100 g/mi, times
    ``scale``; EV/CS 20 above."""
    strategies = {
        name: {
            "co2_g_per_mi": 100.0 + scale * (20.0 if name == "ev_cs" else 5.0 + k),
            "soc_end": 0.26,
            "engine_starts": 3,
            "soc_floor_violation_steps": 0,
        }
        for k, name in enumerate(EVALUATED_STRATEGIES)
    }
    return {
        "strategies": strategies,
        "hindsight_dp": {"co2_g_per_mi": 100.0, "soc_end": 0.25, "convergence_change": 0.0},
        "speed_rmse_mps": 1.0 * scale,
        "distance_m": 1000.0,
        "duration_s": 100.0,
    }


def _result() -> dict:
    r = summarize([_run(1.0), _run(1.0)], _run(0.5))
    r |= {"seed": 1, "trip": {"region": "x", "predicted_duration_s": 90.0}, "label": "x ×1"}
    return r


def test_findings_give_the_surviving_share_of_the_hindsight_advantage():
    # EV/CS 120, hindsight 100; the best other strategy is aecms_linear at 100 + 5 + 1 = 106:
    # it saves 14 of the 20 g/mi the hindsight DP saves, 70 %
    text = findings(_result())
    assert "saves 20.0 g/mi" in text[0] and "saves 14.0 g/mi" in text[0]
    assert "70 % of the hindsight advantage" in text[0]
    assert "lower on 0 of 2 drives" in text[1]  # aecms_dp (108) is above aecms_linear (106)


def test_section_lists_every_strategy_and_the_bound():
    sec = robustness_section([_result()])
    assert sec.startswith("## Robustness to prediction error")
    for label in ("EV/CS", "eq. 4.6", "DP plan's SOC path", "DP in hindsight"):
        assert label in sec


def test_runs_ask_for_both_trips():
    calls = []

    def fake(region, a, b, via, rt, n, seed):
        calls.append((region, rt, n))
        return {"trip": {"region": region}}

    out = robustness_runs(
        fake, {"region": "columbus", "origin": (1, 2), "destination": (3, 4), "via": []}, quick=True
    )
    assert calls == [("columbus", 1, 2), ("portland", 1, 2)]
    assert [r["label"] for r in out] == ["315 North ×1", "Portland Council Crest ×1"]
