"""Straight against a brute-force segment/cell intersection check."""

from __future__ import annotations

import random
from fractions import Fraction

import pytest

from companion.core.grid import Grid, octile_cells
from companion.core.planning import PlanStatus, make_planner
from companion.core.planning.straight import Straight, line_cells, supercover
from tests.core.planning.oracle import path_problems, random_free_cell, random_grid


def touches(a: tuple[int, int], b: tuple[int, int], cell: tuple[int, int]) -> bool:
    """Whether the closed segment between the centres of a and b meets the closed cell square.

    Liang–Barsky clipping in exact rationals.
    """
    x0, y0 = Fraction(2 * a[0] + 1, 2), Fraction(2 * a[1] + 1, 2)
    dx, dy = b[0] - a[0], b[1] - a[1]
    lo, hi = Fraction(0), Fraction(1)
    for p, q0, q1 in ((dx, x0 - cell[0], cell[0] + 1 - x0), (dy, y0 - cell[1], cell[1] + 1 - y0)):
        # Need q0 + p t >= 0 and q1 - p t >= 0 for t in [lo, hi].
        if p == 0:
            if q0 < 0 or q1 < 0:
                return False
            continue
        t0, t1 = -q0 / p, q1 / p
        if p < 0:
            t0, t1 = t1, t0
        lo, hi = max(lo, t0), min(hi, t1)
    return lo <= hi


def brute_force_cover(grid: Grid, a: tuple[int, int], b: tuple[int, int]) -> set[tuple[int, int]]:
    return {(x, y) for y in range(grid.height) for x in range(grid.width) if touches(a, b, (x, y))}


@pytest.mark.parametrize("seed", range(80))
def test_supercover_matches_brute_force(seed: int) -> None:
    rng = random.Random(seed)
    grid = Grid(rng.randint(1, 14), rng.randint(1, 14))
    a = (rng.randrange(grid.width), rng.randrange(grid.height))
    b = (rng.randrange(grid.width), rng.randrange(grid.height))
    assert set(supercover(a, b)) == brute_force_cover(grid, a, b)


def test_exact_corner_pass_touches_all_four_cells() -> None:
    assert set(supercover((0, 0), (1, 1))) == {(0, 0), (1, 0), (0, 1), (1, 1)}


@pytest.mark.parametrize("seed", range(150))
def test_straight_agrees_with_the_brute_force_check(seed: int) -> None:
    rng = random.Random(seed)
    grid = random_grid(rng, rng.randint(6, 25), rng.randint(6, 25), rng.uniform(0.0, 0.15))
    start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
    plan = make_planner("straight", grid).replan(start, goal)
    clear = not any(grid.is_blocked(c) for c in brute_force_cover(grid, start, goal))
    line = line_cells(start, goal)
    legal = grid.path_cost(line) is not None
    assert plan.expansions == 0
    if clear and legal:
        assert plan.status is PlanStatus.OK
        assert plan.path == tuple(line)
        assert path_problems(grid, plan.path, start, goal) == []
        assert plan.cost == grid.path_cost(plan.path)
        if start != goal:
            assert plan.cost is not None
            assert plan.bound == pytest.approx(plan.cost / octile_cells(start, goal))
    else:
        assert plan.status is PlanStatus.NO_PATH
        assert plan.path == ()


def test_line_cells_lie_on_the_supercover() -> None:
    rng = random.Random(1)
    for _ in range(300):
        a = (rng.randrange(30), rng.randrange(30))
        b = (rng.randrange(30), rng.randrange(30))
        assert set(line_cells(a, b)) <= set(supercover(a, b))


def test_grazing_a_blocked_corner_counts_as_crossing() -> None:
    # The segment (0.5, 0.5)-(2.5, 2.5) passes exactly through the lattice point (2, 2), the
    # top-left corner of cell (2, 1), and through no other point of that cell.
    grid = Grid(3, 3, [(2, 1)])
    planner = make_planner("straight", grid)
    assert (2, 1) in set(supercover((0, 0), (2, 2)))
    plan = planner.replan((0, 0), (2, 2))
    assert plan.status is PlanStatus.NO_PATH
    assert isinstance(planner, Straight)
    assert planner.last_blocking_cell == (2, 1)


def test_diagonal_step_cutting_a_corner_off_the_segment_is_refused() -> None:
    # At x = 1 the segment is at y = 1.0 exactly (a cell edge); halves round up to row 1.
    line = line_cells((0, 0), (2, 1))
    assert line == [(0, 0), (1, 1), (2, 1)]
    # (0, 1) is a side cell of the first diagonal step but the segment misses it.
    assert (0, 1) not in set(supercover((0, 0), (2, 1)))
    grid = Grid(3, 2, [(0, 1)])
    plan = make_planner("straight", grid).replan((0, 0), (2, 1))
    assert plan.status is PlanStatus.NO_PATH


def test_open_line_and_trivial_plan() -> None:
    planner = make_planner("straight", Grid(10, 10))
    plan = planner.replan((0, 0), (9, 3))
    assert plan.ok
    assert len(plan.path) == 10
    assert planner.replan((4, 4), (4, 4)).path == ((4, 4),)
