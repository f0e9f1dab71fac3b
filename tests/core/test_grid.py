"""Grid: ids, moves without corner cutting, integer costs, octile heuristic, sensing updates."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.grid import (
    DIAGONAL_COST,
    DIAGONAL_EXTRA,
    STRAIGHT_COST,
    Cell,
    Grid,
    connected,
    find_free_cell,
    nearest_free_cell,
    octile_cells,
)


def test_index_round_trip_covers_every_cell() -> None:
    grid = Grid(7, 5)
    ids = {grid.index(x, y) for x in range(7) for y in range(5)}
    assert len(ids) == 35
    for x in range(7):
        for y in range(5):
            assert grid.cell(grid.index(x, y)) == (x, y)


def test_from_array_is_indexed_y_then_x() -> None:
    array = np.zeros((3, 4), dtype=bool)
    array[2, 1] = True  # y = 2, x = 1
    grid = Grid.from_array(array)
    assert (grid.width, grid.height) == (4, 3)
    assert grid.is_blocked((1, 2))
    assert not grid.is_blocked((2, 1))
    assert np.array_equal(grid.to_array(), array)


def test_cells_off_the_map_are_blocked() -> None:
    grid = Grid(3, 3)
    for cell in [(-1, 0), (0, -1), (3, 0), (0, 3)]:
        assert grid.is_blocked(cell)


def test_open_cell_has_eight_moves_with_integer_costs() -> None:
    grid = Grid(3, 3)
    moves = sorted(grid.neighbours(grid.index(1, 1)))
    assert len(moves) == 8
    assert sorted(c for _, c in moves) == [STRAIGHT_COST] * 4 + [DIAGONAL_COST] * 4


@pytest.mark.parametrize(
    ("blocked", "diagonal_allowed"),
    [
        pytest.param([], True, id="both-sides-free"),
        pytest.param([(1, 0)], False, id="east-side-blocked"),
        pytest.param([(0, 1)], False, id="north-side-blocked"),
        pytest.param([(1, 0), (0, 1)], False, id="squeeze-between-walls"),
    ],
)
def test_diagonal_needs_both_side_cells_free(
    blocked: list[tuple[int, int]], diagonal_allowed: bool
) -> None:
    grid = Grid(2, 2, blocked)
    targets = {grid.cell(j) for j, _ in grid.neighbours(grid.index(0, 0))}
    assert ((1, 1) in targets) is diagonal_allowed
    assert (grid.step_cost((0, 0), (1, 1)) is not None) is diagonal_allowed
    # The graph is symmetric: the reverse move follows the same rule.
    assert (grid.step_cost((1, 1), (0, 0)) is not None) is diagonal_allowed


def test_blocked_cell_has_no_edges() -> None:
    grid = Grid(3, 3, [(1, 1)])
    assert list(grid.neighbours(grid.index(1, 1))) == []
    assert all(grid.cell(j) != (1, 1) for j, _ in grid.neighbours(grid.index(0, 0)))


def test_heuristic_matches_octile_and_open_grid_distance() -> None:
    grid = Grid(20, 20)
    a, b = (2, 3), (17, 8)
    assert grid.heuristic(grid.index(*a), grid.index(*b)) == octile_cells(a, b)
    # 15 east, 5 north: 5 diagonals and 10 straight moves on an empty grid.
    assert octile_cells(a, b) == 5 * DIAGONAL_COST + 10 * STRAIGHT_COST


def test_apply_sensed_returns_only_changed_cells() -> None:
    grid = Grid(5, 5, [(2, 2)])
    changed = grid.apply_sensed([(2, 2), (3, 3), (3, 3)])
    assert changed == [(3, 3)]
    assert grid.is_blocked((3, 3))
    assert grid.set_blocked([(3, 3)], blocked=False) == [(3, 3)]
    assert grid.is_free((3, 3))


def test_apply_sensed_rejects_cells_off_the_map() -> None:
    with pytest.raises(ValueError, match="outside"):
        Grid(5, 5).apply_sensed([(5, 0)])


def test_path_cost_rejects_illegal_steps() -> None:
    grid = Grid(4, 4, [(1, 0)])
    assert grid.path_cost([(0, 0), (0, 1), (1, 2)]) == STRAIGHT_COST + DIAGONAL_COST
    assert grid.path_cost([(0, 0), (1, 1)]) is None  # cuts the corner of (1, 0)
    assert grid.path_cost([(0, 0), (2, 0)]) is None  # not a single move


def test_copy_is_independent() -> None:
    grid = Grid(4, 4)
    other = grid.copy()
    other.apply_sensed([(1, 1)])
    assert grid.is_free((1, 1))


@pytest.mark.parametrize(
    ("cell", "blocked", "expected"),
    [
        pytest.param((2, 2), [], (2, 2), id="free"),
        pytest.param((2, 2), [(2, 2)], (2, 1), id="ring1-scan-order"),
        pytest.param((-3, 2), [], (0, 2), id="clamped"),
        pytest.param(
            (2, 2), [(x, y) for x in range(1, 4) for y in range(0, 4)], (0, 2), id="ring2"
        ),
    ],
)
def test_nearest_free_cell(cell: Cell, blocked: list[Cell], expected: Cell) -> None:
    assert nearest_free_cell(Grid(6, 6, blocked), cell) == expected


def test_nearest_free_cell_on_a_full_grid_raises() -> None:
    with pytest.raises(ValueError, match="no free cell"):
        nearest_free_cell(Grid(2, 2, [(0, 0), (0, 1), (1, 0), (1, 1)]), (0, 0))


def test_diagonal_extra_is_what_a_diagonal_adds_to_a_straight_move() -> None:
    assert octile_cells((0, 0), (3, 1)) == 3 * STRAIGHT_COST + DIAGONAL_EXTRA
    assert STRAIGHT_COST + DIAGONAL_EXTRA == DIAGONAL_COST


def test_find_free_cell_is_none_on_a_full_grid_where_nearest_free_cell_raises() -> None:
    full = Grid(3, 2, [(x, y) for x in range(3) for y in range(2)])
    assert find_free_cell(full, (1, 1)) is None
    with pytest.raises(ValueError, match="no free cell"):
        nearest_free_cell(full, (1, 1))
    assert find_free_cell(Grid(3, 2, [(0, 0)]), (-5, -5)) == (1, 0)


@pytest.mark.parametrize(
    ("blocked", "a", "b", "joined"),
    [
        pytest.param([], (0, 0), (3, 3), True, id="open"),
        pytest.param([(2, y) for y in range(4)], (0, 0), (3, 3), False, id="full-wall"),
        pytest.param([(2, y) for y in range(3)], (0, 0), (3, 3), True, id="wall-with-a-gap"),
        pytest.param([(0, 1), (1, 0)], (0, 0), (1, 1), False, id="no-corner-cutting"),
        pytest.param([(3, 3)], (0, 0), (3, 3), False, id="blocked-end"),
    ],
)
def test_connected_follows_the_planners_moves(
    blocked: list[Cell], a: Cell, b: Cell, joined: bool
) -> None:
    assert connected(Grid(4, 4, blocked), a, b) is joined
