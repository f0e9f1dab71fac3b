"""The real MavlinkLink over ``memory_pair()``: a whole exchange in one process, no sockets, and
what happens when one of the link's background tasks crashes."""

from __future__ import annotations

import asyncio
import inspect
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
import pytest_asyncio
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from companion.adapters.mavlink_link import MavlinkLink
from companion.adapters.setpoint_streamer import SetpointStreamer
from companion.adapters.transports import MemoryTransport, Receiver, memory_pair
from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.errors import LinkLost, LinkTaskFailed
from companion.mavlink_facts import (
    MSG_ID_LOCAL_POSITION_NED,
    Flavour,
    FlightMode,
    custom_mode_for,
)
from companion.protocol.mavlink_session import LinkStatusChanged
from companion.protocol.setpoint import SetpointChoice, WaypointFollower
from tests.adapters.fake_autopilot import CommandPolicy, FakeAutopilot

S = 2
FRAME = GridFrame(cell_m=5.0, width=20, height=10, origin=GlobalPosition(47.0, 8.0, 488.0))
OFFBOARD = custom_mode_for(Flavour.PX4, FlightMode.OFFBOARD)
#: A guard against hangs only: every failure below surfaces within a few loop turns.
HANG_GUARD_S = 5.0


class ExplodingTransport(MemoryTransport):
    """A memory end whose sends raise once ``explode`` is set: a broken radio driver."""

    explode = False

    def send(self, packet: bytes) -> str | None:
        if self.explode:
            raise RuntimeError("radio driver on fire")
        return super().send(packet)


class BrokenFollower(WaypointFollower):
    """A follower that raises on its ``fail_at``-th setpoint: a bug in the stream's logic."""

    def __init__(self, fail_at: int) -> None:
        super().__init__(FRAME, altitude_m=20.0)
        self.calls = 0
        self.fail_at = fail_at

    def next_setpoint(
        self, vehicle: LocalNED | None, lead_s: float | None = None
    ) -> SetpointChoice:
        self.calls += 1
        if self.calls >= self.fail_at:
            raise ZeroDivisionError("planner bug")
        return super().next_setpoint(vehicle, lead_s)


async def _until(predicate: Any) -> None:
    async with asyncio.timeout(HANG_GUARD_S):
        # polling on purpose: the conditions live in the fake's records
        while not predicate():  # noqa: ASYNC110
            await asyncio.sleep(0.005)


@pytest_asyncio.fixture
async def pair() -> AsyncIterator[tuple[MemoryTransport, FakeAutopilot]]:
    companion_end, autopilot_end = memory_pair()
    async with FakeAutopilot(
        sysid=S, transport=autopilot_end, heartbeat_period_s=0.02, custom_mode=OFFBOARD
    ) as fake:
        yield companion_end, fake


def _link(transport: MemoryTransport, **options: Any) -> MavlinkLink:
    return MavlinkLink(
        transport, S, frame=FRAME, heartbeat_period_s=0.02, link_timeout_s=0.5, **options
    )


# -- a whole exchange ---------------------------------------------------------------------


