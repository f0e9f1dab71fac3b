"""Whole-map grid distances and the clairvoyant capture bound."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.distance import clairvoyant_bound_steps, distance_field
from companion.core.grid import INFINITE_COST, Grid, octile_cells


def _bellman_ford(grid: Grid, source: tuple[int, int]) -> dict[tuple[int, int], int]:
    cells = [(x, y) for x in range(grid.width) for y in range(grid.height) if grid.is_free((x, y))]
    dist = dict.fromkeys(cells, INFINITE_COST)
    dist[source] = 0
    changed = True
    while changed:
        changed = False
        for a in cells:
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    b = (a[0] + dx, a[1] + dy)
                    cost = grid.step_cost(a, b)
                    if cost is not None and dist[a] + cost < dist[b]:
                        dist[b] = dist[a] + cost
                        changed = True
    return dist


def test_open_grid_distance_is_octile() -> None:
    grid = Grid(15, 9)
    field = distance_field(grid, (2, 3))
    for x in range(15):
        for y in range(9):
            assert field[grid.index(x, y)] == octile_cells((2, 3), (x, y))


@pytest.mark.parametrize("seed", range(5), ids=lambda s: f"seed{s}")
def test_matches_bellman_ford_on_random_walls(seed: int) -> None:
    rng = np.random.default_rng(seed)
    blocked = rng.random((10, 12)) < 0.3
    blocked[0, 0] = False
    grid = Grid.from_array(blocked)
    field = distance_field(grid, (0, 0))
    oracle = _bellman_ford(grid, (0, 0))
    for cell, d in oracle.items():
        assert field[grid.index(*cell)] == d


def test_clairvoyant_bound_on_open_field() -> None:
    grid = Grid(60, 5)
    # Target from cell 10 eastwards at 1 cell/step; tracker at cell 0 with twice the speed.
    track = [(10.5 + k, 2.5) for k in range(40)]
    bound = clairvoyant_bound_steps(grid, {2: (0, 2)}, {2: 2.0}, track, capture_radius_cells=1.0)
    # The target is 10 + k cells away at step k; (10 + k - 1) / 2 <= k → k >= 9.
    assert bound == 9.0


def test_the_bound_flies_around_a_corner_at_any_angle() -> None:
    # Around cell (1, 1) from (0.5, 0.5) to (2.5, 2.5): sqrt(10) ≈ 3.162 flyable, where the old
    # bound's 8-connected distance (4.0 / 1.0824 ≈ 3.696) was more than any flight needs.
    grid = Grid(4, 4, [(1, 1)])
    track = [(2.5, 2.5)] * 10
    bound = clairvoyant_bound_steps(grid, {2: (0, 0)}, {2: 0.8}, track, capture_radius_cells=0.1)
    # (sqrt(10) - 0.1) / 0.8 ≈ 3.83 → step 4; the old formula said (3.696 - 0.1) / 0.8 → step 5.
    assert bound == 4.0


def test_a_capture_across_a_thin_wall_counts() -> None:
    # The target rests against the far side of a one-cell wall: a tracker at the near side is
    # within the capture radius (Euclidean) after 2.5 cells, long before it could fly round.
    grid = Grid(7, 6, [(3, 0), (3, 1), (3, 2)])
    track = [(4.0, 1.5)] * 10
    bound = clairvoyant_bound_steps(grid, {2: (0, 1)}, {2: 1.0}, track, capture_radius_cells=1.0)
    assert bound == 3.0


def test_a_fast_target_passing_a_slow_tracker_between_two_steps_counts() -> None:
    # At 4 cells per step the target is 2.1 cells away at steps 1 and 2 but 0.7 away at t = 1.5,
    # where a tracker at 0.2 cells per step can close the remaining 0.2: step 2 is possible.
    grid = Grid(20, 6)
    track = [(0.5 + 4.0 * k, 2.8) for k in range(5)]
    bound = clairvoyant_bound_steps(grid, {2: (6, 3)}, {2: 0.2}, track, capture_radius_cells=0.5)
    assert bound is not None
    assert bound <= 2.0


def test_clairvoyant_bound_none_when_unreachable() -> None:
    grid = Grid(10, 3, [(5, 0), (5, 1), (5, 2)])
    track = [(8.5, 1.5)] * 20
    assert clairvoyant_bound_steps(grid, {2: (0, 1)}, {2: 1.0}, track, 1.0) is None
