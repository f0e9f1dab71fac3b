"""The tracking loop's catch-up after its own stall (T2 in docs/architecture.md): when the
event loop was held long enough for the peers to count this tracker out, it reads their news
before deciding; never before step 0 is decided."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import cast

import pytest

from companion.flight.tracking import CATCH_UP_TICKS, TrackingLoop

TICK_WALL_S = 0.25  # a 1 s tick at 4x
LIVE_S = 3.0  # the peers' freshness bound: 3 ticks, 0.75 wall seconds at 4x


@dataclass
class FakeExchange:
    """Counts the catch-ups asked for and how long each may wait."""

    waits: list[float] = field(default_factory=list)
    table: SimpleNamespace = field(
        default_factory=lambda: SimpleNamespace(freshness=SimpleNamespace(live_s=LIVE_S))
    )

    async def caught_up(self, timeout_s: float) -> bool:
        self.waits.append(timeout_s)
        return True


@dataclass
class FakeLoop:
    """The parts of ``TrackingLoop`` its catch-up reads."""

    exchange: FakeExchange = field(default_factory=FakeExchange)
    streamer: SimpleNamespace = field(
        default_factory=lambda: SimpleNamespace(recent_stalls=deque(maxlen=8))
    )
    mission: SimpleNamespace = field(
        default_factory=lambda: SimpleNamespace(mission=SimpleNamespace(tick_s=1.0))
    )
    tick_wall_s: float = TICK_WALL_S
    lines: list[str] = field(default_factory=list)
    _stalls_seen_s: float = float("-inf")
    _watching_stalls: bool = False

    def say(self, text: str) -> None:
        self.lines.append(text)

    async def catch_up(self) -> None:
        await TrackingLoop._catch_up_after_a_stall(cast(TrackingLoop, self))


@pytest.mark.asyncio
async def test_nothing_is_awaited_before_step_0_even_after_a_stall_in_the_climb() -> None:
    """A tracker that joined the fleet's step count while it waited at its very first pass
    never recorded step 0 and aborted."""
    loop = FakeLoop()
    loop.streamer.recent_stalls.append((10.0, 2.5))
    await loop.catch_up()
    assert loop.exchange.waits == []
    await loop.catch_up()  # the climb's stall is not news at the next pass either
    assert loop.exchange.waits == []


@pytest.mark.parametrize(
    ("stall_wall_s", "catches_up"),
    [
        pytest.param(2.5, True, id="sigstop-10-sim-s"),
        pytest.param(0.4, True, id="over-half-the-freshness-bound"),
        pytest.param(0.2, False, id="a-loaded-loops-hiccup"),
    ],
)
@pytest.mark.asyncio
async def test_a_held_loop_reads_the_peers_news_before_deciding(
    stall_wall_s: float, catches_up: bool
) -> None:
    loop = FakeLoop()
    await loop.catch_up()  # step 0
    loop.streamer.recent_stalls.append((20.0, stall_wall_s))
    await loop.catch_up()
    assert loop.exchange.waits == ([CATCH_UP_TICKS * TICK_WALL_S] if catches_up else [])
    await loop.catch_up()  # the same stall is caught up on once
    assert len(loop.exchange.waits) == int(catches_up)
