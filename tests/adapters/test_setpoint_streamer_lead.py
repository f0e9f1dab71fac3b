"""Over a delayed radio the streamer leads the carrot by the link's round trip."""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from typing import Any

import pytest

from companion.adapters.setpoint_streamer import SetpointStreamer
from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.core.pace import Pace
from companion.protocol.setpoint import WaypointFollower
from companion.protocol.vehicle_state import VehicleState

FRAME = GridFrame(cell_m=5.0, width=40, height=20, origin=GlobalPosition(47.0, 8.0, 488.0))
ALT = 15.0
#: a carrot one cell ahead at LOOKAHEAD_S (0.1 s of travel at 50 m/s = 5 m)
PACE = Pace(speed_mps=50.0, meet_speed_mps=50.0, acceleration_mps2=None, lookahead_cells=1.0)


class DelayedSink:
    """A link at a fixed position whose round trip and position age are set by the test."""

    def __init__(self, round_trip_s: float, position_age_s: float | None) -> None:
        self.round_trip_s = round_trip_s
        self._age_s = position_age_s
        self.sent: list[LocalNED] = []

    @property
    def state(self) -> VehicleState:
        return VehicleState(sysid=2, position_ned=FRAME.point_to_ned(5.5, 2.5, ALT))

    def position_age_s(self) -> float | None:
        return self._age_s

    def send_position_target(
        self, position: LocalNED, velocity_ned: tuple[float, float, float] | None = None
    ) -> bool:
        self.sent.append(position)
        return True

    def start_task(self, name: str, coro: Coroutine[Any, Any, None]) -> asyncio.Task[None]:
        return asyncio.get_running_loop().create_task(coro, name=name)


@pytest.mark.parametrize(
    ("round_trip_s", "age_s", "speed", "carrot_x"),
    [
        pytest.param(0.0, None, 1.0, 6.5, id="perfect-link-as-before"),
        pytest.param(0.0, 0.05, 1.0, 6.5, id="fresh-position-as-before"),
        pytest.param(0.2, 0.05, 1.0, 8.5, id="100ms-radio-3-cells"),
        pytest.param(0.04, 0.01, 5.0, 8.5, id="same-in-flight-time-at-5x"),
    ],
)
def test_the_carrot_leads_by_the_round_trip(
    round_trip_s: float, age_s: float | None, speed: float, carrot_x: float
) -> None:
    sink = DelayedSink(round_trip_s, age_s)
    follower = WaypointFollower(FRAME, ALT, pace=PACE)
    follower.set_waypoints([(30.5, 2.5)])
    SetpointStreamer(sink, follower, speed=speed).step()
    (sent,) = sink.sent
    assert FRAME.ned_to_point(sent) == pytest.approx((carrot_x, 2.5))
