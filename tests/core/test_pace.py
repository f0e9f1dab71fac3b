"""The commanded pace along a path: the carrot, the feed-forward's braking curve, the mission's
numbers."""

from __future__ import annotations

import math

import pytest

from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.core.pace import (
    DEFAULT_ACCELERATION_MPS2,
    Pace,
    carrot,
    feed_forward_mps,
    mission_acceleration_mps2,
)

PACE = Pace(speed_mps=10.0, meet_speed_mps=5.0, acceleration_mps2=3.0, lookahead_cells=1.0)


@pytest.mark.parametrize(
    ("waypoints", "lookahead", "point", "direction", "remaining"),
    [
        pytest.param([(10.0, 0.0)], 1.0, (1.0, 0.0), (1.0, 0.0), 10.0, id="on-the-first-leg"),
        pytest.param(
            [(0.5, 0.0), (0.5, 5.0)], 1.0, (0.5, 0.5), (0.0, 1.0), 5.5, id="round-the-corner"
        ),
        pytest.param([(0.4, 0.0)], 1.0, (0.4, 0.0), (1.0, 0.0), 0.4, id="short-path-its-end"),
        pytest.param([(0.0, 0.0)], 1.0, (0.0, 0.0), None, 0.0, id="already-there"),
    ],
)
def test_the_carrot_is_the_lookahead_along_the_path(
    waypoints: list[tuple[float, float]],
    lookahead: float,
    point: tuple[float, float],
    direction: tuple[float, float] | None,
    remaining: float,
) -> None:
    ahead = carrot((0.0, 0.0), waypoints, lookahead)
    assert ahead.point == pytest.approx(point)
    if direction is None:
        assert ahead.direction is None
    else:
        assert ahead.direction == pytest.approx(direction)
    assert ahead.remaining_cells == pytest.approx(remaining)


def test_a_right_angle_corner_is_cut_by_at_most_lookahead_over_two_root_two() -> None:
    path = [(0.5, 0.0), (0.5, 5.0)]
    worst = 0.0
    for k in range(51):
        own = (0.5 * k / 50, 0.0)
        ahead = carrot(own, path, 1.0)
        # distance of the corner (0.5, 0) from the segment own -> carrot
        ax, ay = own
        bx, by = ahead.point
        length = math.hypot(bx - ax, by - ay)
        if length > 0:
            worst = max(worst, abs((bx - ax) * (0.0 - ay) - (by - ay) * (0.5 - ax)) / length)
    assert worst <= 1.0 / (2 * math.sqrt(2)) + 1e-9  # 0.35 cells: inside a cell's half-width


@pytest.mark.parametrize(
    ("remaining_m", "expected"),
    [
        pytest.param(100.0, 10.0, id="far-cruise"),
        pytest.param(0.0, 5.0, id="at-the-end-the-goal-speed"),
        pytest.param(5.0, math.sqrt(25 + 2 * 3 * 5), id="on-the-braking-curve"),
    ],
)
def test_the_feed_forward_brakes_to_the_goals_speed(remaining_m: float, expected: float) -> None:
    assert feed_forward_mps(PACE, remaining_m) == pytest.approx(expected)


def test_without_an_acceleration_limit_it_never_brakes() -> None:
    pace = Pace(speed_mps=10.0, meet_speed_mps=5.0, acceleration_mps2=None, lookahead_cells=1.0)
    assert feed_forward_mps(pace, 0.0) == 10.0


def test_the_missions_pace() -> None:
    mission = load_mission(shipped_missions_dir() / "open_field.toml")
    pace = Pace.of_mission(mission)
    # target 1 cell/step of 5 m per 1 s tick, trackers twice as fast
    assert (pace.speed_mps, pace.meet_speed_mps) == (10.0, 5.0)
    assert pace.acceleration_mps2 == DEFAULT_ACCELERATION_MPS2
    assert pace.lookahead_cells == pytest.approx(10.0 * 0.1 / 5.0)  # 0.1 s at 10 m/s
    ideal = mission.with_overrides(pursuers={"acceleration_mps2": "unlimited"})
    assert mission_acceleration_mps2(ideal) is None
    assert mission_acceleration_mps2(mission.with_overrides(pursuers={"acceleration_mps2": 1.5}))


@pytest.mark.parametrize(
    ("lead_s", "cells"), [pytest.param(0.1, 1.0, id="lookahead"), pytest.param(0.4, 4.0, id="x4")]
)
def test_a_longer_lead_puts_the_carrot_proportionally_further(lead_s: float, cells: float) -> None:
    pace = Pace(speed_mps=10.0, meet_speed_mps=5.0, acceleration_mps2=3.0, lookahead_cells=1.0)
    assert pace.lookahead_cells_for(lead_s) == pytest.approx(cells)
