"""Free octile lines: shortest paths read off the map, and the planners' answers from them."""

from __future__ import annotations

import random

import pytest

from companion.core.grid import Cell, Grid
from companion.core.planning import make_planner
from companion.core.planning.mtdstar_lite import MTDStarLite
from companion.core.planning.mtdstar_repair import RESTART_OWED_MOVES
from companion.core.planning.octile_line import free_octile_line
from tests.core.planning.oracle import optimal_cost, path_problems, random_free_cell, random_grid


def _cells(grid: Grid, ids: tuple[int, ...]) -> list[Cell]:
    return [grid.cell(i) for i in ids]


@pytest.mark.parametrize("seed", range(200))
def test_a_line_found_is_a_legal_shortest_path(seed: int) -> None:
    rng = random.Random(seed)
    grid = random_grid(rng, rng.randint(3, 20), rng.randint(3, 20), rng.uniform(0.0, 0.35))
    a, b = random_free_cell(rng, grid), random_free_cell(rng, grid)
    if a == b:
        return
    ids = free_octile_line(grid, grid.index(*a), grid.index(*b))
    if ids is None:
        return
    path = _cells(grid, ids)
    assert path_problems(grid, path, a, b) == []
    assert grid.heuristic(ids[0], ids[-1]) == optimal_cost(grid, a, b)


@pytest.mark.parametrize("seed", range(100))
def test_on_an_open_map_there_is_always_a_line(seed: int) -> None:
    rng = random.Random(seed)
    grid = Grid(rng.randint(2, 30), rng.randint(2, 30))
    a, b = random_free_cell(rng, grid), random_free_cell(rng, grid)
    if a == b:
        return
    ids = free_octile_line(grid, grid.index(*a), grid.index(*b))
    assert ids is not None
    assert path_problems(grid, _cells(grid, ids), a, b) == []


@pytest.mark.parametrize(
    ("blocked", "expected"),
    [
        pytest.param([(1, 1)], [(0, 0), (1, 0), (2, 0), (3, 1), (4, 2)], id="straight-first"),
        pytest.param([(3, 0)], [(0, 0), (1, 1), (2, 2), (3, 2), (4, 2)], id="diagonal-first"),
        pytest.param([(1, 1), (3, 0)], None, id="both-shapes-blocked"),
        # The first diagonal squeezes between two blocked corner cells: not a legal move.
        pytest.param([(1, 0), (0, 1), (2, 0)], None, id="corner-cut"),
    ],
)
def test_the_two_shapes_and_the_corner_rule(
    blocked: list[Cell], expected: list[Cell] | None
) -> None:
    grid = Grid(6, 4)
    grid.set_blocked(blocked)
    ids = free_octile_line(grid, grid.index(0, 0), grid.index(4, 2))
    assert (None if ids is None else _cells(grid, ids)) == expected


def test_a_single_run_is_tried_once() -> None:
    grid = Grid(6, 1)
    grid.set_blocked([(3, 0)])
    assert free_octile_line(grid, grid.index(0, 0), grid.index(5, 0)) is None


@pytest.mark.parametrize("name", ["mtdstar", "iara"])
def test_planners_answer_a_chase_in_the_open_without_a_search(name: str) -> None:
    grid = Grid(60, 20)
    planner = make_planner(name, grid)
    tracker, target = (0, 0), (9, 12)
    for _ in range(30):
        plan = planner.replan(tracker, target)
        assert plan.expansions == 0
        assert plan.cost == optimal_cost(grid, tracker, target)
        tracker, target = plan.path[1], (target[0] + 1, target[1])


@pytest.mark.parametrize("name", ["mtdstar", "iara"])
def test_cells_sensed_during_line_answers_are_repaired_by_the_next_search(name: str) -> None:
    grid = Grid(30, 12)
    planner = make_planner(name, grid)
    tracker, target = (0, 6), (12, 6)
    # A search first, so there is a tree to keep up to date.
    grid.set_blocked([(6, y) for y in range(3, 10)])
    first = planner.replan(tracker, target, [(6, y) for y in range(3, 10)])
    assert first.expansions > 0
    # Sensed away from the path while the target's line is clear: answered from lines.
    tracker, target = (8, 2), (14, 2)
    far_off = grid.set_blocked([(20, 8), (21, 8)])
    plan = planner.replan(tracker, target, far_off)
    assert plan.expansions == 0
    # A wall across the next line: the search must repair what it was not told about yet.
    wall = grid.set_blocked([(11, y) for y in range(0, 6)])
    tracker, target = (9, 2), (22, 8)
    plan = planner.replan(tracker, target, wall)
    assert plan.cost == optimal_cost(grid, tracker, target)
    assert path_problems(grid, plan.path, tracker, target) == []


def test_every_line_answer_counts_as_a_root_move_the_tree_owes() -> None:
    grid = Grid(40, 12)
    planner = MTDStarLite(grid)
    wall = grid.set_blocked([(5, y) for y in range(9)])
    first = planner.replan((0, 2), (30, 2), wall)
    assert first.expansions > 0
    # The tracker flies the path while every tick is answered from a line to a target ahead.
    beyond = [cell for cell in first.path if cell[0] > 6]
    for tracker in beyond[:RESTART_OWED_MOVES]:
        assert planner.replan(tracker, (tracker[0] + 3, tracker[1])).expansions == 0
    # However far it went meanwhile, the next search starts afresh instead of deleting the
    # old tree state by state.
    tracker = beyond[RESTART_OWED_MOVES]
    assert planner._in_tree(grid.index(*tracker), grid.index(0, 2))
    plan = planner.replan(tracker, (3, 2))  # behind the wall: no line
    assert plan.cost == optimal_cost(grid, tracker, (3, 2))
    assert plan.expansions > 0
    assert planner.restarts == 1
