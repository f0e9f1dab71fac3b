"""The setpoint guard's fence margin: nothing goes to the vehicle nearer the map's edge."""

from __future__ import annotations

import pytest

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.protocol.setpoint import WaypointFollower

FRAME = GridFrame(cell_m=5.0, width=20, height=10, origin=GlobalPosition(47.0, 8.0, 488.0))


def _at(x: float, y: float) -> LocalNED:
    return FRAME.point_to_ned(x, y, 20.0)


@pytest.mark.parametrize(
    ("waypoint", "sent"),
    [
        pytest.param((0.2, 5.0), (1.0, 5.0), id="west-strip"),
        pytest.param((19.9, 9.95), (19.0, 9.0), id="north-east-corner"),
        pytest.param((10.0, 5.0), (10.0, 5.0), id="inside-untouched"),
    ],
)
def test_a_setpoint_between_the_fence_and_the_edge_is_moved_onto_the_fence(
    waypoint: tuple[float, float], sent: tuple[float, float]
) -> None:
    f = WaypointFollower(FRAME, 20.0, fence_margin_cells=1.0)
    f.set_waypoints([waypoint])
    choice = f.next_setpoint(_at(10.0, 5.0))
    assert choice.position == _at(*sent)
    assert f.fenced == int(sent != waypoint)
    assert f.dropped_invalid == 0


def test_off_the_map_is_still_dropped_and_a_hold_at_the_edge_is_fenced() -> None:
    f = WaypointFollower(FRAME, 20.0, fence_margin_cells=1.0)
    f.set_waypoints([(-0.5, 5.0)])
    assert f.next_setpoint(_at(0.4, 5.0)).source == "hold"
    assert f.dropped_invalid == 1
    hold = f.next_setpoint(_at(0.4, 5.0))
    assert hold.position == _at(1.0, 5.0)  # the vehicle sits in the margin: held at the fence


def test_without_a_margin_the_edge_is_legal_as_before() -> None:
    f = WaypointFollower(FRAME, 20.0)
    f.set_waypoints([(0.2, 5.0)])
    assert f.next_setpoint(_at(10.0, 5.0)).position == _at(0.2, 5.0)
    assert f.fenced == 0
