"""Arrival times: straight lines where the belief is clear, grid distances round obstacles."""

from __future__ import annotations

import math

import pytest

from companion.core.grid import Grid
from companion.core.strategies.arrival import ArrivalTimes

WALL = [(10, y) for y in range(0, 15)]  # a wall with a gap at the top (y >= 15)


def test_a_clear_line_takes_its_length_over_the_speed() -> None:
    arrivals = ArrivalTimes(Grid(20, 20), (2.5, 2.5), 2.0)
    assert arrivals.steps_to((8.5, 10.5)) == pytest.approx(10.0 / 2.0)


def test_round_an_obstacle_the_time_is_longer_than_the_line_and_at_least_the_detour() -> None:
    grid = Grid(20, 20, WALL)
    arrivals = ArrivalTimes(grid, (5.5, 5.5), 1.0)
    time_steps = arrivals.steps_to((15.5, 5.5))
    straight = 10.0
    # Round the top of the wall: up to y = 15, across, and down again.
    detour = math.dist((5.5, 5.5), (10.0, 15.0)) + math.dist((11.0, 15.0), (15.5, 5.5))
    assert time_steps > straight
    assert time_steps >= detour
    assert time_steps <= detour * 1.25  # an 8-connected grid path, not a wild overestimate


@pytest.mark.parametrize(
    "point",
    [pytest.param((10.5, 3.5), id="blocked-cell"), pytest.param((25.0, 3.0), id="off-map")],
)
def test_a_point_nobody_can_reach_takes_forever(point: tuple[float, float]) -> None:
    arrivals = ArrivalTimes(Grid(20, 20, WALL), (5.5, 5.5), 1.0)
    assert arrivals.steps_to(point) == math.inf


def test_a_walled_off_point_takes_forever() -> None:
    full_wall = [(10, y) for y in range(20)]
    arrivals = ArrivalTimes(Grid(20, 20, full_wall), (5.5, 5.5), 1.0)
    assert arrivals.steps_to((15.5, 5.5)) == math.inf


def test_the_speed_must_be_positive() -> None:
    with pytest.raises(ValueError, match="positive"):
        ArrivalTimes(Grid(5, 5), (1.0, 1.0), 0.0)
