"""MemoryBus: the in-process PeerBus, signed and verified like MqttBus; forgeries and floods."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from companion.adapters.bus_api import InboundMessage
from companion.adapters.memory_bus import MemoryBus, MemoryHub
from companion.adapters.peer_bus import DEFAULT_QUEUE_SIZES
from companion.core.geometry import LocalNED
from companion.core.vtbt import VtAssignment
from companion.errors import ConfigError
from companion.protocol.peer_auth import Roster, sign
from companion.protocol.peer_filter import LAG_WINDOW
from companion.protocol.peer_wire import EventMsg, ObstaclesMsg, encode
from companion.protocol.topics import TopicKind
from companion.protocol.vehicle_state import VelocityNED

KEYS = {sysid: Ed25519PrivateKey.generate() for sysid in (2, 3, 4, 5)}
ROSTER = Roster.of_private(KEYS)
FORGER = Ed25519PrivateKey.generate()


class FakeClock:
    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def secure(hub: MemoryHub, sysid: int, **kwargs: Any) -> MemoryBus:
    return MemoryBus(hub, "m", sysid, private_key=KEYS[sysid], roster=ROSTER, **kwargs)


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
    async with (
        secure(hub, 2, clock=a_clock, steady_clock=clock) as a,
        secure(hub, 3, clock=clock, steady_clock=clock) as b,
    ):
        await a.publish_obstacles([(1, 1)])
        assert (TopicKind.OBSTACLES, 2) in _drain(b)
        assert a.drops["own"] >= 1

        hub.deliver("other/retained", b"x", retain=True)
        hub.deliver(
            "uavtrack/m/uav/2/events", sign(KEYS[2], "uavtrack/m/uav/2/events", b"{1}"), False
        )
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

        async with secure(hub, 4, clock=clock, steady_clock=clock) as c:
            _drain(b)
            c.kill()
        statuses = [m for m in _drain(b) if m[0] is TopicKind.STATUS]
        assert statuses == [(TopicKind.STATUS, 4)]
        assert hub.retained["uavtrack/m/uav/4/status"].find(b'"reason":"lost"') > 0
        assert b"sig" in hub.retained["uavtrack/m/uav/4/status"]  # the will is signed too

    # a late joiner gets the retained statuses: 2 and 3 left cleanly, 4 was lost
    async with secure(hub, 5, clock=clock, steady_clock=clock) as late:
        kinds = _drain(late)
    assert sorted(kinds) == [(TopicKind.STATUS, 2), (TopicKind.STATUS, 3), (TopicKind.STATUS, 4)]
    # nothing of the others' was refused (the retained junk is another application's)
    assert late.drops == {"own": 2, "foreign_topic": 1}


@pytest.mark.asyncio
async def test_an_assignment_arrives_as_the_core_object() -> None:
    hub = MemoryHub()
    sent = VtAssignment(term=7, main=2, targets={2: (5, 5), 3: (5, 8)}, base=(5, 5), step=7)
    async with secure(hub, 2) as a, secure(hub, 3) as b:
        _drain(b)
        msg = await a.publish_assignment(sent)
        (inbound,) = _drain_messages(b)
    assert inbound.topic == "uavtrack/m/uav/2/vt"
    assert inbound.message == msg
    assert inbound.assignment == VtAssignment(term=7, main=2, targets={2: (5, 5), 3: (5, 8)})
    assert inbound.obstacles is None


@pytest.mark.asyncio
async def test_publishing_on_a_closed_bus_is_counted_not_raised() -> None:
    bus = secure(MemoryHub(), 2)
    await bus.publish_event("aborted")
    assert bus.send_drops["not_connected"] == 1
    assert bus.sent["event"] == 1


@pytest.mark.parametrize(
    ("kwargs", "key", "reason"),
    [
        pytest.param({}, "auth", "insecure=True, explicitly", id="neither"),
        pytest.param({"insecure": True, "roster": ROSTER}, "insecure", "no key or roster", id="insecure-with-roster"),
        pytest.param({"private_key": KEYS[3], "roster": ROSTER}, "key", "not sysid 2's", id="someone-elses-key"),
        pytest.param({"private_key": KEYS[2], "roster": Roster.of_private({3: KEYS[3]})}, "roster", "sysid 2 has no key", id="not-in-roster"),
    ],
)  # fmt: skip
def test_authentication_is_on_unless_turned_off_explicitly(
    kwargs: dict[str, Any], key: str, reason: str
) -> None:
    with pytest.raises(ConfigError, match=reason) as caught:
        MemoryBus(MemoryHub(), "m", 2, **kwargs)
    assert caught.value.key == key


@pytest.mark.asyncio
async def test_an_insecure_bus_neither_signs_nor_verifies() -> None:
    hub = MemoryHub()
    async with MemoryBus(hub, "m", 2, insecure=True) as a, secure(hub, 3) as b:
        assert (a.signing, a.verifying, b.signing, b.verifying) == (False, False, True, True)
        _drain(a)
        await a.publish_event("failsafe")
        await b.publish_event("failsafe")
        assert _drain(b) == []
        assert b.drops["missing_signature"] == 2  # a's online status and its event
        assert _drain(a) == [(TopicKind.EVENT, 3)]


#: the epoch of a bus opened at FakeClock's default time
EPOCH = 1_000_000


def _event(sysid: int, seq: int, t: float = 1000.0, event: str = "caught", **details: Any) -> bytes:
    msg = EventMsg(sysid=sysid, epoch=EPOCH, seq=seq, t=t, event=event, details=details)  # type: ignore[arg-type]
    return encode(msg)


EVENTS = "uavtrack/m/uav/{}/events"

#: issue 8's forgeries, each as (topic and payload injected, the counter that must record it)
FORGERIES: dict[str, tuple[tuple[str, bytes], str]] = {
    "shared-events-topic": (("uavtrack/m/events", _event(99, 1, by=99)), "foreign_topic"),
    "unsigned": ((EVENTS.format(4), _event(4, 1, by=99)), "missing_signature"),
    "forgers-key": ((EVENTS.format(4), sign(FORGER, EVENTS.format(4), _event(4, 1))), "bad_signature"),
    "other-trackers-key": ((EVENTS.format(4), sign(KEYS[5], EVENTS.format(4), _event(4, 1))), "bad_signature"),
    "not-in-fleet": ((EVENTS.format(99), sign(FORGER, EVENTS.format(99), _event(99, 1))), "unknown_sender"),
    "payload-sysid-differs": ((EVENTS.format(5), sign(KEYS[5], EVENTS.format(5), _event(4, 1))), "topic_sysid_mismatch"),
    "replayed": ((EVENTS.format(5), sign(KEYS[5], EVENTS.format(5), _event(5, 0, event="failsafe"))), "duplicate"),
}  # fmt: skip
#: what a fleet member's subtree may cost in signature checks in one second
BURST = 200


@pytest.mark.parametrize("name", list(FORGERIES))
@pytest.mark.asyncio
async def test_ten_thousand_forgeries_are_each_counted_and_the_genuine_still_arrives(
    name: str,
) -> None:
    (topic, payload), counter = FORGERIES[name]
    hub = MemoryHub()
    clock = FakeClock()
    async with secure(hub, 3, clock=clock, steady_clock=clock, max_verify_rate_hz=BURST) as us:
        async with secure(hub, 5, clock=clock, steady_clock=clock) as peer:
            assert peer.epoch == EPOCH
            # the genuine peer's first event: the baseline replays are judged by
            first = sign(KEYS[5], EVENTS.format(5), _event(5, 0, event="failsafe"))
            hub.deliver(EVENTS.format(5), first, False)
            before = us.drops.copy()
            for _ in range(10_000):
                hub.deliver(topic, payload, retain=False)
            injected = {reason: n - before[reason] for reason, n in us.drops.items()}
            injected = {reason: n for reason, n in injected.items() if n}
            # every forgery is counted once: by its reason, or, past a second's worth of
            # signature checks on that subtree, as not worth checking
            assert sum(injected.values()) == 10_000
            assert set(injected) <= {counter, "verify_rate_limited"}
            assert injected[counter] >= 1
            assert injected.get("verify_rate_limited", 0) <= 10_000 - (BURST - 2)
            clock.t += 1.0  # the budget refills
            await peer.publish_event("escaped")
        kept = [m.message for m in _drain_messages(us) if m.message.sysid == 5]
        assert [m.event for m in kept if isinstance(m, EventMsg)] == ["failsafe", "escaped"]
        assert us.tracked_senders <= len(ROSTER)


@pytest.mark.asyncio
async def test_a_flood_of_obstacles_costs_states_and_assignments_nothing() -> None:
    # issue 8: ~190 obstacle messages/s starved the setpoints. Here a fleet member (it holds a
    # key: compromised or buggy) sends 10 000 while the main hunter sends its usual traffic.
    hub = MemoryHub()
    async with (
        secure(hub, 3, max_verify_rate_hz=1e9) as us,
        secure(hub, 4) as flooder,
        secure(hub, 2) as main,
    ):
        _drain(us)
        topic = "uavtrack/m/uav/4/obstacles"
        for k in range(10_000):
            msg = ObstaclesMsg(
                sysid=4, epoch=flooder.epoch, seq=10 + k, t=flooder._clock(), cells=[(k, k)]
            )
            hub.deliver(topic, sign(KEYS[4], topic, encode(msg)), retain=False)
            if k == 5_000:
                await main.publish_assignment(VtAssignment(term=1, main=2, targets={3: (1, 1)}))
        await main.publish_state(
            position_ned=LocalNED(0, 0, -20),
            position_cells=(0.0, 0.0),
            velocity_ned=VelocityNED(0, 0, 0),
            role="main",
            planner="straight",
            status="tracking",
        )
        sizes = us.queued_by_kind()
        assert all(sizes[kind] <= DEFAULT_QUEUE_SIZES[kind] for kind in TopicKind)
        cap = DEFAULT_QUEUE_SIZES[TopicKind.OBSTACLES]
        assert us.drops["queue_overflow_obstacles"] == 10_000 - cap
        kept = _drain_messages(us)
        # the assignment and the state are read after at most a queue's worth of obstacles
        kinds = [m.kind for m in kept]
        assert kinds.count(TopicKind.OBSTACLES) == cap
        assert TopicKind.VT_ASSIGNMENT in kinds
        assert TopicKind.STATE in kinds
        # the oldest obstacles made room: the newest ones are what is kept
        cells = [c for m in kept if m.obstacles for c in m.obstacles]
        assert cells[-1] == (9_999, 9_999)
    filt = us._filter
    assert sorted(filt.senders) == [2, 4]
    assert all(
        len(s.lags) <= LAG_WINDOW and len(s.last_seq) <= len(TopicKind)
        for s in filt.senders.values()
    )


@pytest.mark.asyncio
async def test_epoch_after_epoch_keeps_the_bookkeeping_flat() -> None:
    # issue 8: the staleness bookkeeping kept ~0.9 KB per distinct epoch, forever
    hub = MemoryHub()
    clock = FakeClock(5_000.0)
    async with secure(hub, 3, clock=clock, steady_clock=clock, max_verify_rate_hz=1e9) as us:
        topic = EVENTS.format(4)
        for epoch in range(10_000):
            payload = encode(EventMsg(sysid=4, epoch=epoch, seq=0, t=clock(), event="failsafe"))
            hub.deliver(topic, sign(KEYS[4], topic, payload), retain=False)
        assert us.drops == {
            "own": 1,
            "queue_overflow_event": 10_000 - DEFAULT_QUEUE_SIZES[TopicKind.EVENT],
        }
        assert us.tracked_senders == 1
        (state,) = us._filter.senders.values()
        assert (state.epoch, len(state.lags), len(state.last_seq)) == (9_999, LAG_WINDOW, 1)


@pytest.mark.asyncio
async def test_the_traffic_log_keeps_to_its_byte_budget(tmp_path: Path) -> None:
    hub = MemoryHub()
    log = tmp_path / "mqtt3.jsonl"
    async with secure(hub, 3, log_path=log, log_max_bytes=20_000) as us:
        for k in range(10_000):
            hub.deliver(EVENTS.format(4), _event(4, k), retain=False)  # unsigned: dropped, logged
        assert us.drops["missing_signature"] == 10_000
        assert us.log_dropped_lines > 9_000
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert log.stat().st_size < 20_000 + 200
    assert lines[-1]["budget_exceeded"] == 20_000
    # every record is either written or counted: the 10 000, and our online and offline
    # statuses, each out and back in as our own echo
    assert len(lines) - 1 + us.log_dropped_lines == 10_000 + 4


@pytest.mark.parametrize(
    "update",
    [
        pytest.param({"t": 1e9}, id="far-future-stamp"),
        pytest.param({"epoch": 2**62}, id="epoch-2^62"),
    ],
)
@pytest.mark.asyncio
async def test_unsigned_one_forged_message_cannot_hide_a_peer(update: dict[str, Any]) -> None:
    # issue 8: one message with a peer's sysid and a far-future stamp (or epoch 2^62) made all
    # of that peer's genuine messages count as stale, for good. Even without signatures it is
    # dropped, not adopted as the baseline.
    hub = MemoryHub()
    clock = FakeClock()
    async with (
        MemoryBus(hub, "m", 3, clock=clock, steady_clock=clock, insecure=True) as us,
        MemoryBus(hub, "m", 5, clock=clock, steady_clock=clock, insecure=True) as peer,
    ):
        _drain(us)
        fields = {"sysid": 5, "epoch": peer.epoch, "seq": 50, "t": clock(), "event": "caught"}
        hub.deliver(EVENTS.format(5), encode(EventMsg(**{**fields, **update})), retain=False)
        reason = "implausible_stamp" if "t" in update else "implausible_epoch"
        assert us.drops[reason] == 1
        clock.t += 0.1
        await peer.publish_event("failsafe")
        (kept,) = _drain_messages(us)
        assert (kept.message.sysid, kept.age_s) == (5, pytest.approx(0.0))


@pytest.mark.asyncio
async def test_our_wall_clock_stepped_back_hides_no_peer() -> None:
    # ages are taken on a steady clock: were they taken on the wall clock, an NTP step back of
    # ours would make every peer's stamps look an hour ahead, and all be refused
    hub = MemoryHub()
    wall, steady, peer_wall = FakeClock(), FakeClock(), FakeClock()
    async with (
        MemoryBus(hub, "m", 3, clock=wall, steady_clock=steady, insecure=True) as us,
        MemoryBus(hub, "m", 5, clock=peer_wall, steady_clock=steady, insecure=True) as peer,
    ):
        await peer.publish_event("failsafe")
        wall.t -= 3600.0
        for _ in range(3):
            steady.t += 0.1
            peer_wall.t += 0.1
            await peer.publish_event("failsafe")
        kept = [m for m in _drain_messages(us) if m.kind is TopicKind.EVENT]
        assert [m.age_s for m in kept] == pytest.approx([0.0] * 4)
        assert us.drops == {"own": 1}
