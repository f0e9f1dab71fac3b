"""T17 (docs/architecture.md): a setpoint the guard drops is counted and logged, rate-limited."""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Coroutine
from typing import Any

import pytest

from companion.adapters import setpoint_streamer
from companion.adapters.setpoint_streamer import SetpointStreamer
from companion.core.geometry import LocalNED
from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.protocol.setpoint import WaypointFollower
from companion.protocol.vehicle_state import VehicleState


class RecordingSink:
    def __init__(self) -> None:
        self.sent: list[LocalNED] = []

    @property
    def state(self) -> VehicleState:
        return VehicleState(sysid=2, position_ned=LocalNED(100.0, 100.0, -20.0))

    @property
    def round_trip_s(self) -> float:
        return 0.0

    def position_age_s(self) -> float | None:
        return 0.0

    def send_position_target(
        self, position: LocalNED, velocity_ned: tuple[float, float, float] | None = None
    ) -> bool:
        self.sent.append(position)
        return True

    def start_task(self, name: str, coro: Coroutine[Any, Any, None]) -> asyncio.Task[None]:
        return asyncio.get_running_loop().create_task(coro, name=name)


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 1000.0

    def __call__(self) -> float:
        return self.now_s


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def streamer(clock: FakeClock) -> SetpointStreamer:
    mission = load_mission(shipped_missions_dir() / "open_field.toml")
    follower = WaypointFollower(mission.frame(), mission.map.altitude_m)
    return SetpointStreamer(RecordingSink(), follower, wall_clock=clock)


BAD_POINTS = [
    pytest.param((math.nan, 3.0), id="nan"),
    pytest.param((math.inf, 3.0), id="inf"),
    pytest.param((1e9, 1e9), id="off-map"),
]


@pytest.mark.parametrize("bad", BAD_POINTS)
def test_a_dropped_setpoint_is_counted_and_logged_once_per_interval(
    streamer: SetpointStreamer,
    bad: tuple[float, float],
    caplog: pytest.LogCaptureFixture,
    clock: FakeClock,
) -> None:
    caplog.set_level(logging.WARNING, logger=setpoint_streamer.__name__)
    sink = streamer.link
    assert isinstance(sink, RecordingSink)
    for _ in range(3):  # a planner emitting garbage every cycle
        streamer.follower.set_waypoints([bad, (5.5, 5.5)])
        streamer.step()
    assert streamer.guard_counts()["dropped_invalid"] == 3
    assert all(math.isfinite(v) for p in sink.sent for v in (p.north_m, p.east_m, p.down_m))
    assert len(caplog.records) == 1
    assert "dropped 1 setpoint" in caplog.records[0].getMessage()
    clock.now_s += setpoint_streamer.DROP_LOG_INTERVAL_S
    streamer.follower.set_waypoints([bad])
    streamer.step()
    assert len(caplog.records) == 2
    assert "dropped 3 setpoint(s)" in caplog.records[1].getMessage()
    assert "4 in all" in caplog.records[1].getMessage()


def test_a_clean_stream_logs_nothing(
    streamer: SetpointStreamer, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger=setpoint_streamer.__name__)
    streamer.follower.set_waypoints([(5.5, 5.5)])
    streamer.step()
    assert streamer.guard_counts() == {"dropped_invalid": 0, "fenced": 0}
    assert not caplog.records
