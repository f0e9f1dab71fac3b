"""MT-D* Lite's answers without a search: proven paths, and the owed deletions and restarts."""

from __future__ import annotations

import copy
import random

import pytest

from companion.core.grid import Cell, Grid
from companion.core.planning import PlanStatus
from companion.core.planning.mtdstar_lite import MTDStarLite
from companion.core.planning.mtdstar_repair import RESTART_OWED_MOVES
from tests.core.planning.oracle import optimal_cost, random_free_cell, random_grid, random_step


class Proving(MTDStarLite):
    """The tree's own proofs, without the answers from free lines and from the last path
    that would come first."""

    _use_octile_lines = False
    _use_bound_paths = False


class AlwaysSearch(MTDStarLite):
    _skip_proofs = True
    # The same tree: owed deletions done, never a fresh start (a fresh search may break a tie
    # the other way, and which of the equally short paths it returns is no error).
    _restart_owed_moves = 1 << 30


def test_a_trailing_pursuit_is_answered_without_searching() -> None:
    grid = Grid(60, 5)
    planner = Proving(grid)
    expansions = []
    for tick in range(40):
        tracker, target = (tick, 2), (tick + 9, 2)
        plan = planner.replan(tracker, target)
        assert plan.cost == optimal_cost(grid, tracker, target)
        expansions.append(plan.expansions)
    assert expansions[0] > 0
    assert expansions[1:] == [0] * 39
    # The owed deletions of the moves along the proofs made the next search start afresh.
    plan = planner.replan((40, 2), (45, 0))
    assert plan.cost == optimal_cost(grid, (40, 2), (45, 0))
    assert planner.restarts == 1


def test_few_owed_moves_are_deleted_not_restarted() -> None:
    grid = Grid(40, 5)
    planner = Proving(grid)
    for tick in range(RESTART_OWED_MOVES - 1):
        planner.replan((tick, 2), (tick + 9, 2))
    plan = planner.replan((RESTART_OWED_MOVES - 1, 2), (RESTART_OWED_MOVES + 3, 0))
    assert plan.expansions > 0
    assert planner.restarts == 0
    assert planner.last_deleted > 0


@pytest.mark.parametrize("seed", range(150))
def test_a_proven_path_is_the_path_the_search_returns(seed: int) -> None:
    """Whenever a call is answered by a proof, a copy of the planner made before it and made
    to search from the same tree returns the same path and cost."""
    rng = random.Random(seed)
    grid = random_grid(rng, rng.randint(6, 22), rng.randint(6, 22), rng.uniform(0.0, 0.3))
    tracker, target = random_free_cell(rng, grid), random_free_cell(rng, grid)
    planner = Proving(grid)
    for _ in range(40):
        changed: list[Cell] = []
        if rng.random() < 0.3:
            cell = random_free_cell(rng, grid)
            if cell not in (tracker, target):
                changed = grid.set_blocked([cell])
        searching = copy.deepcopy(planner)
        searching.__class__ = AlwaysSearch
        plan = planner.replan(tracker, target, changed)
        if planner._last_proof is not None and plan.path[0] != plan.path[-1]:
            reference = searching.replan(tracker, target, changed)
            assert (plan.path, plan.cost) == (reference.path, reference.cost)
        if plan.status is PlanStatus.OK and len(plan.path) > 1:
            tracker = plan.path[1]
        target = random_step(rng, grid, target)
        if tracker == target:
            target = random_free_cell(rng, grid)


def test_the_proofs_answer_many_ticks_of_random_pursuits() -> None:
    answered = searched = 0
    for seed in range(60):
        rng = random.Random(seed)
        grid = random_grid(rng, 20, 20, 0.1)
        tracker, target = random_free_cell(rng, grid), random_free_cell(rng, grid)
        planner = Proving(grid)
        for _ in range(30):
            plan = planner.replan(tracker, target)
            answered += plan.expansions == 0
            searched += plan.expansions > 0
            if plan.status is PlanStatus.OK and len(plan.path) > 1:
                tracker = plan.path[1]
            target = random_step(rng, grid, target)
            if tracker == target:
                target = random_free_cell(rng, grid)
    assert answered > searched / 2
