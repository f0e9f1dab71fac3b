"""Test oracle for the planners: plain Dijkstra and random scenario generators."""

from __future__ import annotations

import heapq
import random

from companion.core.grid import INFINITE_COST, Cell, Grid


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
