"""The range sensor model: rays against a grid and back to obstacle cells."""

from __future__ import annotations

import pytest

from companion.core.grid import Grid
from companion.core.sensing import SECTORS, cast_ray, cast_rays, cells_from_rays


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
