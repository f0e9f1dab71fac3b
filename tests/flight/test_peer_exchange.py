"""PeerExchange in one process: two signed trackers on a MemoryHub, one manual clock, no sockets."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import AsyncIterator
from dataclasses import dataclass, replace

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from companion.adapters.memory_bus import MemoryBus, MemoryHub
from companion.core.decision import Decision, GoalNotes, PathFrom, TickTrace
from companion.core.geometry import LocalNED
from companion.core.mission import Mission
from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.core.observation import ReportedCells
from companion.core.peers import GHOST_S
from companion.core.vtbt import VtAssignment
from companion.flight.peer_exchange import PeerExchange
from companion.protocol.peer_auth import Roster, sign
from companion.protocol.peer_wire import (
    EventMsg,
    ObstaclesMsg,
    PeerMessage,
    UavStateMsg,
    VtAssignmentMsg,
    encode,
)
from companion.protocol.sensing import TargetSighting
from companion.protocol.vehicle_state import VelocityNED

US, PEER = 2, 3
KEYS = {US: Ed25519PrivateKey.generate(), PEER: Ed25519PrivateKey.generate()}
ROSTER = Roster.of_private(KEYS)
#: 5 m/s East is one cell per step on the mission below (5 m cells, 1 s ticks)
ONE_CELL_EAST = VelocityNED(north_m_s=0.0, east_m_s=5.0, down_m_s=0.0)


class ManualClock:
    """Wall seconds that move only when a test says so."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class SenderClock:
    """A sender's bus clock: the shared time, ``delay_s`` behind, so its next message is late."""

    def __init__(self, clock: ManualClock) -> None:
        self.clock = clock
        self.delay_s = 0.0

    def __call__(self) -> float:
        return self.clock() - self.delay_s


@dataclass
class Fleet:
    clock: ManualClock
    peer_clock: SenderClock
    hub: MemoryHub
    us: PeerExchange
    us_bus: MemoryBus
    peer: PeerExchange
    peer_bus: MemoryBus


@pytest.fixture
def mission() -> Mission:
    # a fleet of two: a peer outside the mission's fleet is never believed
    mission = load_mission(shipped_missions_dir() / "open_field.toml").with_overrides(
        pursuers={"count": 2, "sysids": (US, PEER), "starts": ((2, 10), (2, 12))}
    )
    assert (mission.mission.tick_s, mission.map.cell_m) == (1.0, 5.0)
    return mission


async def settle() -> None:
    """Let the exchanges' receive loops take what the hub delivered."""
    for _ in range(5):
        await asyncio.sleep(0)


@contextlib.asynccontextmanager
async def fleet(mission: Mission, speed: float = 1.0) -> AsyncIterator[Fleet]:
    clock = ManualClock()
    peer_clock = SenderClock(clock)
    hub = MemoryHub()
    name = mission.mission.name
    async with (
        MemoryBus(
            hub, name, US, clock=clock, steady_clock=clock, private_key=KEYS[US], roster=ROSTER
        ) as us_bus,
        MemoryBus(
            hub,
            name,
            PEER,
            clock=peer_clock,
            steady_clock=clock,
            private_key=KEYS[PEER],
            roster=ROSTER,
        ) as peer_bus,
    ):
        frame = mission.frame()
        us = PeerExchange(us_bus, mission, frame, clock=clock, speed=speed)
        peer = PeerExchange(peer_bus, mission, frame, clock=clock, speed=speed)
        async with asyncio.TaskGroup() as tg:
            loops = [tg.create_task(us.run()), tg.create_task(peer.run())]
            try:
                await settle()
                yield Fleet(clock, peer_clock, hub, us, us_bus, peer, peer_bus)
            finally:
                for loop in loops:
                    loop.cancel()


def decision(role: str = "main", assignment: VtAssignment | None = None) -> Decision:
    return Decision(
        waypoints=(),
        path=(),
        role=role,  # type: ignore[arg-type]
        goal=None,
        planner="mtdstar",
        plan_status=None,
        expansions=0,
        bound=None,
        caught_by=None,
        in_area=True,
        vt_assignment=assignment,
        path_from=PathFrom.KEPT,
        goal_notes=GoalNotes(),
        trace=TickTrace(own_cell=(0, 0), start_cell=(0, 0), sensed_new=0, bt_status="SUCCESS"),
    )


