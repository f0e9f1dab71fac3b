"""A* against the Dijkstra oracle, plus its edge cases and budget behaviour."""

from __future__ import annotations

import random

import pytest

from companion.core.grid import Grid
from companion.core.planning import Budget, PlanStatus, make_planner
from tests.core.planning.oracle import (
    optimal_cost,
    path_problems,
    random_free_cell,
    random_grid,
)


@pytest.mark.parametrize("seed", range(120))
def test_astar_matches_dijkstra(seed: int) -> None:
    rng = random.Random(seed)
    grid = random_grid(rng, rng.randint(6, 25), rng.randint(6, 25), rng.uniform(0.0, 0.35))
    planner = make_planner("astar", grid)
    for _ in range(3):
        start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
        plan = planner.replan(start, goal)
        optimum = optimal_cost(grid, start, goal)
        if optimum is None:
            assert plan.status is PlanStatus.NO_PATH
            continue
        assert plan.status is PlanStatus.OK
        assert path_problems(grid, plan.path, start, goal) == []
        assert plan.cost == grid.path_cost(plan.path) == optimum
        assert plan.bound == 1.0


def test_start_equals_goal() -> None:
    plan = make_planner("astar", Grid(5, 5)).replan((2, 2), (2, 2))
    assert (plan.status, plan.path, plan.cost, plan.expansions) == (PlanStatus.OK, ((2, 2),), 0, 0)


def test_blocked_goal_is_no_path_without_search() -> None:
    plan = make_planner("astar", Grid(5, 5, [(4, 4)])).replan((0, 0), (4, 4))
    assert plan.status is PlanStatus.NO_PATH
    assert plan.expansions == 0
    assert plan.path == ()
    assert plan.cost is None


def test_walled_in_tracker_expands_only_its_pocket() -> None:
    # The tracker sits in a 2x2 pocket; the search must end when the open list empties.
    walls = [(x, 2) for x in range(3)] + [(2, y) for y in range(3)]
    plan = make_planner("astar", Grid(30, 30, walls)).replan((0, 0), (29, 29))
    assert plan.status is PlanStatus.NO_PATH
    assert plan.expansions == 4


def test_larger_g_tie_breaking_expands_only_the_path_on_an_empty_grid() -> None:
    plan = make_planner("astar", Grid(100, 100)).replan((0, 0), (99, 60))
    assert plan.status is PlanStatus.OK
    assert plan.expansions == len(plan.path) - 1


def test_same_inputs_give_the_same_path() -> None:
    rng = random.Random(7)
    grid = random_grid(rng, 25, 25, 0.2)
    start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
    first = make_planner("astar", grid).replan(start, goal)
    second = make_planner("astar", grid).replan(start, goal)
    assert first == second


def test_off_map_cells_are_refused() -> None:
    planner = make_planner("astar", Grid(5, 5))
    with pytest.raises(ValueError, match="start"):
        planner.replan((5, 0), (1, 1))
    with pytest.raises(ValueError, match="goal"):
        planner.replan((0, 0), (-1, 1))


def test_expansion_budget_resumes_the_same_search() -> None:
    rng = random.Random(0)
    grid = random_grid(rng, 25, 25, 0.25)
    grid.set_blocked([(0, 0), (24, 24)], blocked=False)
    optimum = optimal_cost(grid, (0, 0), (24, 24))
    assert optimum is not None
    planner = make_planner("astar", grid)
    total = 0
    for _ in range(1000):
        plan = planner.replan((0, 0), (24, 24), budget=Budget(max_expansions=5))
        total += plan.expansions
        if plan.status is not PlanStatus.BUDGET_EXHAUSTED:
            break
        assert plan.expansions == 5
        assert plan.path == ()
    assert plan.status is PlanStatus.OK
    assert plan.cost == optimum
    # Resuming means the pieces add up to one search, not to many restarts.
    assert total == make_planner("astar", grid).replan((0, 0), (24, 24)).expansions


def test_budget_resume_restarts_when_the_grid_changed() -> None:
    grid = Grid(20, 20)
    planner = make_planner("astar", grid)
    assert planner.replan((0, 0), (19, 0), budget=Budget(max_expansions=3)).status is (
        PlanStatus.BUDGET_EXHAUSTED
    )
    # A wall the caller forgot to report: the occupancy check still forces a restart.
    grid.set_blocked([(10, y) for y in range(19)])
    plan = planner.replan((0, 0), (19, 0))
    assert plan.status is PlanStatus.OK
    assert plan.cost == optimal_cost(grid, (0, 0), (19, 0))


def test_time_budget_reads_the_injected_clock() -> None:
    ticks = iter(range(10**6))

    def clock() -> float:
        return float(next(ticks))

    grid = Grid(60, 60, [(30, y) for y in range(59)])
    planner = make_planner("astar", grid)
    plan = planner.replan((0, 0), (59, 0), budget=Budget(time_s=2.5, clock=clock))
    assert plan.status is PlanStatus.BUDGET_EXHAUSTED
    # The clock reads 0 for the deadline (2.5), then 1, 2 and 3 every 64 expansions.
    assert plan.expansions == 2 * 64
