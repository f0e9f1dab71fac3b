"""Behaviour every search planner shares: trivial plans, no path, determinism, budgets."""

from __future__ import annotations

import itertools
import random

import pytest

from companion.core.grid import Grid
from companion.core.planning import Budget, PlanStatus, make_planner
from tests.core.planning.oracle import optimal_cost, path_problems, random_free_cell, random_grid

SEARCH_PLANNERS = [
    pytest.param("astar", id="astar"),
    pytest.param("mtdstar", id="mtdstar"),
    pytest.param("iara", id="iara"),
]


@pytest.mark.parametrize("name", SEARCH_PLANNERS)
def test_start_equals_goal(name: str) -> None:
    planner = make_planner(name, Grid(6, 6))
    plan = planner.replan((2, 3), (2, 3))
    assert (plan.status, plan.path, plan.cost, plan.expansions) == (PlanStatus.OK, ((2, 3),), 0, 0)
    # ... also in the middle of a pursuit, and the next call is still right.
    planner.replan((0, 0), (5, 5))
    assert planner.replan((4, 4), (4, 4)).path == ((4, 4),)
    assert planner.replan((4, 4), (0, 5)).cost == optimal_cost(planner.grid, (4, 4), (0, 5))


@pytest.mark.parametrize("name", SEARCH_PLANNERS)
def test_blocked_target_is_no_path_without_search(name: str) -> None:
    plan = make_planner(name, Grid(8, 8, [(7, 7)])).replan((0, 0), (7, 7))
    assert (plan.status, plan.path, plan.cost, plan.expansions) == (
        PlanStatus.NO_PATH,
        (),
        None,
        0,
    )


@pytest.mark.parametrize("name", SEARCH_PLANNERS)
def test_walled_in_target_is_no_path_once_open_empties(name: str) -> None:
    # The tracker's side holds 3x3 = 9 cells; the target is sealed off on the other side.
    walls = [(x, 3) for x in range(4)] + [(3, y) for y in range(4)]
    planner = make_planner(name, Grid(40, 40, walls))
    plan = planner.replan((0, 0), (30, 30))
    assert plan.status is PlanStatus.NO_PATH
    assert plan.expansions <= 9 + 1
    # The target moving about on the far side costs (almost) nothing more.
    plan = planner.replan((0, 0), (31, 30))
    assert plan.status is PlanStatus.NO_PATH
    assert plan.expansions <= 9 + 1


@pytest.mark.parametrize("name", SEARCH_PLANNERS)
def test_two_fresh_planners_agree_exactly(name: str) -> None:
    rng = random.Random(11)
    grid = random_grid(rng, 25, 25, 0.2)
    cells = [random_free_cell(rng, grid) for _ in range(12)]
    first, second = make_planner(name, grid), make_planner(name, grid)
    for a, b in itertools.pairwise(cells):
        assert first.replan(a, b) == second.replan(a, b)


@pytest.mark.parametrize("name", SEARCH_PLANNERS)
def test_tiny_budget_then_repeated_calls_reach_the_optimum(name: str) -> None:
    rng = random.Random(0)
    grid = random_grid(rng, 25, 25, 0.25)
    grid.set_blocked([(0, 0), (24, 24)], blocked=False)
    optimum = optimal_cost(grid, (0, 0), (24, 24))
    planner = make_planner(name, grid)
    statuses = []
    for _ in range(2000):
        plan = planner.replan((0, 0), (24, 24), budget=Budget(max_expansions=3))
        statuses.append(plan.status)
        if plan.ok and plan.bound == 1.0:
            break
    assert statuses[0] is PlanStatus.BUDGET_EXHAUSTED
    assert plan.ok
    assert plan.bound == 1.0
    assert plan.cost == optimum
    assert path_problems(grid, plan.path, (0, 0), (24, 24)) == []


@pytest.mark.parametrize("name", SEARCH_PLANNERS)
def test_reset_forgets_the_search(name: str) -> None:
    rng = random.Random(5)
    grid = random_grid(rng, 20, 20, 0.2)
    a, b = random_free_cell(rng, grid), random_free_cell(rng, grid)
    planner = make_planner(name, grid)
    fresh = make_planner(name, grid).replan(a, b)
    planner.replan(b, a)
    planner.reset()
    assert planner.replan(a, b) == fresh


@pytest.mark.parametrize("name", SEARCH_PLANNERS)
def test_time_budget_uses_only_the_injected_clock(name: str) -> None:
    readings = iter(range(10**6))

    def clock() -> float:
        return float(next(readings))

    grid = Grid(60, 60, [(30, y) for y in range(59)])
    planner = make_planner(name, grid)
    plan = planner.replan((0, 0), (59, 0), budget=Budget(time_s=2.5, clock=clock))
    # Deadline read at 0 -> 2.5; then reads 1, 2, 3 at every 64th expansion: stop at 128.
    assert plan.status is PlanStatus.BUDGET_EXHAUSTED
    assert plan.expansions == 128
    plan = planner.replan((0, 0), (59, 0))
    assert plan.ok
    assert plan.cost == optimal_cost(grid, (0, 0), (59, 0))