async def publish(exchange: PeerExchange, cells: tuple[float, float], d: Decision) -> None:
    await exchange.publish(
        position_ned=LocalNED(north_m=cells[1] * 5.0, east_m=cells[0] * 5.0, down_m=-20.0),
        position_cells=cells,
        velocity_ned=ONE_CELL_EAST,
        decision=d,
    )


#: open_field's target transponder (``target.icao_address``)
TARGET_ICAO = 0xA1B2C3


def sighting(
    clock: ManualClock, x: float, age_s: float = 0.0, icao_address: int = TARGET_ICAO
) -> TargetSighting:
    return TargetSighting(
        icao_address=icao_address,
        callsign="TARGET",
        cell=(int(x), 5),
        position_cells=(x, 5.5),
        position_ned=LocalNED(north_m=27.5, east_m=x * 5.0, down_m=-20.0),
        velocity_ned=ONE_CELL_EAST,
        time_s=clock() - age_s,
    )


@pytest.mark.asyncio
async def test_a_peer_state_is_a_live_peer_moved_on_to_now(mission: Mission) -> None:
    async with fleet(mission) as f:
        await publish(f.peer, (4.0, 2.0), decision("support"))
        await settle()
        f.clock.t += 0.5
        (peer,) = f.us.peers()
    assert (peer.sysid, peer.role) == (PEER, "support")
    assert (peer.x, peer.y) == pytest.approx((4.5, 2.0))  # half a step at one cell per step


@pytest.mark.parametrize(
    ("step", "chase_s", "fleet_s"),
    [
        pytest.param(12, 12.3, 13.8, id="its-clock-moved-on"),
        # a recording from before the clock was on the wire: the step's start, whole steps on
        pytest.param(12, None, 13.0, id="a-step-only"),
        pytest.param(None, None, None, id="neither"),
    ],
)
@pytest.mark.asyncio
async def test_the_fleets_chase_clock_is_a_peers_moved_on_to_now(
    mission: Mission, step: int | None, chase_s: float | None, fleet_s: float | None
) -> None:
    async with fleet(mission) as f:
        await f.peer.publish(
            position_ned=LocalNED(north_m=10.0, east_m=20.0, down_m=-20.0),
            position_cells=(4.0, 2.0),
            velocity_ned=ONE_CELL_EAST,
            decision=decision(),
            step=step,
            chase_s=chase_s,
        )
        await settle()
        f.clock.t += 1.5
        assert f.us.fleet_chase_s() == (None if fleet_s is None else pytest.approx(fleet_s))
        f.clock.t += 10.0  # stale: no longer the fleet's
        assert f.us.fleet_chase_s() is None


@pytest.mark.asyncio
async def test_the_separation_guard_sees_a_peer_moved_on_with_its_velocity(
    mission: Mission,
) -> None:
    async with fleet(mission) as f:
        await publish(f.peer, (4.0, 2.0), decision("support"))
        await settle()
        f.clock.t += 0.5
        (peer,) = f.us.neighbours()
    assert peer.sysid == PEER
    assert (peer.x, peer.y, peer.vx, peer.vy) == pytest.approx((4.5, 2.0, 1.0, 0.0))


@pytest.mark.asyncio
async def test_a_peer_heard_more_than_a_tick_ago_may_also_be_holding(mission: Mission) -> None:
    """A blind companion holds; until its next report the guard keeps away from both where the
    peer would have flown on to and where it would have braked."""
    async with fleet(mission) as f:
        await publish(f.peer, (4.0, 2.0), decision("support"))
        await settle()
        f.clock.t += 2.5
        moved_on, held = f.us.neighbours()
    assert (moved_on.sysid, held.sysid) == (PEER, PEER)
    assert (moved_on.x, moved_on.y, moved_on.vx) == pytest.approx((6.5, 2.0, 1.0))
    assert (held.x, held.y, held.vx, held.vy) == pytest.approx((5.0, 2.0, 0.0, 0.0))


@pytest.mark.asyncio
@pytest.mark.parametrize("offline", [False, True], ids=["silent", "offline"])
async def test_a_peer_gone_silent_is_kept_away_from_where_it_last_was(
    mission: Mission, offline: bool
) -> None:
    """A frozen or killed companion's vehicle holds where it was: the guard still sees it there
    (braked within a tick of its velocity), for GHOST_S, even after its will said offline."""
    async with fleet(mission) as f:
        await publish(f.peer, (4.0, 2.0), decision("support"))
        await settle()
        if offline:
            f.us.table.set_offline(PEER)
        f.clock.t += 10.0
        assert f.us.peers() == ()  # no longer a peer for the election or VTB-T
        (ghost,) = f.us.neighbours()
        f.clock.t += GHOST_S
        assert f.us.neighbours() == ()
    assert (ghost.sysid, ghost.x, ghost.y, ghost.vx, ghost.vy) == pytest.approx(
        (PEER, 5.0, 2.0, 0.0, 0.0)
    )


