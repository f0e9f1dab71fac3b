"""MemoryBus: the in-process PeerBus for unit tests of the layers above."""

from __future__ import annotations

import pytest

from companion.adapters.memory_bus import MemoryBus, MemoryHub
from companion.adapters.peer_bus import InboundMessage
from companion.core.geometry import LocalNED
from companion.core.vtbt import VtAssignment
from companion.protocol.topics import TopicKind
from companion.protocol.vehicle_state import VelocityNED


class FakeClock:
    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _drain_messages(bus: MemoryBus) -> list[InboundMessage]:
    out = []
    while len(bus._inbound):
        out.append(bus._inbound.get_nowait())
    return out


def _drain(bus: MemoryBus) -> list[tuple[TopicKind, int]]:
    return [(m.kind, m.message.sysid) for m in _drain_messages(bus)]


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

        # a state stamped 5 s before a's usual lag reaches b 5 s old: kept, with its age
        a_clock.t -= 5.0
        await a.publish_state(
            position_ned=LocalNED(0, 0, -20),
            position_cells=(0.0, 0.0),
            velocity_ned=VelocityNED(0, 0, 0),
            role="main",
            planner="straight",
            status="tracking",
        )
        (state,) = _drain_messages(b)
        assert (state.kind, state.age_s) == (TopicKind.STATE, pytest.approx(5.0))
        assert "stale" not in b.drops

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


@pytest.mark.asyncio
async def test_an_assignment_arrives_as_the_core_object() -> None:
    hub = MemoryHub()
    sent = VtAssignment(term=7, main=2, targets={2: (5, 5), 3: (5, 8)}, base=(5, 5), step=7)
    async with MemoryBus(hub, "m", 2) as a, MemoryBus(hub, "m", 3) as b:
        _drain(b)
        msg = await a.publish_assignment(sent)
        (inbound,) = _drain_messages(b)
    assert inbound.message == msg
    assert inbound.assignment == VtAssignment(term=7, main=2, targets={2: (5, 5), 3: (5, 8)})
    assert inbound.obstacles is None


@pytest.mark.asyncio
async def test_publishing_on_a_closed_bus_is_counted_not_raised() -> None:
    bus = MemoryBus(MemoryHub(), "m", 2)
    await bus.publish_event("aborted")
    assert bus.send_drops["not_connected"] == 1
    assert bus.sent["event"] == 1
