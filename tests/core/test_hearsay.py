"""Hearsay obstacles: own sensing overrules them, and reports alone never cut off the target."""

from __future__ import annotations

import pytest

from companion.core.grid import Grid, connected
from companion.core.hearsay import HearsayLedger
from companion.core.observation import ReportedCells

WALL = tuple((5, y) for y in range(8))  # a full-height wall at x = 5 of a 10x8 map


@pytest.fixture
def belief() -> Grid:
    return Grid(10, 8)


def test_a_wall_of_reports_that_cuts_off_the_target_is_refused(belief: Grid) -> None:
    ledger = HearsayLedger(belief)
    changed = ledger.apply_reports([ReportedCells(3, WALL)], (1, 1), (1, 1), (8, 4))
    assert changed == []
    assert belief.blocked_count() == 0
    assert ledger.drops == {"disconnects": len(WALL)}


def test_only_the_reporter_whose_batch_cuts_off_is_refused(belief: Grid) -> None:
    ledger = HearsayLedger(belief)
    honest = ReportedCells(2, ((2, 2), (2, 3)))
    forger = ReportedCells(4, WALL)
    changed = ledger.apply_reports([forger, honest], (1, 1), (1, 1), (8, 4))
    assert sorted(changed) == [(2, 2), (2, 3)]
    assert ledger.hearsay == {(2, 2), (2, 3)}
    assert connected(belief, (1, 1), (8, 4))


def test_without_a_target_reports_are_applied(belief: Grid) -> None:
    ledger = HearsayLedger(belief)
    assert len(ledger.apply_reports([ReportedCells(3, WALL)], (1, 1), (1, 1), None)) == len(WALL)


def test_sensed_free_clears_hearsay_and_wins_over_later_reports(belief: Grid) -> None:
    ledger = HearsayLedger(belief)
    ledger.apply_reports([ReportedCells(3, ((4, 4), (6, 6)))], (1, 1), (1, 1), None)
    assert ledger.own_free([(4, 4), (0, 0), (99, 99)]) == [(4, 4)]
    assert belief.is_free((4, 4))
    assert belief.is_blocked((6, 6))
    ledger.apply_reports([ReportedCells(3, ((4, 4),))], (1, 1), (1, 1), None)
    assert belief.is_free((4, 4))
    assert ledger.drops == {"seen_free": 1}


def test_own_sensing_makes_a_cell_evidence_that_free_space_does_not_clear(belief: Grid) -> None:
    ledger = HearsayLedger(belief)
    ledger.apply_reports([ReportedCells(3, ((4, 4),))], (1, 1), (1, 1), None)
    belief.apply_sensed([(4, 4)])
    ledger.own_blocked([(4, 4)])
    assert ledger.own_free([(4, 4)]) == []
    assert belief.is_blocked((4, 4))


def test_a_report_on_our_own_cell_is_dropped(belief: Grid) -> None:
    ledger = HearsayLedger(belief)
    assert ledger.apply_reports([ReportedCells(3, ((1, 1),))], (1, 1), (1, 1), None) == []
    assert ledger.drops == {"own_cell": 1}
