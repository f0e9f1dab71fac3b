"""Paths proven by the last answer: the bounded search, the memory, and the planners' use."""

from __future__ import annotations

import random

import pytest

from companion.core.grid import Cell, Grid
from companion.core.planning import Plan, PlanStatus, make_planner
from companion.core.planning.astar import AStar
from companion.core.planning.bound_path import BEND_MARGIN, PathMemory, path_within
from tests.core.planning.oracle import (
    optimal_cost,
    path_problems,
    random_free_cell,
    random_grid,
)

UNLIMITED_VISITS = 1 << 30


def _cells(grid: Grid, ids: tuple[int, ...]) -> tuple[Cell, ...]:
    return tuple(grid.cell(i) for i in ids)


@pytest.mark.parametrize("seed", range(200))
def test_path_within_finds_a_path_at_the_distance_and_none_below(seed: int) -> None:
    rng = random.Random(seed)
    grid = random_grid(rng, rng.randint(3, 20), rng.randint(3, 20), rng.uniform(0.0, 0.35))
    a, b = random_free_cell(rng, grid), random_free_cell(rng, grid)
    distance = optimal_cost(grid, a, b)
    if a == b or distance is None:
        return
    s, t = grid.index(*a), grid.index(*b)
    guide = [grid.index(*c) for c in AStar(grid).replan(a, b).path]
    # An unhelpful guide must not matter for what is found, only for how fast.
    if rng.random() < 0.5:
        guide = guide[::-1]
    ids, cost, _ = path_within(grid, grid.moves, guide, s, t, distance, UNLIMITED_VISITS)
    assert ids is not None
    assert cost == distance == grid.path_cost(_cells(grid, ids))
    assert path_problems(grid, _cells(grid, ids), a, b) == []
    none, _, _ = path_within(grid, grid.moves, guide, s, t, distance - 1, UNLIMITED_VISITS)
    assert none is None


def test_path_within_gives_up_after_its_visits() -> None:
    grid = Grid(30, 30, [(15, y) for y in range(29)])
    s, t = grid.index(0, 0), grid.index(29, 0)
    distance = optimal_cost(grid, (0, 0), (29, 0))
    assert distance is not None
    found, _, visits = path_within(grid, grid.moves, [], s, t, distance, 10)
    assert found is None
    assert visits == 10
    found, _, _ = path_within(grid, grid.moves, [], s, t, distance, UNLIMITED_VISITS)
    assert found is not None


def _plan(grid: Grid, ids: tuple[int, ...], cost: int) -> Plan:
    return Plan(PlanStatus.OK, _cells(grid, ids), cost, 0, 1.0, "test")


class Forgetless(PathMemory):
    """A mutant that keeps its answer when a cell is freed (a freed cell can shorten paths)."""

    def note_changes(self, changed_cells: object) -> None:
        """Ignore the changed cells, so the last answer outlives a freed cell."""


def head_on_failures(
    seed: int, memory_type: type[PathMemory] = PathMemory
) -> tuple[list[str], int, int]:
    """A head-on pursuit answered from the memory where it can; ``(failures, answers, bent)``.

    The target steps onto the plan's last cell but one, the tracker onto its second; cells on
    and near the plan become blocked, and now and then a blocked cell becomes free.
    """
    rng = random.Random(seed)
    grid = random_grid(rng, rng.randint(8, 30), rng.randint(8, 30), rng.uniform(0.0, 0.25))
    start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
    memory = memory_type(grid)
    failures: list[str] = []
    answers = bent = 0
    for step in range(40):
        changed: list[Cell] = []
        plan = AStar(grid).replan(start, goal)
        if plan.status is not PlanStatus.OK or len(plan.path) < 3:
            start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
            memory.remember(Plan(PlanStatus.NO_PATH, (), None, 0, 1.0, "test"))
            continue
        memory.remember(plan)
        path = plan.path
        start, goal = path[1], path[-2] if rng.random() < 0.8 else path[-1]
        for _ in range(rng.randint(0, 3)):
            cell = rng.choice(path[2:-2] or path)
            x, y = cell[0] + rng.randint(-1, 1), cell[1] + rng.randint(-1, 1)
            if grid.in_bounds((x, y)) and (x, y) not in (start, goal):
                changed += grid.set_blocked([(x, y)], blocked=True)
        if rng.random() < 0.3:
            blocked = [
                (x, y)
                for y in range(grid.height)
                for x in range(grid.width)
                if grid.is_blocked((x, y)) and (x, y) not in changed
            ]
            if blocked:
                changed += grid.set_blocked([rng.choice(blocked)], blocked=False)
        memory.note_changes(changed)
        if start == goal:
            continue
        found = memory.answer(grid.index(*start), grid.index(*goal), BEND_MARGIN, 1 << 30)
        if found is None:
            continue
        ids, cost, visits = found
        answers += 1
        bent += visits > 0
        where = f"seed {seed} step {step} {start}->{goal}"
        cells = _cells(grid, ids)
        if problems := path_problems(grid, cells, start, goal):
            failures.append(f"{where}: {problems}")
        elif cost != grid.path_cost(cells) or cost != optimal_cost(grid, start, goal):
            failures.append(f"{where}: cost {cost}, optimum {optimal_cost(grid, start, goal)}")
        memory.remember(_plan(grid, ids, cost))
    return failures, answers, bent


