"""Test oracle for the planners: plain Dijkstra and random scenario generators."""

from __future__ import annotations

import heapq
import random
from collections.abc import Callable, Sequence
from itertools import pairwise

from companion.core.grid import INFINITE_COST, Cell, Grid
from companion.core.planning import UNLIMITED, Budget, Planner, PlanStatus


def dijkstra(grid: Grid, source: Cell) -> dict[Cell, int]:
    """Exact cost from ``source`` to every reachable cell (the graph is undirected)."""
    start = grid.index(*source)
    dist = {start: 0}
    heap = [(0, start)]
    while heap:
        d, u = heapq.heappop(heap)
        if d != dist[u]:
            continue
        for v, cost in grid.neighbours(u):
            nd = d + cost
            if nd < dist.get(v, INFINITE_COST):
                dist[v] = nd
                heapq.heappush(heap, (nd, v))
    return {grid.cell(i): d for i, d in dist.items()}


def optimal_cost(grid: Grid, start: Cell, goal: Cell) -> int | None:
    """The oracle's shortest-path cost, or None when the goal is unreachable."""
    return dijkstra(grid, start).get(goal)


def random_grid(rng: random.Random, width: int, height: int, density: float) -> Grid:
    """A grid with each cell blocked independently with probability ``density``."""
    blocked = [(x, y) for y in range(height) for x in range(width) if rng.random() < density]
    return Grid(width, height, blocked)


def random_free_cell(rng: random.Random, grid: Grid) -> Cell:
    """A uniformly random free cell (the grid must have one)."""
    free = [(x, y) for y in range(grid.height) for x in range(grid.width) if grid.is_free((x, y))]
    return rng.choice(free)


def random_step(rng: random.Random, grid: Grid, cell: Cell) -> Cell:
    """One random legal move (or staying put when boxed in), as a moving target does."""
    options = [cell]
    i = grid.index(*cell)
    options += [grid.cell(j) for j, _ in grid.neighbours(i)]
    return rng.choice(options)


def path_problems(grid: Grid, path: tuple[Cell, ...], start: Cell, goal: Cell) -> list[str]:
    """Why ``path`` is not a legal start→goal path on ``grid`` (empty when it is)."""
    if not path:
        return ["empty path"]
    problems = []
    if path[0] != start:
        problems.append(f"path starts at {path[0]}, not {start}")
    if path[-1] != goal:
        problems.append(f"path ends at {path[-1]}, not {goal}")
    if any(grid.is_blocked(c) for c in path):
        problems.append("path enters a blocked cell")
    if grid.path_cost(path) is None:
        problems.append("path has an illegal step (jump or corner cut)")
    return problems


def anytime_problems(where: str, published: Sequence[tuple[int, float]], optimum: int) -> list[str]:
    """Check every (cost, bound) an anytime planner published in this episode."""
    problems = []
    for cost, bound in published:
        if cost > bound * optimum * (1 + 1e-12):
            problems.append(f"{where}: published cost {cost} > bound {bound} * {optimum}")
        if bound == 1.0 and cost != optimum:
            problems.append(f"{where}: published bound 1 with cost {cost} != {optimum}")
    for (cost_a, bound_a), (cost_b, bound_b) in pairwise(published):
        if cost_b > cost_a or bound_b > bound_a:
            problems.append(f"{where}: published ({cost_a}, {bound_a}) then ({cost_b}, {bound_b})")
    return problems


def episode_failures(
    make: Callable[[Grid], Planner],
    seed: int,
    *,
    steps: int = 30,
    flips: bool = False,
    exact: bool = True,
    budgets: bool = False,
    jumps: bool = False,
    head_on: bool = False,
) -> list[str]:
    """Run one random pursuit episode and check every plan against the Dijkstra oracle.

    The map is 6–25 cells per side with 0–35 % blocked; the target random-walks (a new target
    appears when it is caught), the tracker advances 1–3 cells along each plan, and with
    ``flips`` 1–4 cells flip on half the ticks (random cells or cells on the current path,
    both directions). With ``budgets`` some calls get a tiny expansion budget; with ``jumps``
    the tracker is sometimes displaced off its path to a random free cell; with ``head_on`` the
    target mostly steps onto the plan's last cell but one (it comes towards the tracker along
    the plan, the case ``bound_path`` answers). Exact planners must return the optimum; the
    others ``cost <= bound * optimum``. Returns the failures.
    """
    rng = random.Random(seed)
    width, height = rng.randint(6, 25), rng.randint(6, 25)
    grid = random_grid(rng, width, height, rng.uniform(0.0, 0.35))
    start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
    planner = make(grid)
    changed: list[Cell] = []
    failures: list[str] = []
    path: tuple[Cell, ...] = ()
    for step in range(steps):
        where = f"seed {seed} step {step} {start}->{goal}"
        budget = UNLIMITED
        if budgets and rng.random() < 0.4:
            budget = Budget(max_expansions=rng.choice((rng.randint(1, 40), rng.randint(20, 200))))
        try:
            plan = planner.replan(start, goal, changed, budget)
        except RuntimeError as error:
            return [*failures, f"{where}: raised {error}"]
        optimum = optimal_cost(grid, start, goal)
        if plan.status is PlanStatus.BUDGET_EXHAUSTED:
            if budget is UNLIMITED:
                failures.append(f"{where}: budget exhausted without a budget")
        elif optimum is None:
            if plan.status is not PlanStatus.NO_PATH:
                failures.append(f"{where}: {plan.status} but the goal is unreachable")
        elif plan.status is not PlanStatus.OK:
            failures.append(f"{where}: {plan.status} but the optimum is {optimum}")
        elif problems := path_problems(grid, plan.path, start, goal):
            failures.append(f"{where}: {problems}")
        elif plan.cost != grid.path_cost(plan.path):
            failures.append(f"{where}: cost {plan.cost} != path cost {grid.path_cost(plan.path)}")
        elif exact and plan.cost != optimum:
            failures.append(f"{where}: cost {plan.cost} != optimum {optimum}")
        elif not exact and plan.cost is not None and plan.cost > plan.bound * optimum * (1 + 1e-12):
            failures.append(f"{where}: cost {plan.cost} > bound {plan.bound} * {optimum}")
        elif not exact:
            failures += anytime_problems(where, getattr(planner, "published", ()), optimum)
        if plan.ok:
            path = plan.path
        if jumps and rng.random() < 0.2:
            start = random_free_cell(rng, grid)
            path = ()
        elif len(path) > 1 and path[0] == start:
            start = path[min(rng.randint(1, 3), len(path) - 1)]
            path = path[path.index(start) :]
        if head_on and len(path) > 2 and rng.random() < 0.7:
            goal = path[-2]
        else:
            goal = random_step(rng, grid, goal)
        if goal == start:
            goal = random_free_cell(rng, grid)
        changed = []
        if flips and rng.random() < 0.5:
            for _ in range(rng.randint(1, 4)):
                if path and rng.random() < 0.5:
                    cell = rng.choice(path)
                else:
                    cell = (rng.randrange(width), rng.randrange(height))
                if cell == start or cell in changed:
                    continue
                grid.set_blocked([cell], blocked=grid.is_free(cell))
                changed.append(cell)
    return failures
