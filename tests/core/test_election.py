"""The main-hunter election: nearest first, hysteresis, converging claims, the term, freshness."""

from __future__ import annotations

import pytest

from companion.core.election import (
    MAIN_SWITCH_MARGIN_CELLS,
    VT_ASSIGNMENT_MAX_AGE_STEPS,
    MainHunterElection,
    assignment_is_fresh,
)
from companion.core.geometry import Point
from companion.core.vtbt import VtAssignment

TARGET: Point = (10.0, 5.0)


def claim(main: int, step: int) -> VtAssignment:
    return VtAssignment(term=0, main=main, targets={main: (10, 5)}, step=step)


@pytest.mark.parametrize(
    ("age_steps", "fresh"),
    [
        pytest.param(0, True, id="this-step"),
        pytest.param(VT_ASSIGNMENT_MAX_AGE_STEPS, True, id="oldest-fresh"),
        pytest.param(VT_ASSIGNMENT_MAX_AGE_STEPS + 1, False, id="stale"),
        pytest.param(-1, False, id="from-the-future"),
    ],
)
def test_assignment_freshness(age_steps: int, fresh: bool) -> None:
    assert assignment_is_fresh(claim(3, step=10 - age_steps), 10) is fresh


def test_the_first_election_picks_the_nearest_and_opens_a_term() -> None:
    election = MainHunterElection()
    assert election.elect({2: (0.0, 5.0), 3: (8.0, 5.0)}, TARGET, None, step=7) == 3
    assert (election.main, election.term) == (3, 7)


@pytest.mark.parametrize(
    ("lead_cells", "expected_main", "expected_term"),
    [
        pytest.param(MAIN_SWITCH_MARGIN_CELLS - 0.5, 2, 0, id="within-margin-keeps-incumbent"),
        pytest.param(MAIN_SWITCH_MARGIN_CELLS + 0.5, 3, 1, id="beyond-margin-switches"),
    ],
)
def test_the_incumbent_keeps_the_role_within_the_margin(
    lead_cells: float, expected_main: int, expected_term: int
) -> None:
    election = MainHunterElection()
    assert election.elect({2: (9.0, 5.0), 3: (5.0, 5.0)}, TARGET, None, step=0) == 2
    later = {2: (7.0, 5.0), 3: (7.0 + lead_cells, 5.0)}
    assert election.elect(later, TARGET, None, step=1) == expected_main
    assert election.term == expected_term


@pytest.mark.parametrize(
    ("received_step", "expected_main"),
    [
        pytest.param(4, 3, id="fresh-lower-claim-wins"),
        pytest.param(1, 4, id="stale-claim-ignored"),
    ],
)
def test_a_received_claim_of_a_lower_sysid_becomes_the_incumbent(
    received_step: int, expected_main: int
) -> None:
    election = MainHunterElection()
    positions = {3: (9.4, 5.0), 4: (9.6, 5.0)}  # 4 is nearer, by less than the margin
    assert election.elect(positions, TARGET, None, step=4) == 4
    assert election.elect(positions, TARGET, claim(3, received_step), step=5) == expected_main


def test_a_claim_by_an_unknown_tracker_is_ignored() -> None:
    election = MainHunterElection()
    positions = {3: (5.0, 5.0), 4: (9.5, 5.0)}
    assert election.elect(positions, TARGET, claim(2, step=0), step=0) == 4


def test_the_election_remembers_whom_it_elected_for_as_long_as_an_assignment_is_fresh() -> None:
    election = MainHunterElection()
    election.elect({2: (9.0, 5.0), 3: (0.0, 5.0)}, TARGET, None, step=0)
    for step in range(1, VT_ASSIGNMENT_MAX_AGE_STEPS + 2):
        election.elect({2: (0.0, 5.0), 3: (9.0, 5.0)}, TARGET, None, step=step)
    assert election.elected_since(3, 1)
    assert not election.elected_since(2, 0)  # elected at step 0, forgotten since
    assert not election.elected_since(3, VT_ASSIGNMENT_MAX_AGE_STEPS + 2)


def test_an_incumbent_defending_against_a_rival_of_a_newer_term_renews_its_own() -> None:
    """Followers drop an assignment from an older term than one they obeyed: the main hunter
    that keeps the role against a rival's newer claim must not be left with the older term."""
    election = MainHunterElection()
    positions = {3: (9.4, 5.0), 4: (9.6, 5.0)}
    assert election.elect(positions, TARGET, None, step=2) == 4
    rival = VtAssignment(term=6, main=3, targets={3: (10, 5)}, step=7)
    assert election.elect(positions, TARGET, rival, step=7) == 3  # the lower sysid
    assert election.term == 7
    keep = VtAssignment(term=8, main=4, targets={4: (10, 5)}, step=8)
    positions = {3: (9.0, 5.0), 4: (5.0, 5.0)}  # 3 is now clearly nearer
    assert election.elect(positions, TARGET, keep, step=9) == 3
    assert election.term == 9


def test_a_step_down_forgets_the_incumbency() -> None:
    election = MainHunterElection()
    positions = {2: (8.5, 5.0), 3: (9.0, 5.0)}  # 3 nearer by less than the margin
    assert election.elect({2: (9.0, 5.0), 3: (0.0, 5.0)}, TARGET, None, step=0) == 2
    assert election.elect(positions, TARGET, None, step=1) == 2  # the incumbent keeps it
    election.step_down()
    assert election.main is None
    assert not election.elected_since(2, 0)
    assert election.elect(positions, TARGET, None, step=2) == 3  # afresh: the nearest
    assert election.term == 2


@pytest.mark.parametrize(
    ("positions", "expected"),
    [
        pytest.param({3: (9.0, 5.0), 4: (9.4, 5.0)}, 3, id="near-equal-lower-sysid"),
        pytest.param({3: (9.4, 5.0), 4: (9.0, 5.0)}, 3, id="near-equal-either-view"),
        pytest.param({3: (5.0, 5.0), 4: (9.5, 5.0)}, 4, id="clearly-nearer-wins"),
    ],
)
def test_when_the_incumbent_vanishes_near_equal_survivors_agree(
    positions: dict[int, Point], expected: int
) -> None:
    """Killed mid-chase: two survivors whose views differ by less than the margin must not
    each elect the other (nobody would act as main until the margin broke the tie)."""
    election = MainHunterElection()
    assert election.elect({2: (9.9, 5.0), **positions}, TARGET, None, step=3) == 2
    assert election.elect(positions, TARGET, None, step=4) == expected
