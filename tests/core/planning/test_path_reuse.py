"""Answering a call from the last path (``path_reuse``): only when it provably stays shortest,
for both incremental planners, and against the oracle with the reuse on and off."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from companion.core.grid import DIAGONAL_COST, STRAIGHT_COST, Cell, Grid
from companion.core.planning.base import Planner
from companion.core.planning.iara_star import IARAStar
from companion.core.planning.mtdstar_lite import MTDStarLite
from companion.core.planning.path_reuse import MAX_ADVANCE_CELLS, MAX_SPLICE_CELLS, ReusedPath
from tests.core.planning.oracle import episode_failures, optimal_cost, path_problems


class MTDStarNoReuse(MTDStarLite):
    _reuse_path = False


PLANNERS = [
    pytest.param(MTDStarLite, id="mtdstar"),
    pytest.param(IARAStar, id="iara"),
]


def _walled_grid() -> Grid:
    # A wall at x = 6 from y = 0 to y = 7 on a 14 x 10 map: row 2 to row 2 must go round it.
    return Grid(14, 10, [(6, y) for y in range(8)])


@pytest.mark.parametrize("make", PLANNERS)
def test_a_target_running_ahead_in_the_open_needs_no_search(
    make: Callable[[Grid], Planner],
) -> None:
    grid = Grid(40, 10)
    planner = make(grid)
    start, goal = (0, 5), (6, 5)
    expansions = []
    for _ in range(20):
        plan = planner.replan(start, goal)
        assert plan.cost == optimal_cost(grid, start, goal)
        assert path_problems(grid, plan.path, start, goal) == []
        expansions.append(plan.expansions)
        start, goal = plan.path[1], (goal[0] + 1, goal[1])
    assert expansions[0] > 0
    assert expansions[1:] == [0] * 19


@pytest.mark.parametrize("make", PLANNERS)
def test_a_target_coming_back_along_a_detour_needs_no_search(
    make: Callable[[Grid], Planner],
) -> None:
    grid = _walled_grid()
    planner = make(grid)
    first = planner.replan((0, 2), (12, 2))
    open_cost = optimal_cost(Grid(14, 10), (0, 2), (12, 2))
    assert first.cost is not None
    assert open_cost is not None
    assert first.cost > open_cost  # not the octile distance
    start, goal = first.path[2], first.path[-2]
    plan = planner.replan(start, goal)
    assert plan.expansions == 0
    assert plan.path == first.path[2:-1]
    assert plan.cost == optimal_cost(grid, start, goal)


@pytest.mark.parametrize("make", PLANNERS)
def test_a_freed_cell_ends_the_subpath_answer(make: Callable[[Grid], Planner]) -> None:
    grid = _walled_grid()
    planner = make(grid)
    first = planner.replan((0, 2), (12, 2))
    gap = grid.set_blocked([(6, 2)], blocked=False)
    plan = planner.replan(first.path[1], (12, 2), gap)
    assert plan.expansions > 0
    assert plan.cost is not None
    assert first.cost is not None
    assert plan.cost == optimal_cost(grid, first.path[1], (12, 2))
    assert plan.cost < first.cost
    # Once searched again, the new path is proven shortest and answers the next call.
    again = planner.replan(plan.path[1], (12, 2))
    assert again.expansions == 0
    assert again.cost == optimal_cost(grid, plan.path[1], (12, 2))


@pytest.mark.parametrize("make", PLANNERS)
def test_a_cell_blocked_on_the_path_forces_a_search(make: Callable[[Grid], Planner]) -> None:
    grid = Grid(20, 6)
    planner = make(grid)
    planner.replan((0, 3), (10, 3))
    changed = grid.set_blocked([(6, 3)])
    plan = planner.replan((1, 3), (11, 3), changed)
    assert plan.expansions > 0
    assert (6, 3) not in plan.path
    assert plan.cost == optimal_cost(grid, (1, 3), (11, 3))


@pytest.mark.parametrize("make", PLANNERS)
def test_a_cell_blocked_beside_the_path_keeps_the_answer(make: Callable[[Grid], Planner]) -> None:
    grid = Grid(20, 6)
    planner = make(grid)
    planner.replan((0, 3), (10, 3))
    changed = grid.set_blocked([(6, 0)])
    plan = planner.replan((1, 3), (11, 3), changed)
    assert plan.expansions == 0
    assert plan.cost == optimal_cost(grid, (1, 3), (11, 3))


def _path_on(grid: Grid, cells: list[Cell]) -> ReusedPath:
    reused = ReusedPath(grid)
    cost = grid.path_cost(cells)
    assert cost is not None
    reused.remember([grid.index(*c) for c in cells], tuple(cells), cost, shortest=True)
    return reused


def test_a_start_beyond_the_first_cells_is_not_answered() -> None:
    grid = Grid(20, 3)
    cells = [(x, 1) for x in range(12)]
    reused = _path_on(grid, cells)
    far = grid.index(MAX_ADVANCE_CELLS, 1)
    assert reused.follow(far, grid.index(11, 1), ()) is None
    near = grid.index(MAX_ADVANCE_CELLS - 1, 1)
    assert reused.follow(near, grid.index(11, 1), ()) == (
        tuple(cells[MAX_ADVANCE_CELLS - 1 :]),
        (12 - MAX_ADVANCE_CELLS) * STRAIGHT_COST,
    )


def test_a_goal_two_cells_beyond_the_end_is_answered_by_a_line() -> None:
    grid = Grid(20, 3)
    reused = _path_on(grid, [(x, 1) for x in range(6)])
    answer = reused.follow(grid.index(1, 1), grid.index(7, 1), ())
    assert answer == (tuple((x, 1) for x in range(1, 8)), 6 * STRAIGHT_COST)


def test_an_extension_off_the_octile_distance_is_redrawn_as_a_line() -> None:
    grid = Grid(20, 5)
    # Straight east then one step north-east: one more north is not a shortest way from
    # (1, 1) to (6, 3), which takes two diagonals. The path is kept to (4, 1) and a line
    # with both diagonals completes it.
    cells = [*((x, 1) for x in range(6)), (6, 2)]
    answer = _path_on(grid, cells).follow(grid.index(1, 1), grid.index(6, 3), ())
    assert answer is not None
    path, cost = answer
    assert cost == optimal_cost(grid, (1, 1), (6, 3)) == 3 * STRAIGHT_COST + 2 * DIAGONAL_COST
    assert path_problems(grid, path, (1, 1), (6, 3)) == []
    assert path[:4] == tuple(cells[1:5])


def test_a_line_through_an_obstacle_is_not_answered() -> None:
    # The path along row 1 stays on an octile-distance way to (6, 3) up to (4, 1); the line on
    # from there, two diagonals, crosses the blocked (5, 2).
    grid = Grid(20, 5, [(5, 2)])
    reused = _path_on(grid, [(x, 1) for x in range(9)])
    assert reused.follow(grid.index(1, 1), grid.index(6, 3), ()) is None


def test_a_line_longer_than_the_splice_limit_is_not_answered() -> None:
    grid = Grid(30, 30)
    reused = _path_on(grid, [(x, 0) for x in range(6)])
    # The path to (5, 0) is kept, then the line east would be one cell longer than allowed.
    t = grid.index(6 + MAX_SPLICE_CELLS, 0)
    assert reused.follow(grid.index(1, 0), t, ()) is None


@pytest.mark.parametrize("seed", range(40))
def test_mtdstar_without_reuse_still_matches_the_oracle(seed: int) -> None:
    assert episode_failures(MTDStarNoReuse, seed, flips=True, budgets=True, jumps=True) == []
