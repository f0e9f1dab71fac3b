"""The predicted track: rolled forward from sightings, sliding along walls, ending at the map's
edge, and only the target's position when the prediction is poor."""

from __future__ import annotations

import math

import pytest

from companion.core.grid import Grid
from companion.core.observation import TargetObs
from companion.core.strategies.target_prediction import (
    PREDICTION_HORIZON_STEPS,
    Quality,
    TargetHistory,
    predict_track,
)

Point = tuple[float, float]


def history_of(points: list[Point]) -> tuple[TargetHistory, TargetObs]:
    history = TargetHistory()
    target = TargetObs(*points[0])
    for step, (x, y) in enumerate(points):
        prev = points[max(0, step - 1)]
        target = TargetObs(x, y, vx=x - prev[0], vy=y - prev[1])
        history.record(step, target)
    return history, target


def straight(start: Point, velocity: Point, steps: int) -> list[Point]:
    return [(start[0] + k * velocity[0], start[1] + k * velocity[1]) for k in range(steps)]


def test_a_steady_target_is_predicted_along_its_velocity_to_the_horizon() -> None:
    history, target = history_of(straight((5.5, 50.5), (0.5, 0.0), 8))
    track = predict_track(Grid(200, 100), target, history)
    assert track.quality is Quality.GOOD
    assert len(track.points) == PREDICTION_HORIZON_STEPS + 1
    assert track.points[10] == pytest.approx((target.x + 5.0, target.y))
    assert not track.escapes


def test_a_jagged_grid_route_is_smoothed_and_still_trusted() -> None:
    # A planned route's cell-by-cell steps: east, north-east, east, ...
    moves = [(1.0, 0.0), (1.0, 1.0)] * 5
    points = [(2.5, 2.5)]
    for dx, dy in moves:
        points.append((points[-1][0] + dx, points[-1][1] + dy))
    history, target = history_of(points)
    track = predict_track(Grid(100, 100), target, history)
    assert track.quality is Quality.GOOD
    heading = math.degrees(math.atan2(*reversed(track.velocity_cells_per_step)))
    assert 15.0 < heading < 40.0


def test_the_track_slides_along_a_wall_and_ends_where_the_target_leaves_the_map() -> None:
    wall = [(x, 20) for x in range(0, 40)]  # a wall across the target's north-east heading
    history, target = history_of(straight((10.5, 10.5), (1.0, 1.0), 6))
    track = predict_track(Grid(40, 40, wall), target, history)
    assert track.quality is Quality.GOOD
    assert all(math.floor(y) < 20 for _, y in track.points)
    assert track.points[-1][0] > 38.0  # slid east along the wall to the map's edge
    assert track.escapes


@pytest.mark.parametrize(
    ("points", "quality"),
    [
        pytest.param(
            [*straight((5.5, 5.5), (1.0, 0.0), 4), (8.5, 6.5)],
            Quality.TURNING,
            id="turning-90-degrees",
        ),
        pytest.param(
            [*straight((5.5, 5.5), (1.0, 0.0), 4), (8.5, 6.5), (9.5, 7.5)],
            Quality.TURNING,
            id="two-steps-that-disagree",
        ),
        pytest.param(
            straight((5.5, 5.5), (1.0, 0.0), 8) + straight((12.5, 5.5), (0.2, 0.0), 5)[1:],
            Quality.SLOWED,
            id="slowed",
        ),
        pytest.param([(5.5, 5.5)] * 6, Quality.SLOWED, id="hovering"),
    ],
)
def test_a_poor_prediction_is_only_the_target_itself(points: list[Point], quality: Quality) -> None:
    history, target = history_of(points)
    track = predict_track(Grid(50, 50), target, history)
    assert track.quality is quality
    assert track.points == ((target.x, target.y),)


@pytest.mark.parametrize(
    "points",
    [
        pytest.param(
            straight((5.5, 5.5), (1.0, 0.0), 4) + straight((9.5, 5.5), (0.0, 1.0), 4)[1:],
            id="after-a-diagonal-step",
        ),
        pytest.param(
            straight((5.5, 5.5), (1.0, 0.0), 4) + straight((8.5, 5.5), (0.0, 1.0), 3)[1:],
            id="two-steps-after-the-turn",
        ),
    ],
)
def test_a_target_settled_on_its_new_leg_is_predicted_along_it(points: list[Point]) -> None:
    # The windows still straddle the 90-degree turn, but its last two steps agree: the target
    # flies its new leg, and waiting for the windows would chase it for two more steps.
    history, target = history_of(points)
    track = predict_track(Grid(50, 50), target, history)
    assert track.quality is Quality.GOOD
    assert track.velocity_cells_per_step == pytest.approx((0.0, 1.0))
    assert len(track.points) > 1


def test_with_one_sighting_the_sighting_velocity_is_used() -> None:
    history = TargetHistory()
    target = TargetObs(5.5, 5.5, vx=1.0, vy=0.0)
    history.record(0, target)
    track = predict_track(Grid(50, 50), target, history, horizon_steps=5)
    assert track.points[-1] == pytest.approx((10.5, 5.5))


def test_a_sighting_of_an_older_step_is_ignored() -> None:
    history = TargetHistory()
    history.record(5, TargetObs(5.0, 5.0))
    history.record(4, TargetObs(1.0, 1.0))
    history.record(5, TargetObs(6.0, 5.0))
    assert history.key() == ((5, (6.0, 5.0), None),)


def test_live_sightings_that_jitter_within_a_step_are_read_by_their_reported_velocity() -> None:
    # A live ADS-B position is sampled anywhere within its step: it can even step back, while
    # the report's velocity stays the target's (1, 0) cells per step.
    xs = [5.4, 7.05, 6.84, 7.93, 9.79, 9.78, 11.7]
    history = TargetHistory()
    target = TargetObs(xs[0], 15.5)
    for step, x in enumerate(xs):
        target = TargetObs(x, 15.5, vx=1.0, vy=0.0)
        history.record(step, target)
    track = predict_track(Grid(50, 30), target, history)
    assert track.quality is Quality.GOOD
    assert track.velocity_cells_per_step == pytest.approx((1.0, 0.0))