@pytest.mark.parametrize("speed", [1.0, 10.0], ids=["real-time", "speed-10"])
@pytest.mark.asyncio
async def test_a_state_is_dropped_by_the_one_rule_once_stale(
    mission: Mission, speed: float
) -> None:
    async with fleet(mission, speed) as f:
        live_wall_s = f.us.table.freshness.live_s / speed
        await publish(f.peer, (4.0, 2.0), decision("support"))
        await settle()
        f.clock.t += live_wall_s - 0.01
        assert [p.sysid for p in f.us.peers()] == [PEER]
        f.clock.t += 0.02
        assert f.us.peers() == ()


@pytest.mark.asyncio
async def test_a_state_late_on_arrival_is_dropped_by_the_table_not_the_bus(
    mission: Mission,
) -> None:
    async with fleet(mission) as f:
        await publish(f.peer, (4.0, 2.0), decision("support"))
        await settle()
        f.clock.t += 0.1
        # the next report sat in a queue for longer than the live bound (3 ticks = 3 s)
        f.peer_clock.delay_s = 3.5
        await publish(f.peer, (9.0, 9.0), decision("support"))
        await settle()
        (peer,) = f.us.peers()
        assert peer.x == pytest.approx(4.1)  # still the first report, moved on by 0.1 step
        assert "stale" not in f.us_bus.drops
        f.clock.t += 3.0
        assert f.us.peers() == ()


@pytest.mark.asyncio
async def test_a_relayed_sighting_is_dated_by_the_peers_age_plus_transit(
    mission: Mission,
) -> None:
    async with fleet(mission) as f:
        await publish(f.peer, (0.0, 0.0), decision())  # sets the peer's transit baseline
        f.peer.own_sighting(sighting(f.clock, 10.0, age_s=0.4))
        f.peer_clock.delay_s = 0.2  # the relay is 0.2 s in transit
        await publish(f.peer, (0.0, 0.0), decision())
        await settle()
        relayed = f.us.fresh_sighting()
        assert relayed is not None, f.us.drops()
        assert relayed.source_sysid == PEER
        assert relayed.as_of_s == pytest.approx(f.us.now_s() - 0.6)
        target = f.us.target()
        assert target is not None
        assert target.x == pytest.approx(10.6)  # moved on by its 0.6 s at one cell per step


@pytest.mark.asyncio
async def test_an_older_relayed_sighting_does_not_displace_our_own(mission: Mission) -> None:
    async with fleet(mission) as f:
        f.us.own_sighting(sighting(f.clock, 12.0))
        f.peer.own_sighting(sighting(f.clock, 10.0, age_s=0.4))
        await publish(f.peer, (0.0, 0.0), decision())
        await settle()
        own = f.us.fresh_sighting()
        assert own is not None
        assert (own.source_sysid, own.x) == (US, 12.0)


@pytest.mark.asyncio
async def test_other_adsb_traffic_is_counted_and_never_taken_for_the_target(
    mission: Mission,
) -> None:
    async with fleet(mission) as f:
        f.us.own_sighting(sighting(f.clock, 10.0))
        for decoy in (0xA1B2C4, 0x123456):
            f.us.own_sighting(sighting(f.clock, 20.0, icao_address=decoy))
        target = f.us.target()
        assert target is not None
        assert target.x == pytest.approx(10.0)
        assert f.us.drops()["adsb"] == {"other_traffic": 2}
        await publish(f.us, (0.0, 0.0), decision())
        await settle()
        assert f.us_bus.sent["target"] == 1  # only the target is relayed


@pytest.mark.asyncio
async def test_our_own_sighting_is_published_once_with_its_age(mission: Mission) -> None:
    async with fleet(mission) as f:
        f.us.own_sighting(sighting(f.clock, 10.0, age_s=0.25))
        await publish(f.us, (0.0, 0.0), decision())
        await publish(f.us, (0.0, 0.0), decision())
        await settle()
        assert f.us_bus.sent["target"] == 1
        relayed = f.peer.fresh_sighting()
        assert relayed is not None
        assert (relayed.source_sysid, relayed.as_of_s) == (US, pytest.approx(f.clock() - 0.25))


