"""The range sensor model: rays against a grid and back to obstacle cells."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.grid import Grid
from companion.core.sensing import (
    SECTORS,
    cast_ray,
    cast_rays,
    cells_from_rays,
    free_cells_from_rays,
)


@pytest.mark.parametrize(
    ("bearing_deg", "expected"),
    [
        pytest.param(0.0, 2.5, id="north"),
        pytest.param(90.0, 3.5, id="east"),
        pytest.param(180.0, None, id="south-leaves-map"),
        pytest.param(270.0, None, id="west-out-of-range"),
    ],
)
def test_cast_ray_distance_to_first_blocked_cell(
    bearing_deg: float, expected: float | None
) -> None:
    grid = Grid(20, 20, [(5, 8), (9, 5)])
    # From the centre of (5, 5): north hits (5, 8) at y = 8, east hits (9, 5) at x = 9.
    distance = cast_ray(grid, 5.5, 5.5, bearing_deg, max_range_cells=5.0)
    if expected is None:
        assert distance is None
    else:
        assert distance == pytest.approx(expected)


def test_rays_round_trip_to_the_cells_they_hit() -> None:
    blocked = [(6, 9), (10, 6), (3, 3), (7, 7)]
    grid = Grid(20, 20, blocked)
    distances = cast_rays(grid, 6.5, 6.5, max_range_cells=6.0)
    assert len(distances) == SECTORS
    seen = cells_from_rays(6.5, 6.5, distances, width=20, height=20)
    assert seen <= set(blocked)
    assert {(6, 9), (10, 6), (7, 7)} <= seen


def test_cells_from_rays_survives_centimetre_rounding() -> None:
    grid = Grid(20, 20, [(6, 9)])
    exact = cast_ray(grid, 6.5, 6.5, 0.0, 6.0)
    assert exact is not None
    short = exact - 0.002  # 1 cm short on 5 m cells
    assert cells_from_rays(6.5, 6.5, [short], increment_deg=5.0) == {(6, 9)}


def test_cells_from_rays_ignores_bad_values_and_off_map_hits() -> None:
    distances: list[float | None] = [float("nan"), -1.0, None, 50.0]
    assert cells_from_rays(1.0, 1.0, distances, width=10, height=10) == set()


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    fx=st.floats(0.0, 0.999),
    fy=st.floats(0.0, 0.999),
    cm_per_cell=st.sampled_from([None, 100.0, 500.0]),
)
def test_no_scan_marks_a_free_cell(
    seed: int, fx: float, fy: float, cm_per_cell: float | None
) -> None:
    # Rays that end within a hair of a block's corner used to be pushed past it into the
    # free cell beside it: a phantom obstacle shared with every peer.
    rng = np.random.default_rng(seed)
    blocked_mask = rng.random((12, 12)) < 0.3
    blocked_mask[6, 6] = False
    grid = Grid.from_array(blocked_mask)
    x, y = 6 + fx, 6 + fy
    distances = cast_rays(grid, x, y, max_range_cells=6.0)
    if cm_per_cell is not None:  # what OBSTACLE_DISTANCE's whole centimetres leave of them
        distances = [None if d is None else round(d * cm_per_cell) / cm_per_cell for d in distances]
    seen = cells_from_rays(x, y, distances, width=12, height=12)
    phantoms = {c for c in seen if not blocked_mask[c[1], c[0]]}
    assert not phantoms


def test_a_hit_beside_a_corner_never_marks_the_free_neighbour() -> None:
    # East-south-east onto the west face of (5, 5), a thousandth of a cell above its corner:
    # pushing the hit on along the ray crossed y = 5 into the free cell (5, 4). So close to a
    # corner the ray cannot tell which cell it hit, and marks none (other rays see the block).
    grid = Grid(12, 12, [(5, 5)])
    bearing_deg = 95.0
    theta = math.radians(bearing_deg)
    t = 2.5 / math.sin(theta)
    x, y = 2.5, 5.001 - t * math.cos(theta)
    distance = cast_ray(grid, x, y, bearing_deg, 6.0)
    assert distance == pytest.approx(t)
    assert cells_from_rays(x, y, [distance], angle_offset_deg=bearing_deg) == set()
    # a little higher up the face the hit is unambiguous
    y_face = 5.05 - t * math.cos(theta)
    distance = cast_ray(grid, x, y_face, bearing_deg, 6.0)
    assert cells_from_rays(x, y_face, [distance], angle_offset_deg=bearing_deg) == {(5, 5)}


def test_free_cells_are_the_cells_a_ray_crossed_before_its_hit() -> None:
    grid = Grid(20, 20, [(5, 8)])
    north = [cast_ray(grid, 5.5, 5.5, 0.0, 5.0)]
    free = free_cells_from_rays(5.5, 5.5, north, 5.0, increment_deg=360.0)
    assert free == {(5, 5), (5, 6), (5, 7)}


def test_a_ray_with_no_hit_frees_its_cells_up_to_range_and_on_the_map() -> None:
    free = free_cells_from_rays(1.5, 1.5, [None], 3.0, increment_deg=360.0, width=3, height=3)
    assert free == {(1, 1), (1, 2)}


@settings(max_examples=60, deadline=None)
@given(
    obstacles=st.sets(st.tuples(st.integers(0, 11), st.integers(0, 11)), max_size=40),
    fx=st.floats(0.05, 0.95),
    fy=st.floats(0.05, 0.95),
)
def test_no_scan_frees_a_blocked_cell(
    obstacles: set[tuple[int, int]], fx: float, fy: float
) -> None:
    obstacles.discard((6, 6))
    grid = Grid(12, 12, obstacles)
    x, y = 6 + fx, 6 + fy
    rays = [round(d, 2) if d is not None else None for d in cast_rays(grid, x, y, 6.0)]
    free = free_cells_from_rays(x, y, rays, 6.0, width=12, height=12)
    assert not any(grid.is_blocked(c) for c in free)
    assert not free & cells_from_rays(x, y, rays, width=12, height=12)


def test_a_hit_inside_a_cell_never_makes_that_cell_free() -> None:
    # a real sensor's hit lands anywhere in the obstacle's cell, not only on its face
    distances: list[float | None] = [0.0] * 72
    distances[18] = 2.0  # due East from (5.5, 5.5): the hit at x = 7.5, inside cell (7, 5)
    free = free_cells_from_rays(5.5, 5.5, distances, 6.0)
    assert (7, 5) not in free
    assert {(5, 5), (6, 5)} <= free
