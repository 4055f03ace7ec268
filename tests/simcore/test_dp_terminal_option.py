"""The DP's ``terminal`` option: what its schema pattern allows is exactly what it accepts
(issue #27 item 7: the last gap between the OpenAPI schema and the server)."""

from __future__ import annotations

import re

import pytest
from pydantic import ValidationError

from simcore.strategies.dp import TERMINAL_PATTERN, DpOptions

ACCEPTED = {"floor": "floor", "free": "free", "0.3": "0.3", ".3": "0.3", "1": "1.0", "0": "0.0"}
REFUSED = ["", "1e-1", "1.5", "-0.1", "0.3 ", "abc", "nan", "inf", "floor "]


@pytest.mark.parametrize(("given", "stored"), ACCEPTED.items())
def test_what_the_pattern_allows_is_accepted(given, stored):
    assert re.fullmatch(TERMINAL_PATTERN, given)
    assert DpOptions(terminal=given).terminal == stored
    # the stored form is itself one the pattern allows (a re-plan reads it back)
    assert re.fullmatch(TERMINAL_PATTERN, stored)


@pytest.mark.parametrize("given", REFUSED)
def test_what_the_pattern_refuses_is_refused_with_what_to_write(given):
    assert not re.fullmatch(TERMINAL_PATTERN, given)
    with pytest.raises(ValidationError, match="terminal"):
        DpOptions(terminal=given)


def test_the_json_schema_states_the_pattern():
    prop = DpOptions.model_json_schema()["properties"]["terminal"]
    assert prop["pattern"] == TERMINAL_PATTERN
