"""The one obey rule of every strategy: which received assignments a support tracker flies."""

from __future__ import annotations

import pytest

from companion.core.grid import Grid
from companion.core.plausibility.obey_rule import ObeyRule
from companion.core.vtbt import VtAssignment

US, MAIN, OTHER = 3, 2, 4


def plan(
    term: int = 5, step: int = 10, main: int = MAIN, us: tuple[int, int] | None = (10, 8)
) -> VtAssignment:
    targets = {MAIN: (10, 5), OTHER: (10, 2)}
    if us is not None:
        targets[US] = us
    return VtAssignment(term=term, main=main, targets=targets, step=step)


def always(main: int, step: int) -> bool:
    return True


def rule() -> ObeyRule:
    return ObeyRule(US, Grid(20, 12), min_separation_cells=1.5)


def test_a_fresh_plan_of_the_elected_main_is_obeyed() -> None:
    r = rule()
    assert r.obeys(plan(), 11, always)
    assert r.drops == {}


@pytest.mark.parametrize(
    ("received", "step", "elected", "reason"),
    [
        pytest.param(plan(step=5), 11, True, "stale", id="stale"),
        pytest.param(plan(step=12), 11, True, "stale", id="from-the-future"),
        pytest.param(plan(), 11, False, "not_elected_main", id="not-our-main"),
        pytest.param(plan(us=None), 11, True, "no_slot", id="no-slot"),
        pytest.param(plan(us=(30, 3)), 11, True, "no_slot", id="slot-off-the-map"),
        pytest.param(plan(us=(10, 5)), 11, True, "slots_too_close", id="onto-the-main"),
    ],
)
def test_the_others_are_counted_by_reason(
    received: VtAssignment, step: int, elected: bool, reason: str
) -> None:
    r = rule()
    assert not r.obeys(received, step, lambda main, since: elected)
    assert r.drops == {reason: 1}


def test_after_a_newer_term_an_older_one_is_never_obeyed_again() -> None:
    r = rule()
    assert r.obeys(plan(term=7), 11, always)
    assert not r.obeys(plan(term=6, step=11), 11, always)
    assert r.drops == {"older_term": 1}
    assert r.obeys(plan(term=7, step=11), 11, always)


def test_our_own_plan_is_neither_obeyed_nor_counted() -> None:
    r = rule()
    assert not r.obeys(plan(main=US), 11, always)
    assert r.drops == {}