@pytest.mark.asyncio
@pytest.mark.parametrize("goal", [(12, 7), None], ids=["goal", "no-goal"])
async def test_our_state_names_the_goal_we_plan_to(
    mission: Mission, monkeypatch: pytest.MonkeyPatch, goal: tuple[int, int] | None
) -> None:
    sent: list[PeerMessage] = []
    async with fleet(mission) as f:
        real = f.us_bus.publish

        async def spy(message: PeerMessage) -> bool:
            sent.append(message)
            return await real(message)

        monkeypatch.setattr(f.us_bus, "publish", spy)
        await publish(f.us, (3.0, 5.0), replace(decision(), goal=goal))
    states = [m for m in sent if isinstance(m, UavStateMsg)]
    assert [m.goal for m in states] == [goal]


@pytest.mark.asyncio
async def test_an_assignment_round_trips_as_a_typed_object(mission: Mission) -> None:
    ours = VtAssignment(term=4, main=US, targets={US: (10, 5), PEER: (10, 8)}, base=(10, 5), step=4)
    async with fleet(mission) as f:
        await publish(f.us, (3.0, 5.0), decision("main", ours))
        await settle()
        received = f.peer.assignment(step=17)
    assert received == VtAssignment(term=4, main=US, targets=dict(ours.targets), step=17)


@pytest.mark.asyncio
async def test_only_the_main_hunter_publishes_its_assignment(mission: Mission) -> None:
    theirs = VtAssignment(term=4, main=PEER, targets={US: (10, 5), PEER: (10, 8)})
    async with fleet(mission) as f:
        await publish(f.us, (3.0, 5.0), decision("support", theirs))
        await settle()
        assert f.us_bus.sent["vt_assignment"] == 0
        assert f.peer.assignment(step=1) is None


@pytest.mark.asyncio
async def test_an_assignment_expires_by_the_one_rule(mission: Mission) -> None:
    ours = VtAssignment(term=4, main=US, targets={US: (10, 5), PEER: (10, 8)})
    async with fleet(mission) as f:
        await publish(f.us, (3.0, 5.0), decision("main", ours))
        await settle()
        f.clock.t += f.peer.table.freshness.assignment_s - 0.01
        assert f.peer.assignment(step=5) is not None
        f.clock.t += 0.02
        assert f.peer.assignment(step=6) is None


@pytest.mark.asyncio
async def test_sensed_obstacles_are_published_once(mission: Mission) -> None:
    async with fleet(mission) as f:
        f.us.sensed({(1, 1), (2, 2)})
        await publish(f.us, (0.0, 0.0), decision())
        await settle()
        # believed: within our sensor range of where we said we were
        assert f.peer.take_obstacles() == (ReportedCells(US, ((1, 1), (2, 2))),)
        f.us.sensed({(2, 2), (3, 3)})
        await publish(f.us, (0.0, 0.0), decision())
        await publish(f.us, (0.0, 0.0), decision())
        await settle()
        assert f.peer.take_obstacles() == (ReportedCells(US, ((3, 3),)),)
        assert f.us_bus.sent["obstacles"] == 2


@pytest.mark.parametrize("goes", ["clean-exit", "will"])
@pytest.mark.asyncio
async def test_an_offline_status_removes_the_peer(mission: Mission, goes: str) -> None:
    async with fleet(mission) as f:
        await publish(f.peer, (4.0, 2.0), decision("support"))
        await settle()
        assert [p.sysid for p in f.us.peers()] == [PEER]
        if goes == "will":
            f.peer_bus.kill()
        else:
            await f.peer_bus.__aexit__(None, None, None)
        await settle()
        assert f.us.peers() == ()
        assert f.us.table.offline == {PEER}


async def _peer_beside_the_target(f: Fleet, peer_x: float) -> None:
    """We see the target at (10, 5.5); the peer says it is at (peer_x, 5.5)."""
    f.us.own_sighting(sighting(f.clock, 10.0))
    await publish(f.peer, (peer_x, 5.5), decision())
    await settle()


