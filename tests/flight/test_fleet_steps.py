"""companion/flight/fleet_steps.py: joining the fleet's clock, only forward and only so far."""

from __future__ import annotations

import pytest

from companion.flight.fleet_steps import (
    JOIN_WINDOW_STEPS,
    MAX_JOIN_LEAD_STEPS,
    behind_the_capture,
    fleet_chase_s,
    join_chase_s,
)

TICK_S = 0.5


LEAD_LIMIT_S = MAX_JOIN_LEAD_STEPS * TICK_S


@pytest.mark.parametrize(
    ("own_s", "fleet_s", "joined"),
    [
        pytest.param(0.1, 2.6, 2.6, id="late-start-joins"),
        pytest.param(0.3, 0.45, 0.45, id="a-fraction-of-a-step-counts"),
        pytest.param(0.0, LEAD_LIMIT_S, LEAD_LIMIT_S, id="at-the-lead-limit"),
        pytest.param(0.0, LEAD_LIMIT_S + 0.01, None, id="a-liar-cannot-fast-forward"),
        pytest.param(1.2, 0.7, None, id="never-backwards"),
        pytest.param(1.2, 1.2, None, id="already-there"),
        pytest.param(JOIN_WINDOW_STEPS * TICK_S, 4.5, None, id="only-in-the-first-steps"),
        pytest.param(0.0, None, None, id="no-fresh-peer"),
    ],
)
def test_join_chase_s(own_s: float, fleet_s: float | None, joined: float | None) -> None:
    own_step = int(own_s / TICK_S)
    assert join_chase_s(own_step, own_s, fleet_s, TICK_S) == joined


def test_only_a_capture_is_flown_on_to() -> None:
    assert behind_the_capture("caught", 30, 28)
    assert not behind_the_capture("escaped", 30, 28)
    assert not behind_the_capture(None, 30, 28)


@pytest.mark.parametrize(
    ("peers", "fleet"),
    [
        pytest.param([], None, id="alone"),
        pytest.param([7.25], 7.25, id="one-peer"),
        pytest.param([2.0, 7.25], 7.25, id="two-peers-the-earlier-starter"),
        pytest.param([2.0, 7.25, 40.0], 7.25, id="three-one-liar-cannot-set-it"),
        pytest.param([7.25, 7.0, 2.0, 1.0], 7.0, id="four-the-upper-median"),
    ],
)
def test_the_fleet_clock_is_its_earlier_starters(peers: list[float], fleet: float | None) -> None:
    assert fleet_chase_s(peers) == fleet
