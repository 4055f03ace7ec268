"""The schemathesis hook of tests/app/test_api_schema.py catches what it should: a
schema-valid request refused for a reason the schema could state fails it; a refusal no schema
can state (named by its problem type or field) passes; negative cases are not its business."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from tests.app.schemathesis_hooks import TYPE_PREFIX, semantic_refusals_only


def _case(path: str, positive: bool = True):
    mode = SimpleNamespace(is_positive=positive)
    return SimpleNamespace(
        meta=SimpleNamespace(generation=SimpleNamespace(mode=mode)),
        operation=SimpleNamespace(path=path),
    )


def _response(status: int, slug: str, detail: str = "", errors=()):
    body = {"type": TYPE_PREFIX + slug, "detail": detail, "errors": list(errors)}
    return SimpleNamespace(status_code=status, json=lambda: body)


def test_a_refusal_the_schema_could_state_fails_the_check():
    r = _response(422, "validation-error", "to: expected LAT,LON", [{"field": "to"}])
    with pytest.raises(AssertionError, match="say in the schema"):
        semantic_refusals_only(None, r, _case("/v1/routes"))


def test_a_semantic_refusal_passes():
    assert (
        semantic_refusals_only(None, _response(422, "outside-region"), _case("/v1/plans")) is None
    )
    cursor = _response(422, "validation-error", "cursor: ...", [{"field": "cursor"}])
    assert semantic_refusals_only(None, cursor, _case("/v1/plans")) is None
    # the same field on another operation is not semantic
    with pytest.raises(AssertionError):
        semantic_refusals_only(None, cursor, _case("/v1/vehicles/{vehicle_id}"))


def test_a_validator_message_counts_only_where_listed():
    soc = [{"field": "(body)", "type": "value_error", "message": "Value error, SOC bounds ..."}]
    r = _response(422, "validation-error", "(body): SOC bounds ...", soc)
    assert semantic_refusals_only(None, r, _case("/v1/plans")) is None
    with pytest.raises(AssertionError):
        semantic_refusals_only(None, r, _case("/v1/plans/{plan_id}/progress"))


def test_negative_cases_and_other_statuses_are_left_to_the_other_checks():
    r = _response(422, "validation-error", "x", [{"field": "to"}])
    assert semantic_refusals_only(None, r, _case("/v1/routes", positive=False)) is None
    assert semantic_refusals_only(None, _response(404, "not-found"), _case("/v1/routes")) is None


def test_an_integral_float_for_an_integer_passes_but_a_fraction_does_not():
    def refused(got: str):
        msg = f"Input should be a valid integer (got {got})"
        return _response(422, "validation-error", msg, [{"field": "soc_bands", "message": msg}])

    assert semantic_refusals_only(None, refused("3495.0"), _case("/v1/plans")) is None
    with pytest.raises(AssertionError):
        semantic_refusals_only(None, refused("3495.5"), _case("/v1/plans"))