@pytest.mark.parametrize(
    ("peer_x", "details", "ended", "refused"),
    [
        pytest.param(10.4, {"step": 9}, ("caught", PEER), None, id="caught-by-the-sender"),
        pytest.param(10.4, {"by": PEER, "step": 9}, ("caught", PEER), None, id="by-itself"),
        pytest.param(10.4, {"by": 99, "step": 9}, None, "not_member", id="by-a-stranger"),
        pytest.param(10.4, {"by": US, "step": 9}, None, "claims_for_us", id="says-we-caught"),
        pytest.param(30.0, {"step": 9}, None, "too_far", id="far-from-the-target"),
    ],
)
@pytest.mark.asyncio
async def test_a_capture_claim_ends_the_chase_only_when_plausible(
    mission: Mission,
    peer_x: float,
    details: dict[str, int],
    ended: tuple[str, int] | None,
    refused: str | None,
) -> None:
    async with fleet(mission) as f:
        await _peer_beside_the_target(f, peer_x)
        await f.peer_bus.publish_event("failsafe", {"why": "not an ending"})
        await settle()
        assert f.us.ended is None
        await f.peer_bus.publish_event("caught", details)
        await settle()
        assert f.us.ended == ended
        assert f.us.ended_step == (9 if ended else None)  # the step the catcher said
        assert f.us.claims.drops == ({} if refused is None else {refused: 1})


@pytest.mark.asyncio
async def test_a_capture_read_after_a_stall_is_believed_at_its_own_time(mission: Mission) -> None:
    """We stalled 5 s (longer than the 3 s staleness bound): the catcher's last state and its
    claim, sent half a second into our stall, are read only now. Dated by their transit they
    agree with the sighting we had then, so the capture stands (CI run 11: two trackers that
    refused it flew on and recorded their own capture two steps after the world's)."""
    async with fleet(mission) as f:
        await _peer_beside_the_target(f, 10.4)
        f.clock.t += 5.0
        f.peer_clock.delay_s = 4.5
        await publish(f.peer, (10.4, 5.5), decision())
        f.peer_clock.delay_s = 4.4
        await f.peer_bus.publish_event("caught", {"step": 9})
        await settle()
        assert f.us.claims.drops == {}
        assert f.us.ended == ("caught", PEER)


@pytest.mark.asyncio
async def test_a_peer_that_aborts_is_one_tracker_fewer_not_the_end(mission: Mission) -> None:
    async with fleet(mission) as f:
        await _peer_beside_the_target(f, 10.4)
        await f.peer_bus.publish_event("aborted", {"why": "mode taken away"})
        await settle()
        assert f.us.ended is None
        assert PEER in f.us.table.offline


@pytest.mark.asyncio
async def test_run_ends_when_the_bus_closes(mission: Mission) -> None:
    hub = MemoryHub()
    async with MemoryBus(hub, mission.mission.name, US, insecure=True) as bus:
        exchange = PeerExchange(bus, mission, mission.frame(), clock=ManualClock())
        async with asyncio.TaskGroup() as tg:
            loop = tg.create_task(exchange.run())
            await settle()
            assert not loop.done()
            await bus.__aexit__(None, None, None)
    assert loop.done()


def _forged(f: Fleet, topic: str, payload: bytes, key: Ed25519PrivateKey | None) -> None:
    f.hub.deliver(topic, payload if key is None else sign(key, topic, payload), retain=False)


@pytest.mark.parametrize(
    "key",
    [
        pytest.param(None, id="unsigned"),
        pytest.param(Ed25519PrivateKey.generate(), id="outsider-key"),
    ],
)
@pytest.mark.asyncio
async def test_forged_events_obstacles_and_assignments_change_nothing(
    mission: Mission, key: Ed25519PrivateKey | None
) -> None:
    # issue 8: one forged "caught by 99" ended every mission, forged obstacles walled the map,
    # a forged assignment sent two vehicles to one cell
    async with fleet(mission) as f:
        name = mission.mission.name
        env = {"epoch": f.peer_bus.epoch, "t": f.clock()}
        caught = EventMsg(sysid=PEER, seq=100, event="caught", details={"by": 99}, **env)
        walls = ObstaclesMsg(
            sysid=PEER, seq=101, cells=[(x, y) for x in range(20) for y in range(20)], **env
        )
        vt = VtAssignmentMsg(
            sysid=PEER, seq=102, term=9, main_sysid=PEER, targets={US: (7, 7), PEER: (7, 7)}, **env
        )
        for kind, msg in (("events", caught), ("obstacles", walls), ("vt", vt)):
            _forged(f, f"uavtrack/{name}/uav/{PEER}/{kind}", encode(msg), key)
        # and the shared topics of old, which nobody reads any more
        _forged(f, f"uavtrack/{name}/events", encode(caught), key)
        await settle()
        assert f.us.ended is None
        assert f.us.take_obstacles() == ()
        assert f.us.assignment(step=1) is None
        reason = "missing_signature" if key is None else "bad_signature"
        assert f.us_bus.drops[reason] == 3
        assert f.us_bus.drops["foreign_topic"] == 1
        # the genuine peer is still heard
        await _peer_beside_the_target(f, 10.4)
        await f.peer_bus.publish_event("caught", {"by": PEER})
        await settle()
        assert f.us.ended == ("caught", PEER)