@pytest.mark.asyncio
async def test_heartbeats_commands_and_telemetry_over_the_memory_pair(
    pair: tuple[MemoryTransport, FakeAutopilot], tmp_path: Path
) -> None:
    transport, fake = pair
    fake.policies[400] = CommandPolicy(ignore_first=1)
    async with _link(transport, tlog_path=tmp_path / "uav2.tlog") as link:
        state = await link.wait_heartbeat(HANG_GUARD_S)
        assert (state.flavour, state.mode_name) == (Flavour.PX4, "OFFBOARD")
        done = await link.command_long(400, [1.0], timeout_s=0.05, retries=2)
        assert done.attempts == 2
        done = await link.set_message_interval(MSG_ID_LOCAL_POSITION_NED, 10)
        assert done.result == mavlink.MAV_RESULT_ACCEPTED
        fake.send(fake.mav.local_position_ned_encode(1234, 12.5, 7.5, -20.0, 1.0, 0, 0))
        state = await link.wait_for_state(lambda s: s.position_ned is not None)
        assert state.position_ned == LocalNED(12.5, 7.5, -20.0)
        assert state.position_time_ms == 1234
        assert link.send_position_target(LocalNED(20.0, 10.0, -20.0))
        await _until(lambda: fake.of_type("SET_POSITION_TARGET_LOCAL_NED"))
        await _until(lambda: fake.of_type("HEARTBEAT"))
    assert [r.msg.confirmation for r in fake.of_type("COMMAND_LONG")] == [0, 1, 0]
    hb = fake.of_type("HEARTBEAT")[0].msg
    assert (hb.get_srcSystem(), hb.get_srcComponent(), hb.type) == (S, 191, 18)
    sp = fake.of_type("SET_POSITION_TARGET_LOCAL_NED")[0].msg
    assert (sp.x, sp.y, sp.z) == (20.0, 10.0, -20.0)
    await _until(lambda: fake.lost)
    assert fake.lost == ["companion closed"]
    log = mavutil.mavlink_connection(str(tmp_path / "uav2.tlog"))
    kinds: set[tuple[str, int]] = set()
    try:
        while (msg := log.recv_match()) is not None:
            kinds.add((msg.get_type(), msg._link))
    finally:
        log.close()
    assert {("COMMAND_ACK", 0), ("LOCAL_POSITION_NED", 0), ("COMMAND_LONG", 1)} <= kinds


@pytest.mark.asyncio
async def test_the_autopilot_hanging_up_loses_the_link_at_once(
    pair: tuple[MemoryTransport, FakeAutopilot],
) -> None:
    transport, fake = pair
    async with _link(transport) as link:
        await link.wait_heartbeat(HANG_GUARD_S)
        events = link.events()
        assert await anext(events) == LinkStatusChanged(True, link.state.last_heartbeat_s or 0.0)
        await fake.__aexit__(None, None, None)
        async with asyncio.timeout(HANG_GUARD_S):
            event = await anext(events)
        assert isinstance(event, LinkStatusChanged)
        assert not event.alive
        with pytest.raises(LinkLost, match="autopilot closed"):
            link.raise_if_lost()


# -- a crashed background task ends the flight ----------------------------------------------


@pytest.mark.asyncio
async def test_a_crashed_heartbeat_ends_the_link_with_the_task_and_the_cause() -> None:
    transport = ExplodingTransport("companion")
    autopilot_end = MemoryTransport("autopilot")
    transport._peer, autopilot_end._peer = autopilot_end, transport
    link = _link(transport)

    async def fly() -> None:
        async with asyncio.timeout(HANG_GUARD_S), link:
            await link.wait_heartbeat(HANG_GUARD_S)
            transport.explode = True
            # never true: only the failure can end this wait
            await link.wait_for_state(lambda s: s.heartbeats < 0)

    async with FakeAutopilot(sysid=S, transport=autopilot_end, heartbeat_period_s=0.02):
        with pytest.raises(LinkTaskFailed) as info:
            await fly()
    assert info.value.task_name == "heartbeat"
    assert isinstance(info.value.cause, RuntimeError)
    assert "'heartbeat' failed: RuntimeError: radio driver on fire" in str(info.value)
    assert info.value.__cause__ is info.value.cause
    assert link.failed is info.value


@pytest.mark.asyncio
async def test_a_crashed_streamer_cancels_the_flight_even_when_it_does_not_wait_on_the_link(
    pair: tuple[MemoryTransport, FakeAutopilot],
) -> None:
    transport, _fake = pair
    follower = BrokenFollower(fail_at=3)
    link = _link(transport)

    async def fly() -> None:
        async with asyncio.timeout(HANG_GUARD_S), link, SetpointStreamer(link, follower):
            await asyncio.sleep(10 * HANG_GUARD_S)  # a flight busy elsewhere

    with pytest.raises(LinkTaskFailed, match=r"setpoint streamer.*ZeroDivisionError: planner bug"):
        await fly()
    assert follower.calls == 3


