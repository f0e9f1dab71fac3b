"""WaypointFollower with a pace: a carrot a cell ahead along the queue, with the feed-forward."""

from __future__ import annotations

import math

import pytest

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.core.pace import Pace
from companion.protocol.setpoint import WaypointFollower

FRAME = GridFrame(cell_m=5.0, width=40, height=20, origin=GlobalPosition(47.0, 8.0, 488.0))
ALT = 15.0
PACE = Pace(speed_mps=10.0, meet_speed_mps=5.0, acceleration_mps2=3.0, lookahead_cells=1.0)


def at(x: float, y: float) -> LocalNED:
    return FRAME.point_to_ned(x, y, ALT)


def test_the_setpoint_is_a_carrot_with_the_tracker_speed_not_the_far_waypoint() -> None:
    follower = WaypointFollower(FRAME, ALT, pace=PACE)
    follower.set_waypoints([(30.5, 2.5)])  # 25 cells = 125 m ahead
    choice = follower.next_setpoint(at(5.5, 2.5))
    assert choice.position is not None
    assert FRAME.ned_to_point(choice.position) == pytest.approx((6.5, 2.5))  # one cell ahead
    assert choice.velocity_ned == pytest.approx((0.0, 10.0, 0.0))  # East at 10 m/s
    assert choice.source == "waypoint"


def test_near_the_end_the_feed_forward_slows_to_the_goals_speed() -> None:
    follower = WaypointFollower(FRAME, ALT, pace=PACE)
    follower.set_waypoints([(10.5, 2.5)])
    choice = follower.next_setpoint(at(10.5, 4.5))  # 2 cells = 10 m short, due North of it
    assert choice.velocity_ned is not None
    speed = math.hypot(choice.velocity_ned[0], choice.velocity_ned[1])
    assert speed == pytest.approx(math.sqrt(5.0**2 + 2 * 3.0 * 10.0))
    assert choice.velocity_ned[0] < 0  # heading South, toward the end


@pytest.mark.parametrize(
    ("stop_at_end", "end_speed_mps"),
    [pytest.param(False, 5.0, id="meets-the-goal"), pytest.param(True, 0.0, id="yielding-stops")],
)
def test_a_yielding_tracker_brakes_to_a_stop_not_to_the_goals_speed(
    stop_at_end: bool, end_speed_mps: float
) -> None:
    follower = WaypointFollower(FRAME, ALT, pace=PACE)
    follower.set_waypoints([(10.5, 2.5)], stop_at_end=stop_at_end)
    choice = follower.next_setpoint(at(10.5, 4.5))  # 10 m short of the end
    assert choice.velocity_ned is not None
    speed = math.hypot(choice.velocity_ned[0], choice.velocity_ned[1])
    assert speed == pytest.approx(math.sqrt(end_speed_mps**2 + 2 * 3.0 * 10.0))
    follower.set_waypoints([(10.5, 2.5)])  # the next decision forgets it
    again = follower.next_setpoint(at(10.5, 4.5))
    assert again.velocity_ned is not None
    assert math.hypot(*again.velocity_ned[:2]) == pytest.approx(math.sqrt(5.0**2 + 60.0))


def test_holding_sends_a_position_without_a_feed_forward() -> None:
    follower = WaypointFollower(FRAME, ALT, pace=PACE)
    choice = follower.next_setpoint(at(5.5, 2.5))
    assert choice.source == "hold"
    assert choice.velocity_ned is None


def test_without_a_pace_the_current_waypoint_is_sent_as_before() -> None:
    follower = WaypointFollower(FRAME, ALT)
    follower.set_waypoints([(30.5, 2.5)])
    choice = follower.next_setpoint(at(5.5, 2.5))
    assert choice.position is not None
    assert FRAME.ned_to_point(choice.position) == pytest.approx((30.5, 2.5))
    assert choice.velocity_ned is None
