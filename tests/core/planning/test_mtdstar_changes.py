"""MT-D* Lite repairs obstacles that appear and clear again (``[map.changes]``): every repaired
plan costs what a fresh search on the same grid finds, and what the Dijkstra oracle says."""

from __future__ import annotations

import random
from collections.abc import Sequence

import pytest

from companion.core.grid import Cell, Grid
from companion.core.planning import PlanStatus
from companion.core.planning.mtdstar_lite import MTDStarLite
from tests.core.planning.oracle import (
    optimal_cost,
    random_free_cell,
    random_grid,
    random_step,
)


class BlockedOnlyRepair(MTDStarLite):
    """A mutant that repairs cells that became blocked and ignores those that cleared."""

    def _repair(self, changed_cells: Sequence[Cell]) -> None:
        super()._repair([c for c in changed_cells if self.grid.is_blocked(c)])


def _changing_episode(
    seed: int, steps: int = 30, make: type[MTDStarLite] = MTDStarLite
) -> list[str]:
    """A pursuit where cells on and near the path appear for a few steps and clear again; some
    appear and clear between two calls (listed twice, no net change). Returns the failures."""
    rng = random.Random(seed)
    grid = random_grid(rng, rng.randint(8, 24), rng.randint(8, 24), rng.uniform(0.0, 0.25))
    start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
    planner = make(grid)
    clearing: dict[int, list[Cell]] = {}
    changed: list[Cell] = []
    path: tuple[Cell, ...] = ()
    failures: list[str] = []
    for step in range(steps):
        plan = planner.replan(start, goal, changed)
        fresh = MTDStarLite(grid.copy()).replan(start, goal)
        optimum = optimal_cost(grid, start, goal)
        where = f"seed {seed} step {step} {start}->{goal}"
        if plan.status is not fresh.status or plan.cost != fresh.cost or plan.cost != optimum:
            failures.append(f"{where}: {plan.status} {plan.cost}, fresh {fresh.cost}, {optimum}")
        if plan.ok and grid.path_cost(plan.path) != plan.cost:
            failures.append(f"{where}: the path does not cost what the plan says")
        if plan.ok:
            path = plan.path
        if len(path) > 1 and path[0] == start:
            start = path[min(rng.randint(1, 2), len(path) - 1)]
            path = path[path.index(start) :]
        goal = random_step(rng, grid, goal)
        changed = []
        for cell in clearing.pop(step, []):
            changed += grid.set_blocked((cell,), blocked=False)
        for _ in range(rng.randint(0, 3)):
            pool = list(path[1:-1]) if path and rng.random() < 0.7 else []
            cell = rng.choice(pool) if pool else random_free_cell(rng, grid)
            if cell in (start, goal) or grid.is_blocked(cell):
                continue
            changed += grid.set_blocked((cell,))
            if rng.random() < 0.2:  # gone again before the planner hears of it
                changed += grid.set_blocked((cell,), blocked=False)
            else:
                clearing.setdefault(step + rng.randint(1, 6), []).append(cell)
    return failures


@pytest.mark.parametrize("seed", range(25))
def test_appearing_and_clearing_obstacles_are_repaired_exactly(seed: int) -> None:
    assert _changing_episode(seed) == []


def test_the_episodes_catch_a_repair_that_ignores_cleared_cells() -> None:
    caught = next((s for s in range(25) if _changing_episode(s, make=BlockedOnlyRepair)), None)
    assert caught is not None, "the episodes no longer exercise cells that clear"


def test_a_wall_that_clears_reopens_the_short_way() -> None:
    grid = Grid(9, 7)
    planner = MTDStarLite(grid)
    assert planner.replan((0, 3), (8, 3)).cost == 80000
    wall = [(4, y) for y in range(7)]
    sealed = planner.replan((0, 3), (8, 3), grid.set_blocked(wall))
    assert sealed.status is PlanStatus.NO_PATH
    gap = grid.set_blocked([(4, 3)], blocked=False)
    assert planner.replan((1, 3), (8, 3), gap).cost == 70000
    gone = grid.set_blocked(wall, blocked=False)
    plan = planner.replan((1, 2), (8, 5), gone)
    assert plan.cost == optimal_cost(grid, (1, 2), (8, 5))
