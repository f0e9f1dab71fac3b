"""The one outcome type: its values are the strings result.json and the world's snapshots carry."""

from __future__ import annotations

import json

import pytest

from companion.core.outcome import Outcome


@pytest.mark.parametrize(
    ("outcome", "text"),
    [
        pytest.param(Outcome.CAUGHT, "caught", id="caught"),
        pytest.param(Outcome.ESCAPED, "escaped", id="escaped"),
        pytest.param(Outcome.TIMEOUT, "timeout", id="timeout"),
        pytest.param(Outcome.ABORTED, "aborted", id="aborted"),
    ],
)
def test_an_outcome_reads_and_writes_as_its_string(outcome: Outcome, text: str) -> None:
    assert Outcome(text) is outcome
    assert f"{outcome}" == text
    assert json.dumps({"outcome": outcome}) == json.dumps({"outcome": text})
