"""MemoryBus: the in-process PeerBus for unit tests of the layers above."""

from __future__ import annotations

import pytest

from companion.adapters.mqtt_bus import MemoryBus, MemoryHub
from companion.core.geometry import LocalNED
from companion.protocol.topics import TopicKind
from companion.protocol.vehicle_state import VelocityNED


class FakeClock:
    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _drain(bus: MemoryBus) -> list[tuple[TopicKind, int]]:
    out = []
    while len(bus._inbound):
        m = bus._inbound.get_nowait()
        out.append((m.kind, m.message.sysid))
    return out


@pytest.mark.asyncio
async def test_memory_bus_delivers_filters_and_wills() -> None:
    hub = MemoryHub()
    clock = FakeClock()
    a_clock = FakeClock()  # a's clock runs 5 s behind later on
    async with MemoryBus(hub, "m", 2, clock=a_clock) as a, MemoryBus(hub, "m", 3, clock=clock) as b:
        await a.publish_obstacles([(1, 1)])
        assert (TopicKind.OBSTACLES, 2) in _drain(b)
        assert a.drops["own"] >= 1

        hub.deliver("other/retained", b"x", retain=True)
        hub.deliver("uavtrack/m/events", b"not json", retain=False)
        assert b.drops["foreign_topic"] == 1
        assert b.drops["invalid"] == 1

        # a state from a's clock 5 s ago is stale for b
        a_clock.t -= 5.0
        await a.publish_state(
            position_ned=LocalNED(0, 0, -20),
            position_cells=(0.0, 0.0),
            velocity_ned=VelocityNED(0, 0, 0),
            role="main",
            planner="straight",
            status="tracking",
        )
        _drain(b)
        assert b.drops["stale"] == 1

        async with MemoryBus(hub, "m", 4, clock=clock) as c:
            _drain(b)
            c.kill()
        statuses = [m for m in _drain(b) if m[0] is TopicKind.STATUS]
        assert statuses == [(TopicKind.STATUS, 4)]
        assert hub.retained["uavtrack/m/uav/4/status"].find(b'"reason":"lost"') > 0

    # a late joiner gets the retained statuses: 2 and 3 left cleanly, 4 was lost
    async with MemoryBus(hub, "m", 5, clock=clock) as late:
        kinds = _drain(late)
    assert sorted(kinds) == [(TopicKind.STATUS, 2), (TopicKind.STATUS, 3), (TopicKind.STATUS, 4)]
