"""The kept path and the polyline flown: cut at new obstacles, waypoint horizon, hold point, and
the two ways of flying a path (any-angle through known-free cells, cell centres)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.geometry import Point
from companion.core.grid import Cell, Grid
from companion.core.known_free import SHORTCUT_CLEARANCE_CELLS, KnownFree
from companion.core.mission_sections import PathFollowing
from companion.core.path_following import PathFollower, from_where_it_sensed, hold_point

ROW: tuple[Cell, ...] = tuple((x, 2) for x in range(10))


def all_free(grid: Grid) -> KnownFree:
    return KnownFree(grid, np.ones((grid.height, grid.width), dtype=bool))


def follower(
    grid: Grid,
    speed_cells_per_step: float = 1.0,
    mode: PathFollowing = "any_angle",
    known: KnownFree | None = None,
) -> PathFollower:
    out = PathFollower(grid, known or all_free(grid), speed_cells_per_step, mode)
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


def test_an_unknown_mode_is_refused() -> None:
    grid = Grid(12, 5)
    with pytest.raises(ValueError, match="path following 'smooth'"):
        PathFollower(grid, all_free(grid), 1.0, "smooth")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("speed", "expected_count"),
    [
        pytest.param(1.0, 4, id="minimum-horizon"),
        pytest.param(2.0, 6, id="three-steps-of-travel"),
    ],
)
def test_cell_centres_reach_only_a_few_steps_ahead(speed: float, expected_count: int) -> None:
    waypoints = follower(Grid(12, 5), speed, "cell_centres").waypoints(
        ROW, (0, 2), (0.5, 2.5), straight_line=False
    )
    assert waypoints == tuple((x + 0.5, 2.5) for x in range(1, 1 + expected_count))


@pytest.mark.parametrize("mode", ["any_angle", "cell_centres"])
def test_straight_line_is_flown_as_one_segment_in_both_modes(mode: PathFollowing) -> None:
    waypoints = follower(Grid(12, 5), 10.0, mode).waypoints(
        ROW, (0, 2), (0.5, 2.5), straight_line=True
    )
    assert waypoints == ((9.5, 2.5),)


def test_any_angle_cuts_a_staircase_through_known_free_cells() -> None:
    grid = Grid(20, 20)
    path = tuple((i, i // 2) for i in range(11))
    waypoints = follower(grid, 10.0).waypoints(path, (0, 0), (0.5, 0.5), straight_line=False)
    assert waypoints == ((10.5, 5.5),)


def test_cell_centres_fly_a_staircase_cell_by_cell() -> None:
    grid = Grid(20, 20)
    path = tuple((i, i // 2) for i in range(11))
    waypoints = follower(grid, 10.0, "cell_centres").waypoints(
        path, (0, 0), (0.5, 0.5), straight_line=False
    )
    assert waypoints == tuple((x + 0.5, x // 2 + 0.5) for x in range(1, 11))


def test_in_the_goal_cell_the_waypoint_is_its_centre() -> None:
    assert follower(Grid(12, 5)).waypoints(((4, 2),), (4, 2), (4.1, 2.9), straight_line=False) == (
        (4.5, 2.5),
    )


@pytest.mark.parametrize("mode", ["any_angle", "cell_centres"])
def test_displaced_off_the_path_start_flies_to_it_first(mode: PathFollowing) -> None:
    waypoints = follower(Grid(12, 5), mode=mode).waypoints(
        ROW[2:], (2, 3), (2.5, 3.5), straight_line=False
    )
    assert waypoints[:2] == ((2.5, 2.5), (3.5, 2.5) if mode == "cell_centres" else (9.5, 2.5))


# A tracker at (1.5, 1.5) beside an obstacle, its path going round it by (2, 4); the belief has no
# obstacle (unsensed cells are free), and the tracker has seen every cell but one.
CORNER_PATH: tuple[Cell, ...] = ((1, 1), (2, 2), (2, 3), (2, 4), (3, 4), (4, 4), (5, 4), (6, 4))


def seen_all_but(unseen: Cell) -> tuple[Grid, KnownFree]:
    grid = Grid(8, 6)
    known = KnownFree(grid)
    known.mark_seen_free([(x, y) for x in range(8) for y in range(6) if (x, y) != unseen])
    return grid, known


def test_any_angle_never_crosses_a_cell_it_has_not_seen() -> None:
    # (1.5, 1.5) -> (6.5, 4.5) crosses the unseen (3, 2), -> (4.5, 4.5) touches its corner
    # (3, 3); -> (3.5, 4.5) passes 0.416 from it, outside the clearance.
    grid, known = seen_all_but((3, 2))
    waypoints = PathFollower(grid, known, 10.0).waypoints(
        CORNER_PATH, (1, 1), (1.5, 1.5), straight_line=False
    )
    assert waypoints == ((3.5, 4.5), (6.5, 4.5))


def test_any_angle_keeps_its_clearance_from_unseen_cells() -> None:
    # (2.5, 2.5) -> (6.5, 4.5) misses the unseen (4, 2) by 0.224 (its corner (4, 3)): inside the
    # clearance. (2.5, 2.5) -> (5.5, 4.5) misses it by 0.416: outside.
    grid, known = seen_all_but((4, 2))
    assert known.corridor_clear((2.5, 2.5), (6.5, 4.5), 0.2)
    assert not known.corridor_clear((2.5, 2.5), (6.5, 4.5), 0.23)
    assert 0.224 < SHORTCUT_CLEARANCE_CELLS < 0.416
    waypoints = PathFollower(grid, known, 10.0).waypoints(
        CORNER_PATH[1:], (2, 2), (2.5, 2.5), straight_line=False
    )
    assert waypoints == ((5.5, 4.5), (6.5, 4.5))


def test_any_angle_stops_just_short_of_a_cell_it_has_not_seen() -> None:
    seen = [(x, 2) for x in range(5)]  # the row up to x = 4; (5, 2) was never seen
    grid = Grid(12, 5)
    known = KnownFree(grid)
    known.mark_seen_free(seen)
    waypoints = follower(grid, 10.0, known=known).waypoints(
        ROW, (0, 2), (0.5, 2.5), straight_line=False
    )
    assert waypoints[0] == (4.5, 2.5)
    assert waypoints[1] == pytest.approx((4.95, 2.5))
    assert len(waypoints) == 2


@pytest.mark.parametrize(
    ("own", "expected"),
    [
        pytest.param((0.5, 2.5), pytest.approx((0.95, 2.5)), id="to-the-edge-of-its-cell"),
        pytest.param((0.97, 2.5), (0.97, 2.5), id="already-there-holds"),
    ],
)
def test_any_angle_with_only_its_own_cell_seen(own: Point, expected: object) -> None:
    grid = Grid(12, 5)
    known = KnownFree(grid)
    known.mark_seen_free([(0, 2)])
    waypoints = follower(grid, known=known).waypoints(ROW, (0, 2), own, straight_line=False)
    assert len(waypoints) == 1
    assert waypoints[0] == expected


def test_cell_centres_fly_on_into_unseen_cells() -> None:
    grid = Grid(12, 5)
    known = KnownFree(grid)
    known.mark_seen_free([(0, 2)])
    waypoints = follower(grid, mode="cell_centres", known=known).waypoints(
        ROW, (0, 2), (0.5, 2.5), straight_line=False
    )
    assert waypoints == tuple((x + 0.5, 2.5) for x in range(1, 5))


def test_a_cell_blocked_in_the_belief_is_never_known_free() -> None:
    grid = Grid(12, 5)
    known = all_free(grid)
    grid.set_blocked([(5, 2)])
    waypoints = follower(grid, 10.0, known=known).waypoints(
        ROW[:5], (0, 2), (0.5, 2.5), straight_line=False
    )
    assert waypoints == ((4.5, 2.5),)
    assert not known.is_known_free((5, 2))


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


@pytest.mark.parametrize(
    ("waypoints", "given"),
    [
        pytest.param(
            ((3.5, 2.5), (6.5, 2.5)), ((1.2, 2.4), (3.5, 2.5), (6.5, 2.5)), id="back-first"
        ),
        pytest.param(((1.2, 2.4),), ((1.2, 2.4),), id="holding-where-it-is"),
        pytest.param((), (), id="nothing"),
    ],
)
def test_a_live_vehicle_is_sent_back_toward_where_it_sensed_first(
    waypoints: tuple[Point, ...], given: tuple[Point, ...]
) -> None:
    assert from_where_it_sensed((1.2, 2.4), waypoints) == given
