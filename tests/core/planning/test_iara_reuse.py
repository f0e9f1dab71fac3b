"""I-ARA*'s per-call savings: the kept heap, the proven-optimal shortcut, re-hung repairs and
restarts that clear the tree only; each against the oracle and against the variant without it."""

from __future__ import annotations

import random

import pytest

from companion.core.grid import DIAGONAL_COST, INFINITE_COST, STRAIGHT_COST, Cell, Grid
from companion.core.planning.iara_star import IARAStar
from tests.core.planning.oracle import (
    optimal_cost,
    path_problems,
    random_free_cell,
    random_grid,
    random_step,
)


class NoLines(IARAStar):
    """Without the answers from free lines and the last path, and repairing every cut: the
    shortcut and the tree (re-rooted and repaired) answer every call."""

    _use_octile_lines = False
    _use_bound_paths = False
    _restart_on_cut = False


class NoShortcut(NoLines):
    _use_shortcut = False


class FullRekey(NoLines):
    _use_shortcut = False
    _keep_heap = False


class NoRehang(NoLines):
    _use_shortcut = False
    _rehang_orphans = False


def _flip_cells(rng: random.Random, grid: Grid, start: Cell, count: int) -> list[Cell]:
    changed: list[Cell] = []
    for _ in range(count):
        cell = (rng.randrange(grid.width), rng.randrange(grid.height))
        if cell != start and cell not in changed:
            grid.set_blocked([cell], blocked=grid.is_free(cell))
            changed.append(cell)
    return changed


@pytest.mark.parametrize(
    "flips", [pytest.param(False, id="static"), pytest.param(True, id="flips")]
)
@pytest.mark.parametrize("seed", range(40))
def test_kept_heap_expands_exactly_as_a_full_rekey(seed: int, flips: bool) -> None:
    rng = random.Random(seed)
    grid = random_grid(rng, rng.randint(8, 25), rng.randint(8, 25), rng.uniform(0.0, 0.3))
    twin = grid.copy()
    start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
    kept, full = NoShortcut(grid), FullRekey(twin)
    changed: list[Cell] = []
    drifted = 0
    for _ in range(40):
        a = kept.replan(start, goal, changed)
        b = full.replan(start, goal, changed)
        assert (a.status, a.cost, a.expansions, a.path) == (b.status, b.cost, b.expansions, b.path)
        assert a.cost == optimal_cost(grid, start, goal)
        drifted += kept._km > 0
        if a.ok and len(a.path) > 1:
            start = a.path[1]
        goal = random_step(rng, grid, goal)
        if goal == start:
            goal = random_free_cell(rng, grid)
        changed = _flip_cells(rng, grid, start, rng.randint(0, 3)) if flips else []
        twin.set_blocked([c for c in changed if grid.is_blocked(c)], blocked=True)
        twin.set_blocked([c for c in changed if grid.is_free(c)], blocked=False)
    # The heap was kept across goal moves (keys carried the drift), not rebuilt every call.
    assert drifted > 0


def _chase_in_the_open(planner: IARAStar) -> list[int]:
    grid = planner.grid
    start, goal = (0, 5), (6, 5)
    expansions = []
    for _ in range(20):
        plan = planner.replan(start, goal)
        assert plan.cost == optimal_cost(grid, start, goal)
        assert path_problems(grid, plan.path, start, goal) == []
        expansions.append(plan.expansions)
        start, goal = plan.path[1], (goal[0] + 1, goal[1])
    return expansions


def test_shortcut_answers_a_target_running_ahead_without_searching() -> None:
    with_shortcut = _chase_in_the_open(NoLines(Grid(40, 10)))
    assert with_shortcut[0] > 0
    assert with_shortcut[1:] == [0] * 19
    without = _chase_in_the_open(NoShortcut(Grid(40, 10)))
    assert sum(without[1:]) > 0


def test_shortcut_refuses_a_continuation_longer_than_the_octile_distance() -> None:
    grid = Grid(10, 10)
    planner = IARAStar(grid)
    assert planner.replan((0, 0), (4, 0)).cost == 4 * STRAIGHT_COST
    # Along the old path and one step up costs 4 straight steps; with a diagonal, less.
    plan = planner.replan((1, 0), (4, 1))
    assert plan.cost == 2 * STRAIGHT_COST + DIAGONAL_COST == optimal_cost(grid, (1, 0), (4, 1))
    assert (4, 0) not in plan.path  # the search's path, not the extended one


