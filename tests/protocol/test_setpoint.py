"""The waypoint follower and its never-send-garbage guard."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.protocol.setpoint import WaypointFollower

FRAME = GridFrame(cell_m=5.0, width=20, height=10, origin=GlobalPosition(47.0, 8.0, 488.0))


def _at(x: float, y: float) -> LocalNED:
    return FRAME.point_to_ned(x, y, 20.0)


def test_advances_within_acceptance_radius_and_stays_on_the_last() -> None:
    f = WaypointFollower(FRAME, 20.0, acceptance_radius_cells=0.35)
    f.set_path([(1, 1), (2, 1), (3, 2)])
    assert f.next_setpoint(_at(0.5, 0.5)).position == _at(1.5, 1.5)
    assert f.next_setpoint(_at(1.3, 1.3)).position == _at(2.5, 1.5)  # within 0.35 -> next
    assert f.next_setpoint(_at(3.5, 2.5)).position == _at(2.5, 1.5)  # not reached: no skipping
    choice = f.next_setpoint(_at(2.4, 1.6))
    assert choice.position == _at(3.5, 2.5)
    assert choice.source == "waypoint"
    assert choice.waypoint_index == 2
    assert f.next_setpoint(_at(3.5, 2.5)).position == _at(3.5, 2.5)  # final one is kept
    assert choice.position is not None
    assert choice.position.down_m == -20.0


def test_hold_streams_the_position_when_holding_began() -> None:
    f = WaypointFollower(FRAME, 20.0)
    assert f.next_setpoint(None).position is None  # nothing known: send nothing
    first = f.next_setpoint(_at(4.2, 3.3))
    assert first.source == "hold"
    assert first.position == _at(4.2, 3.3)
    assert f.next_setpoint(_at(4.9, 3.9)).position == _at(4.2, 3.3)
    f.set_waypoints([(6.0, 6.0)])
    f.hold()
    assert f.next_setpoint(_at(5.0, 5.0)).position == _at(5.0, 5.0)


def test_guard_drops_offenders_and_keeps_the_last_valid() -> None:
    f = WaypointFollower(FRAME, 20.0)
    f.set_waypoints([(2.0, 2.0)])
    assert f.next_setpoint(_at(0, 0)).position == _at(2.0, 2.0)
    f.set_waypoints([(math.nan, 1.0), (25.0, 1.0), (1.0, -0.1), (math.inf, 2.0)])
    choice = f.next_setpoint(_at(1.9, 1.9))
    assert choice.source == "last_valid"
    assert choice.position == _at(2.0, 2.0)
    assert f.dropped_invalid == 4


def test_off_map_vehicle_is_not_held_at() -> None:
    f = WaypointFollower(FRAME, 20.0)
    assert f.next_setpoint(_at(-3.0, 2.0)).position is None
    assert f.dropped_invalid == 1
    assert f.next_setpoint(LocalNED(math.nan, 0.0, 0.0)).position is None


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=32)


@given(
    st.lists(st.tuples(finite_or_not, finite_or_not), max_size=6),
    st.lists(st.tuples(finite_or_not, finite_or_not), min_size=1, max_size=6),
)
def test_never_yields_an_invalid_setpoint(
    waypoints: list[tuple[float, float]], vehicle_track: list[tuple[float, float]]
) -> None:
    f = WaypointFollower(FRAME, 20.0)
    f.set_waypoints(waypoints)
    for x, y in vehicle_track:
        choice = f.next_setpoint(LocalNED(y * 5.0, x * 5.0, -20.0))
        if choice.position is not None:
            assert FRAME.contains_ned(choice.position)
