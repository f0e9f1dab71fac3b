"""The kept path and the polyline flown: cut at new obstacles, waypoint horizon, hold point."""

from __future__ import annotations

import math

import pytest

from companion.core.geometry import Point
from companion.core.grid import Cell, Grid
from companion.core.path_following import PathFollower, hold_point

ROW: tuple[Cell, ...] = tuple((x, 2) for x in range(10))


def follower(grid: Grid, speed_cells_per_step: float = 1.0) -> PathFollower:
    out = PathFollower(grid, speed_cells_per_step)
    out.follow(ROW)
    return out


@pytest.mark.parametrize(
    ("own_cell", "blocked", "expected"),
    [
        pytest.param((3, 2), [], ROW[3:], id="on-the-path"),
        pytest.param((3, 5), [], (), id="off-the-path"),
        pytest.param((3, 2), [(6, 2)], ROW[3:6], id="cut-before-a-new-obstacle"),
        pytest.param((3, 2), [(4, 2)], (), id="blocked-next-move"),
        pytest.param((9, 2), [], (), id="at-the-end"),
    ],
)
def test_remaining_path(own_cell: Cell, blocked: list[Cell], expected: tuple[Cell, ...]) -> None:
    grid = Grid(12, 5)
    follower_ = follower(grid)
    grid.set_blocked(blocked)
    assert follower_.remaining(own_cell) == expected


def test_following_nothing_forgets_the_path() -> None:
    follower_ = follower(Grid(12, 5))
    follower_.follow(())
    assert follower_.remaining((3, 2)) == ()


@pytest.mark.parametrize(
    ("speed", "expected_count"),
    [
        pytest.param(1.0, 4, id="minimum-horizon"),
        pytest.param(2.0, 6, id="three-steps-of-travel"),
    ],
)
def test_waypoints_reach_only_a_few_steps_ahead(speed: float, expected_count: int) -> None:
    waypoints = follower(Grid(12, 5), speed).waypoints(
        ROW, (0, 2), (0.5, 2.5), shortcut_allowed=False
    )
    assert waypoints == tuple((x + 0.5, 2.5) for x in range(1, 1 + expected_count))


def test_shortcuts_fly_a_clear_line_as_one_segment() -> None:
    waypoints = follower(Grid(12, 5), 10.0).waypoints(
        ROW, (0, 2), (0.5, 2.5), shortcut_allowed=True
    )
    assert waypoints == ((9.5, 2.5),)


def test_in_the_goal_cell_the_waypoint_is_its_centre() -> None:
    assert follower(Grid(12, 5)).waypoints(
        ((4, 2),), (4, 2), (4.1, 2.9), shortcut_allowed=False
    ) == ((4.5, 2.5),)


def test_displaced_off_the_path_start_flies_to_it_first() -> None:
    waypoints = follower(Grid(12, 5)).waypoints(ROW[2:], (2, 3), (2.5, 3.5), shortcut_allowed=False)
    assert waypoints[:2] == ((2.5, 2.5), (3.5, 2.5))


@pytest.mark.parametrize(
    ("own", "expected"),
    [
        pytest.param((3.2, 1.1), (3.2, 1.1), id="on-the-map"),
        pytest.param((-1.0, 2.0), (0.0, 2.0), id="west-of-the-map"),
        pytest.param((12.0, 7.5), (math.nextafter(12.0, 0.0), math.nextafter(5.0, 0.0)), id="ne"),
    ],
)
def test_hold_point_is_never_off_the_map(own: Point, expected: Point) -> None:
    assert hold_point(*own, width=12, height=5) == expected