def test_shortcut_rechecks_its_path_when_cells_change() -> None:
    grid = Grid(12, 5)
    planner = IARAStar(grid)
    planner.replan((0, 2), (8, 2))
    changed = grid.set_blocked([(5, 2)])
    plan = planner.replan((1, 2), (9, 2), changed)
    assert (5, 2) not in plan.path
    assert path_problems(grid, plan.path, (1, 2), (9, 2)) == []
    assert plan.cost == optimal_cost(grid, (1, 2), (9, 2))
    assert plan.expansions > 0


def test_changes_seen_during_shortcuts_reach_the_tree() -> None:
    grid = Grid(20, 20)
    planner = IARAStar(grid)
    start, goal = (0, 10), (8, 10)
    plan = planner.replan(start, goal)
    # A wall at x = 17 (open at the bottom row), reported while the shortcut answers: the
    # path along row 10 never reaches it, so the tree has not seen it.
    for rows in (range(0, 4), range(4, 8), range(8, 12), range(12, 16), range(16, 19)):
        start, goal = plan.path[1], (goal[0] + 1, goal[1])
        plan = planner.replan(start, goal, grid.set_blocked([(17, y) for y in rows]))
        assert plan.expansions == 0
    # A goal behind the wall: the search must not fly through the cells it was told of.
    goal = (19, 2)
    plan = planner.replan(start, goal)
    assert path_problems(grid, plan.path, start, goal) == []
    assert plan.cost == optimal_cost(grid, start, goal)


@pytest.mark.parametrize("seed", range(30))
def test_repair_rehangs_broken_states_at_equal_g(seed: int) -> None:
    rng = random.Random(seed)
    grid = random_grid(rng, 25, 25, 0.15)
    start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
    twin = grid.copy()
    rehang, delete = NoShortcut(grid), NoRehang(twin)
    rehung = deleted = 0
    changed: list[Cell] = []
    for _ in range(15):
        a, b = rehang.replan(start, goal, changed), delete.replan(start, goal, changed)
        assert a.cost == b.cost == optimal_cost(grid, start, goal)
        rehung += rehang.last_repaired
        deleted += delete.last_repaired
        changed = [c for c in _flip_cells(rng, grid, start, 3) if c != goal]
        for cell in changed:
            twin.set_blocked([cell], blocked=grid.is_blocked(cell))
        grid.set_blocked([goal], blocked=False)
        twin.set_blocked([goal], blocked=False)
    assert rehung <= deleted


def test_repair_rehangs_at_least_somewhere() -> None:
    # The sum over the seeds above: re-hanging must save deletions on some of them.
    saved = 0
    for seed in range(30):
        rng = random.Random(seed)
        grid = random_grid(rng, 25, 25, 0.15)
        start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
        twin = grid.copy()
        rehang, delete = NoShortcut(grid), NoRehang(twin)
        rehang.replan(start, goal)
        delete.replan(start, goal)
        changed = [c for c in _flip_cells(rng, grid, start, 6) if c != goal]
        for cell in changed:
            twin.set_blocked([cell], blocked=grid.is_blocked(cell))
        rehang.replan(start, goal, changed)
        delete.replan(start, goal, changed)
        saved += delete.last_repaired - rehang.last_repaired
    assert saved > 0


@pytest.mark.parametrize("seed", range(20))
def test_restart_clears_the_tree_in_place(seed: int) -> None:
    rng = random.Random(seed)
    grid = random_grid(rng, 25, 25, 0.2)
    planner = IARAStar(grid)
    start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
    for _ in range(6):
        plan = planner.replan(start, goal)
        assert plan.cost == optimal_cost(grid, start, goal)
        # Off the tree (never expanded): a restart, which must forget every old g.
        start = random_free_cell(rng, grid)
        while planner.v[grid.index(*start)] < INFINITE_COST:
            start = random_free_cell(rng, grid)
    reached = {i for i, value in enumerate(planner.g) if value < INFINITE_COST}
    assert planner._root in reached
    for i in reached - {planner._root}:
        assert planner.bp[i] >= 0  # every reached state hangs in the current tree


@pytest.mark.parametrize(
    ("size", "in_place"),
    [
        pytest.param(400, True, id="small-tree-big-map"),
        pytest.param(12, False, id="tree-fills-map"),
    ],
)
def test_a_restart_walks_a_small_tree_and_reallocates_for_a_big_one(
    size: int, in_place: bool
) -> None:
    grid = Grid(size, size)
    grid.set_blocked([(5, y) for y in range(1, size)])  # no line: every call searches
    planner = NoLines(grid)
    g_list = planner.g
    planner.replan((2, 5), (8, 5))
    planner.replan((8, 9), (9, 9))  # (8, 9) was never expanded: a restart
    assert (planner.g is g_list) is in_place
    reached = {i for i, value in enumerate(planner.g) if value < INFINITE_COST}
    assert all(planner.bp[i] >= 0 for i in reached - {planner._root})
