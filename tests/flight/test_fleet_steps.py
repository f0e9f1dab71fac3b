"""companion/flight/fleet_steps.py: joining the fleet's step, only forward and only so far."""

from __future__ import annotations

import pytest

from companion.flight.fleet_steps import (
    JOIN_WINDOW_STEPS,
    MAX_JOIN_LEAD_STEPS,
    behind_the_capture,
    fleet_step,
    join_step,
)


@pytest.mark.parametrize(
    ("own", "fleet", "joined"),
    [
        pytest.param(0, 5, 5, id="late-start-joins"),
        pytest.param(0, MAX_JOIN_LEAD_STEPS, MAX_JOIN_LEAD_STEPS, id="at-the-lead-limit"),
        pytest.param(0, MAX_JOIN_LEAD_STEPS + 1, None, id="a-liar-cannot-fast-forward"),
        pytest.param(2, 1, None, id="never-backwards"),
        pytest.param(2, 2, None, id="already-there"),
        pytest.param(JOIN_WINDOW_STEPS, 9, None, id="only-in-the-first-steps"),
        pytest.param(0, None, None, id="no-fresh-peer"),
    ],
)
def test_join_step(own: int, fleet: int | None, joined: int | None) -> None:
    assert join_step(own, fleet) == joined


def test_only_a_capture_is_flown_on_to() -> None:
    assert behind_the_capture("caught", 30, 28)
    assert not behind_the_capture("escaped", 30, 28)
    assert not behind_the_capture(None, 30, 28)


@pytest.mark.parametrize(
    ("peers", "fleet"),
    [
        pytest.param([], None, id="alone"),
        pytest.param([7], 7, id="one-peer"),
        pytest.param([2, 7], 7, id="two-peers-the-earlier-starter"),
        pytest.param([2, 7, 40], 7, id="three-one-liar-cannot-set-it"),
        pytest.param([7, 7, 2, 1], 7, id="four-the-upper-median"),
    ],
)
def test_the_fleet_step_is_its_earlier_starters(peers: list[int], fleet: int | None) -> None:
    assert fleet_step(peers) == fleet
