"""The report's "How each strategy spends the battery" paragraph: sentences, never a dump of
the plan's JSON block (found in a screenshot: the block was printed as a Python dict)."""

from __future__ import annotations

from app.documents import upgrade_plan
from app.schemas import ChargeDepletion
from app.services.reports import charge_depletion_sentences, report_context

LONG = {
    "within_all_electric_range": False,
    "all_electric_end_soc": 0.034,
    "soc_ref_end": 0.25,
    "dp_terminal": "floor",
    "dp_terminal_reached": True,
    "equivalence_factor": 2.594,
    "note": "Depleting to the floor is also the free-end CO2 optimum.",
}


def test_a_trip_past_the_all_electric_range_reads_as_sentences():
    text = " ".join(charge_depletion_sentences(ChargeDepletion(**LONG)))
    assert "longer than the all-electric range" in text
    assert "SOC 0.03 before the end" in text and "floor, SOC 0.25" in text
    assert "The DP plan ends at the floor." in text
    assert "s = 2.594" in text
    assert text.endswith("free-end CO2 optimum.")
    assert "{" not in text and "'" not in text


def test_a_trip_within_the_all_electric_range_says_the_floor_is_out_of_reach():
    short = LONG | {"within_all_electric_range": True, "all_electric_end_soc": 0.81}
    text = " ".join(charge_depletion_sentences(ChargeDepletion(**short)))
    assert "within the all-electric range" in text and "SOC 0.81" in text
    assert "longer than" not in text


def test_old_plans_with_a_text_and_plans_without_the_block():
    # a plain text is read as the block's note by the one upgrade of older plans
    # (app.documents), no longer at every read; the sentences stay the same
    old = upgrade_plan({"route": {}, "strategies": {}, "charge_depletion": "a stored sentence"})
    cd = ChargeDepletion.model_validate(old["charge_depletion"])
    assert charge_depletion_sentences(cd) == ["a stored sentence"]
    assert charge_depletion_sentences(None) == []


def test_the_report_context_carries_text_not_the_dict(monkeypatch):
    from tests.app.test_plan_document import fixture_document

    plan = fixture_document()  # a whole plan (the report reads typed fields)
    plan["co2"]["caption"] = "CO2 basis: battery energy spent at 567 g/kWh"
    plan["charge_depletion"] = LONG
    import app.services.reports as R

    monkeypatch.setattr(R, "report_plots", lambda plan: ())
    monkeypatch.setattr(R, "_rows", lambda plan, u: [])
    ctx = report_context("p1", 0.0, plan, {}, R.plan_units(plan, "si"))
    assert isinstance(ctx["charge_depletion"], str)
    assert ctx["charge_depletion"].startswith("This trip is longer")
    assert ctx["co2_basis"].startswith("CO2 basis: battery energy spent at 567 g/kWh.")