@pytest.mark.asyncio
async def test_the_shutdown_after_a_crash_may_still_command_hold(
    pair: tuple[MemoryTransport, FakeAutopilot],
) -> None:
    transport, fake = pair
    link = _link(transport)

    async def fly() -> None:
        async with asyncio.timeout(HANG_GUARD_S), link:
            await link.wait_heartbeat(HANG_GUARD_S)
            async with SetpointStreamer(link, BrokenFollower(fail_at=2)):
                try:
                    await asyncio.sleep(10 * HANG_GUARD_S)
                except asyncio.CancelledError:
                    await link.set_mode(FlightMode.HOLD)
                    raise

    with pytest.raises(LinkTaskFailed, match="setpoint streamer"):
        await fly()
    (command,) = fake.of_type("COMMAND_LONG")
    assert command.msg.command == mavlink.MAV_CMD_DO_SET_MODE


@pytest.mark.asyncio
async def test_every_waiter_on_the_link_gets_the_failure(
    pair: tuple[MemoryTransport, FakeAutopilot],
) -> None:
    transport, fake = pair
    fake.policies[400] = CommandPolicy(silent=True)
    link = _link(transport)
    entered = asyncio.Event()
    crash = asyncio.Event()

    async def flight() -> None:
        async with link:
            await link.wait_heartbeat(HANG_GUARD_S)
            entered.set()
            await crash.wait()
            link.start_task("injected", _raise_soon())
            await asyncio.sleep(10 * HANG_GUARD_S)

    async def consume_events() -> None:
        await entered.wait()
        async for _event in link.events():
            pass

    async def wait_for_state() -> None:
        await entered.wait()
        await link.wait_for_state(lambda s: s.heartbeats < 0)

    async def command() -> None:
        await entered.wait()
        crash.set()
        await link.command_long(400, [1.0], timeout_s=10 * HANG_GUARD_S, retries=0)

    async with asyncio.timeout(HANG_GUARD_S):
        results = await asyncio.gather(
            flight(), consume_events(), wait_for_state(), command(), return_exceptions=True
        )
    assert [type(r) for r in results] == [LinkTaskFailed] * 4
    assert all(r is link.failed for r in results)
    assert link.failed is not None
    assert link.failed.task_name == "injected"
    with pytest.raises(LinkTaskFailed):
        link.raise_if_lost()


async def _raise_soon() -> None:
    await asyncio.sleep(0)
    raise OSError("injected")


@pytest.mark.asyncio
async def test_a_link_can_be_entered_again_after_a_failure(
    pair: tuple[MemoryTransport, FakeAutopilot],
) -> None:
    transport, fake = pair
    link = _link(transport)

    async def crash() -> None:
        async with asyncio.timeout(HANG_GUARD_S), link:
            link.start_task("injected", _raise_soon())
            await asyncio.sleep(10 * HANG_GUARD_S)

    with pytest.raises(LinkTaskFailed):
        await crash()
    await _until(lambda: fake.lost)  # the autopilot saw the hang-up, and reconnects
    assert fake.transport is not None
    await fake.transport.open(Receiver(fake._on_bytes, fake.lost.append, lambda _r: None))
    async with link:
        assert link.failed is None
        state = await link.wait_heartbeat(HANG_GUARD_S)
        assert state.link_alive


@pytest.mark.asyncio
async def test_start_task_needs_an_open_link() -> None:
    link = _link(memory_pair()[0])
    coro = _raise_soon()
    with pytest.raises(RuntimeError, match="not open"):
        link.start_task("too early", coro)
    assert inspect.getcoroutinestate(coro) == "CORO_CLOSED"  # so never "never awaited"