@pytest.mark.asyncio
async def test_an_assignment_for_another_main_hunter_is_not_obeyed(mission: Mission) -> None:
    # the peer signs it itself, but names us as the main hunter: it may speak only for itself
    async with fleet(mission) as f:
        forged = VtAssignment(term=4, main=US, targets={US: (10, 5), PEER: (10, 5)})
        await f.peer_bus.publish_assignment(forged)
        await settle()
        assert f.us.assignment(step=1) is None
        assert f.us_bus.drops["author_mismatch"] == 1


@pytest.mark.asyncio
async def test_an_authenticated_peer_cannot_wall_the_map(mission: Mission) -> None:
    # it may lie about what it sensed, but only within its sensor's reach of where it says it is
    async with fleet(mission) as f:
        await publish(f.peer, (2.0, 2.0), decision())
        await settle()
        await f.peer_bus.publish_obstacles([(x, y) for x in range(40) for y in range(20)])
        await settle()
        assert f.us.take_obstacles() == ()  # more cells than one scan can find: refused whole
        assert f.us.drops()["obstacle_reports"] == {"too_many_cells": 1}
        await f.peer_bus.publish_obstacles([(x, y) for x in range(15) for y in range(15)])
        await settle()
        (report,) = f.us.take_obstacles()
        assert report.reporter == PEER
        # its sensor's range, a cell of slack, and how far it can have flown in a tick
        speed = mission.pursuers.speed_ratio * mission.target.speed_cells_per_step
        reach = mission.pursuers.sensor_range_cells + 1.0 + math.sqrt(0.5) + speed
        assert all(math.hypot(x + 0.5 - 2.0, y + 0.5 - 2.0) <= reach for x, y in report.cells)
        refused = f.us.drops()["obstacle_cells"]["out_of_range"]
        assert refused == 225 - len(report.cells)
        assert refused > 0


@pytest.mark.asyncio
async def test_a_sighting_on_top_of_a_tracker_is_an_outlier(mission: Mission) -> None:
    async with fleet(mission) as f:
        f.us.own_position(30.0, 5.5)
        await publish(f.peer, (2.0, 2.0), decision())
        f.peer.own_sighting(sighting(f.clock, 30.0))  # says the target sits on us
        await publish(f.peer, (2.0, 2.0), decision())
        await settle()
        assert f.us.fresh_sighting() is None
        assert sum(f.us.drops()["sightings"].values()) == 1


@pytest.mark.asyncio
async def test_a_stalled_tracker_catches_up_only_on_news_sent_after_its_stall(
    mission: Mission,
) -> None:
    """T2 (docs/architecture.md): a main hunter woken from SIGSTOP reads the queue first; what
    the peers sent while it was stopped arrives late, and only a message sent just now says the
    queue ahead of it has been read."""
    async with fleet(mission) as f:
        await publish(f.peer, (4.0, 2.0), decision("support"))
        await settle()
        async with asyncio.TaskGroup() as tg:
            waiting = tg.create_task(f.us.caught_up(timeout_s=30.0))
            await settle()
            f.peer_clock.delay_s = 2.5  # queued at the broker while we were stopped
            await publish(f.peer, (5.0, 2.0), decision("main"))
            await settle()
            assert not waiting.done()
            f.peer_clock.delay_s = 0.0
            await publish(f.peer, (6.0, 2.0), decision("main"))
            await settle()
            assert waiting.done()
        assert waiting.result()


@pytest.mark.asyncio
async def test_a_tracker_no_peer_talks_to_stops_waiting_to_catch_up(mission: Mission) -> None:
    async with fleet(mission) as f:
        assert not await f.us.caught_up(timeout_s=0.01)