@pytest.mark.parametrize("seed", range(150))
def test_memory_answers_are_shortest_paths(seed: int) -> None:
    assert head_on_failures(seed)[0] == []


def test_memory_answers_often_and_bends_around_new_obstacles() -> None:
    results = [head_on_failures(seed) for seed in range(150)]
    answers = sum(r[1] for r in results)
    bent = sum(r[2] for r in results)
    # Not vacuous: the episodes reach both kinds of answer many times.
    assert answers > 1000
    assert bent > 100


def test_a_memory_that_keeps_its_answer_across_a_freed_cell_is_caught() -> None:
    assert any(head_on_failures(seed, Forgetless)[0] for seed in range(150))


def test_a_freed_cell_drops_the_memory() -> None:
    # A wall with a gap at the far end: the path goes round it, then the wall opens nearby.
    grid = Grid(12, 8, [(6, y) for y in range(7)])
    memory = PathMemory(grid)
    plan = AStar(grid).replan((0, 0), (11, 0))
    memory.remember(plan)
    s, t = grid.index(*plan.path[1]), grid.index(*plan.path[-2])
    assert memory.answer(s, t, BEND_MARGIN, 1 << 30) is not None
    memory.note_changes(grid.set_blocked([(6, 1)], blocked=False))
    assert memory.answer(s, t, BEND_MARGIN, 1 << 30) is None


@pytest.mark.parametrize(
    "plan",
    [
        pytest.param(Plan(PlanStatus.OK, ((0, 0), (1, 0), (2, 0)), 20000, 0, 1.5, "t"), id="ε>1"),
        pytest.param(Plan(PlanStatus.BUDGET_EXHAUSTED, (), None, 5, 1.0, "t"), id="budget"),
    ],
)
def test_only_optimal_plans_are_remembered(plan: Plan) -> None:
    grid = Grid(5, 1)
    memory = PathMemory(grid)
    memory.remember(AStar(grid).replan((0, 0), (4, 0)))
    memory.remember(plan)
    assert memory.answer(grid.index(1, 0), grid.index(3, 0), BEND_MARGIN, 1 << 30) is None


@pytest.mark.parametrize("name", ["mtdstar", "iara"])
def test_the_planners_answer_a_cut_path_without_a_search(name: str) -> None:
    # The first answer is the free line (0,0)→(3,3)→(30,3). Then (5,3) is sensed: both line
    # shapes from the tracker's next cell are blocked ((15,1) stops the straight-first one),
    # but the diagonals can be taken in another order just before the block, at the same
    # cost, so the planner bends the last path there instead of searching.
    grid = Grid(31, 6, [(15, 1)])
    planner = make_planner(name, grid)
    first = planner.replan((0, 0), (30, 3))
    assert first.path[:5] == ((0, 0), (1, 1), (2, 2), (3, 3), (4, 3))
    changed = grid.set_blocked([(5, 3)], blocked=True)
    start, goal = first.path[1], first.path[-2]
    plan = planner.replan(start, goal, changed)
    # The last path less its first (diagonal) and last (straight) move.
    assert plan.cost == optimal_cost(grid, start, goal) == first.cost - 14142 - 10000
    assert path_problems(grid, plan.path, start, goal) == []
    assert plan.path[12:] == first.path[13:-1]
    assert 0 < plan.expansions <= 4 * (2 * BEND_MARGIN + 2)
