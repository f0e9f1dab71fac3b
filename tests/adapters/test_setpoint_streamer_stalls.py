"""The stream's stall record: the failsafe rules look once per tick, and a loaded process stalls
in bursts, so a short gap must not hide the long one before it (docs/architecture.md 6.5)."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Coroutine
from typing import Any

from companion.adapters.setpoint_streamer import SetpointStreamer
from companion.core.geometry import LocalNED
from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.protocol.setpoint import WaypointFollower
from companion.protocol.vehicle_state import VehicleState

LONG_BLOCK_S = 0.25
SHORT_BLOCK_S = 0.06  # over 5 periods (42 ms at 15 Hz x 8)


class BlockingSink:
    """A link whose state read blocks the loop on chosen cycles, as a starved process would."""

    def __init__(self, blocks: dict[int, float], cycles: int) -> None:
        self.blocks = blocks
        self.wanted = cycles
        self.cycles = 0
        self.done = asyncio.Event()

    @property
    def state(self) -> VehicleState:
        self.cycles += 1
        time.sleep(self.blocks.get(self.cycles, 0.0))
        if self.cycles >= self.wanted:
            self.done.set()
        return VehicleState(sysid=2)

    def send_position_target(
        self, position: LocalNED, velocity_ned: tuple[float, float, float] | None = None
    ) -> bool:
        return True

    def start_task(self, name: str, coro: Coroutine[Any, Any, None]) -> asyncio.Task[None]:
        return asyncio.get_running_loop().create_task(coro, name=name)

    round_trip_s = 0.0

    def position_age_s(self) -> float | None:
        return None


def test_a_short_stall_does_not_hide_the_long_one_before_it() -> None:
    mission = load_mission(shipped_missions_dir() / "open_field.toml")
    follower = WaypointFollower(mission.frame(), mission.map.altitude_m)

    async def stream_a_while() -> SetpointStreamer:
        sink = BlockingSink({5: LONG_BLOCK_S, 10: SHORT_BLOCK_S}, cycles=14)
        streamer = SetpointStreamer(sink, follower, speed=8.0)
        task = asyncio.get_running_loop().create_task(streamer.run())
        await sink.done.wait()
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        return streamer

    streamer = asyncio.run(stream_a_while())
    stalls = list(streamer.recent_stalls)
    assert len(stalls) >= 2, stalls
    longest = max(stalls, key=lambda s: s[1])
    assert longest[1] >= LONG_BLOCK_S
    assert streamer.last_stall == stalls[-1]
    assert stalls[-1][0] > longest[0], stalls  # the short one came after, and both are kept
