"""The float multi-source Dijkstra: octile lengths, detours round obstacles, nearest source."""

from __future__ import annotations

import math

import pytest

from companion.core.grid import Cell, Grid
from companion.core.strategies.geodesic import geodesic_field

SQRT2 = math.sqrt(2.0)


@pytest.mark.parametrize(
    ("goal", "want"),
    [((5, 0), 5.0), ((3, 3), 3 * SQRT2), ((5, 2), 3.0 + 2 * SQRT2), ((0, 0), 0.0)],
    ids=["straight", "diagonal", "mixed", "source"],
)
def test_open_grid_distances_are_octile(goal: Cell, want: float) -> None:
    field = geodesic_field(Grid(8, 8), [(0, 0)])
    assert field.distance(goal) == pytest.approx(want)
    assert field.owner_of(goal) == 0


def test_a_wall_makes_the_path_go_round_it() -> None:
    # a wall at x = 2 from y = 0 to 3: from (0, 0) to (4, 0) round its top end at y = 4
    grid = Grid(6, 6, [(2, y) for y in range(4)])
    field = geodesic_field(grid, [(0, 0)])
    straight = 4.0
    assert field.distance((4, 0)) > straight + 4
    assert math.isinf(field.distance((2, 0)))  # blocked cells are never entered


def test_no_corner_cutting_between_two_diagonal_blocks() -> None:
    grid = Grid(3, 3, [(1, 0), (0, 1)])
    assert geodesic_field(grid, [(0, 0)]).distance((1, 1)) == math.inf


def test_each_cell_belongs_to_its_nearest_source_ties_to_the_first() -> None:
    field = geodesic_field(Grid(9, 1), [(0, 0), (8, 0)])
    assert [field.owner_of((x, 0)) for x in range(9)] == [0, 0, 0, 0, 0, 1, 1, 1, 1]
    assert field.distance((4, 0)) == 4.0


def test_a_source_on_a_blocked_cell_still_spreads() -> None:
    grid = Grid(3, 1, [(0, 0)])
    assert geodesic_field(grid, [(0, 0)]).distance((2, 0)) == 2.0


def test_off_map_cells_and_sources() -> None:
    field = geodesic_field(Grid(3, 3), [(1, 1)])
    assert field.distance((5, 5)) == math.inf
    assert field.owner_of((-1, 0)) == -1
    with pytest.raises(ValueError, match="off the"):
        geodesic_field(Grid(3, 3), [(3, 0)])
