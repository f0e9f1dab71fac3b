"""The peer exchange of one tracker: bus messages into the peer table, decisions onto the bus.

Inbound, every message the bus kept (on an authenticated bus: signed by its author, in the
author's own ``uav/<sysid>/`` subtree, neither a replay nor implausibly stamped; see
``companion/adapters/peer_bus.py``) becomes a ``PeerTable`` update, dated by when its data was
true: the arrival time minus the bus's transit age (capped) and, for a relayed sighting, minus
the age its sender reported. Outbound, each tick publishes this tracker's state, its own newest
sighting, the obstacle cells it sensed that were never published, and, when it is the main
hunter, its virtual-target assignment.

What an authenticated peer can still lie about is judged before it changes anything, by the
pure checkers of ``companion.core.plausibility``: a relayed sighting against the others and our
own ADS-B (``SightingGate``), obstacle reports against the reporter's sensor range and a rate
(``ObstacleReports``; the pursuer keeps them as hearsay our own sensor can clear), and a claim
that the chase ended against where the claimer and the target were (``CaptureClaims``). A peer
saying it aborted is one tracker fewer, not the end of the chase. Every refusal is counted.

Times. The injected clock gives wall seconds (the link's clock: own sightings are dated on it);
the table keeps simulated seconds, ``speed`` per wall second, so its staleness rule
(``companion/core/peers.py``) is the same in ticks at every ``--speed``. Wire ages stay in wall
seconds: sender and receiver fly at the same speed.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Iterable

from companion.adapters.bus_api import InboundMessage, PeerBus
from companion.core.decision import Decision
from companion.core.geometry import GridFrame, LocalNED
from companion.core.grid import Cell
from companion.core.mission import Mission
from companion.core.observation import PeerObs, ReportedCells, TargetObs
from companion.core.peers import Freshness, PeerState, PeerTable, Sighting
from companion.core.plausibility.capture_claims import CaptureClaims
from companion.core.plausibility.limits import DatedPoint, FleetLimits
from companion.core.plausibility.obstacle_reports import ObstacleReports
from companion.core.plausibility.sightings import SightingGate
from companion.core.separation import Neighbour
from companion.core.vtbt import VtAssignment
from companion.flight.fleet_steps import fleet_chase_s
from companion.protocol.peer_wire import (
    EventMsg,
    ObstaclesMsg,
    TargetMsg,
    UavStateMsg,
    UavStatusMsg,
    VtAssignmentMsg,
)
from companion.protocol.sensing import TargetIdentity, TargetSighting
from companion.protocol.vehicle_state import VelocityNED

log = logging.getLogger(__name__)

#: A transit age beyond this (wall seconds) is taken as this: one odd delivery (a clock step the
#: lag window has not forgotten yet) must not age data without bound.
MAX_TRANSIT_S = 5.0
#: A peer message whose transit age is at most this (wall seconds) was sent just now: once one
#: arrives, everything the broker queued for us before it has been read (one ordered stream).
FRESH_AGE_S = 0.25
#: The events that end the chase for every tracker, once judged plausible.
ENDING_EVENTS = frozenset({"caught", "escaped"})
_STILL = VelocityNED(0.0, 0.0, 0.0)


class PeerExchange:
    """Translates between the peer bus and this tracker's ``PeerTable``.

    Args:
        bus: the peer bus (``MqttBus`` live, ``MemoryBus`` in tests); its sysid is ours.
        mission: the validated mission (``tick_s``, ``cell_m``).
        frame: the grid frame (NED ⇄ cells).
        clock: wall seconds, monotonic; the clock ``TargetSighting.time_s`` is stamped on.
        speed: simulated seconds per wall second (``--speed``; 1 on a real vehicle).

    Attributes:
        table: what this tracker knows of the others.
        updated: set whenever a sighting (ours or an accepted peer's) or an assignment changed
            the table; the tracking loop waits on it to re-decide at once
            (``companion/flight/reaction.py``) and clears it.
        fresh_heard: messages received that were sent just now (``FRESH_AGE_S``);
            ``caught_up`` waits for the next one.
    """

    def __init__(
        self,
        bus: PeerBus,
        mission: Mission,
        frame: GridFrame,
        *,
        clock: Callable[[], float],
        speed: float = 1.0,
    ) -> None:
        tick_s = mission.mission.tick_s
        self._tick_s = tick_s
        self._bus = bus
        self._sysid = bus.sysid
        self._frame = frame
        self._clock = clock
        self._speed = speed
        # MAVLink velocities are m/s of simulated time; the core wants cells per step.
        self._cells_per_step_per_m_s = tick_s / mission.map.cell_m
        self.table = PeerTable(bus.sysid, Freshness.for_mission(tick_s, speed))
        # a claim is dated by its transit, which is capped: older than the cap it has no date
        limits = FleetLimits.for_mission(
            mission, self.table.freshness.live_s, claim_age_s=MAX_TRANSIT_S * speed
        )
        self.claims = CaptureClaims(limits, bus.sysid)
        self.gate = SightingGate(limits, bus.sysid, mission.target.detection_range_cells)
        self.reports = ObstacleReports(limits, bus.sysid)
        self._own_position: DatedPoint | None = None
        self._own_sighting: TargetSighting | None = None
        self.identity = TargetIdentity(mission.target.icao_address, mission.target.callsign)
        #: ADS-B reports of aircraft that are not the target (other traffic, ignored)
        self.other_traffic = 0
        self._sensed_since_publish: set[Cell] = set()
        self._published_obstacles: set[Cell] = set()
        self.updated = asyncio.Event()
        self.fresh_heard = 0
        self._fresh = asyncio.Event()

    def now_s(self) -> float:
        """Now in simulated seconds, the table's time."""
        return self._clock() * self._speed

    # -- inbound -------------------------------------------------------------------------------

    async def run(self) -> None:
        """Feed every message the bus keeps into the table, until the bus closes."""
        async for inbound in self._bus.messages():
            self.receive(inbound)

    async def caught_up(self, timeout_s: float) -> bool:
        """Wait until a peer message sent just now arrives, so the table holds everything the
        peers said while this process was not reading (stopped, starved), queued before it;
        False if none came within ``timeout_s`` (no peer is talking). Reads no clock (a replay
        re-runs the receives with the clock reads the trail recorded)."""
        heard = self.fresh_heard
        try:
            async with asyncio.timeout(timeout_s):
                while self.fresh_heard == heard:
                    self._fresh.clear()
                    await self._fresh.wait()
        except TimeoutError:
            return False
        return True

    def receive(self, inbound: InboundMessage) -> None:
        """One message from the bus."""
        m = inbound.message
        if inbound.age_s <= FRESH_AGE_S:
            self.fresh_heard += 1
            self._fresh.set()
        now_s = self.now_s()
        transit_s = self._transit_s(inbound)
        if isinstance(m, UavStateMsg):
            x, y = m.position_cells
            step_velocity = self._cells_per_step(m.velocity_ned.to_core())
            self.table.update_state(
                m.sysid, x, y, m.role, now_s, step_velocity, transit_s, m.step, m.chase_s
            )
        elif isinstance(m, UavStatusMsg):
            if m.status == "offline":
                self.table.set_offline(m.sysid)
        elif isinstance(m, TargetMsg):
            point = self._frame.ned_to_point(m.position_ned.to_core())
            velocity = m.velocity_ned.to_core() if m.velocity_ned is not None else None
            # A relayed sighting is as old as the peer says plus its time in transit: dated so,
            # it never displaces a newer sighting of our own.
            as_of_s = now_s - (m.age_s * self._speed + transit_s)
            dated = DatedPoint(point[0], point[1], as_of_s)
            if self.gate.judge(
                m.sysid, dated, now_s, self._trackers(), self._own_position
            ).accepted:
                sighting = self._sighting(point, velocity, m.source_sysid, as_of_s)
                self.table.update_sighting(sighting, now_s)
                self.updated.set()
        elif isinstance(m, VtAssignmentMsg):
            # who may assign us a slot (the main hunter we elect) is the pursuer's to judge
            self.table.update_assignment(m.to_core(), now_s, age_s=transit_s)
            self.updated.set()
        elif isinstance(m, ObstaclesMsg):
            reporter = self._dated_peer(m.sysid)
            verdict = self.reports.judge(m.sysid, m.to_core(), now_s - transit_s, now_s, reporter)
            if verdict.cells:
                self.table.add_obstacles(m.sysid, verdict.cells)
        elif isinstance(m, EventMsg):
            self._on_event(m, now_s - transit_s, now_s)

    def _on_event(self, m: EventMsg, as_of_s: float, now_s: float) -> None:
        if m.event == "aborted":
            self.table.set_offline(m.sysid)  # one tracker fewer; the chase goes on
            return
        if m.event not in ENDING_EVENTS:
            return
        by = m.details.get("by", m.sysid)
        claimer = int(by) if isinstance(by, int | float) else m.sysid
        target = self.gate.estimate
        if m.event == "caught":
            verdict = self.claims.judge(claimer, as_of_s, now_s, self._dated_peer(claimer), target)
        else:
            verdict = self.claims.judge_escape(m.sysid, as_of_s, now_s, target)
        if verdict.accepted:
            step = m.details.get("step")
            said = step if isinstance(step, int) and not isinstance(step, bool) else None
            self.table.mark_ended(m.event, claimer, said)
        else:
            log.warning(
                "uav %d: %s claim by UAV %d rejected (%s)",
                self._sysid,
                m.event,
                claimer,
                verdict.reason,
            )

    def _dated_peer(self, sysid: int) -> DatedPoint | None:
        state = self.table.peers.get(sysid)
        return None if state is None else DatedPoint(state.x, state.y, state.as_of_s)

    def _trackers(self) -> dict[int, DatedPoint]:
        fleet = {s: DatedPoint(p.x, p.y, p.as_of_s) for s, p in self.table.peers.items()}
        if self._own_position is not None:
            fleet[self._sysid] = self._own_position
        return fleet

    def own_position(self, x: float, y: float) -> None:
        """Where this tracker is now (cells): sightings on top of us are judged against it."""
        self._own_position = DatedPoint(x, y, self.now_s())

    def fleet_chase_s(self) -> float | None:
        """The chase clock the fleet is at (simulated seconds since its step 0), from the fresh
        peers' reports moved on to now (``fleet_steps.fleet_chase_s``: their upper median),
        None without any. A peer that says only its step (a recording from before the chase
        clock was on the wire) counts as at the start of that step, moved on by whole steps."""
        now_s, tick_s = self.now_s(), self._tick_s

        def moved_on(p: PeerState) -> float | None:
            if p.chase_s is not None:
                return p.chase_s + (now_s - p.as_of_s)
            if p.step is not None:
                return (p.step + int((now_s - p.as_of_s) / tick_s)) * tick_s
            return None

        fresh = (
            moved_on(p)
            for p in self.table.peers.values()
            if now_s - p.as_of_s <= self.table.freshness.live_s
        )
        return fleet_chase_s(c for c in fresh if c is not None)

    def drops(self) -> dict[str, dict[str, int]]:
        """Everything refused, by checker and reason (for result.json)."""
        return {
            "sightings": dict(self.gate.drops),
            "obstacle_reports": dict(self.reports.drops),
            "obstacle_cells": dict(self.reports.cell_drops),
            "claims": dict(self.claims.drops),
            "adsb": {"other_traffic": self.other_traffic} if self.other_traffic else {},
        }

    def own_sighting(self, sighting: TargetSighting) -> None:
        """Our ADS-B receiver saw an aircraft: the target goes into the table now and onto the
        bus next tick; any other traffic is only counted."""
        if not self.identity.matches(sighting):
            self.other_traffic += 1
            return
        self._own_sighting = sighting
        own = self._sighting(sighting.position_cells, sighting.velocity_ned, self._sysid)
        self.gate.own(DatedPoint(own.x, own.y, own.as_of_s))
        self.table.update_sighting(own, self.now_s())
        self.updated.set()

    def sensed(self, cells: Iterable[Cell]) -> None:
        """Obstacle cells our own sensor found; each is published once, at the next tick."""
        self._sensed_since_publish.update(cells)

    # -- what a tick reads ---------------------------------------------------------------------

    def target(self) -> TargetObs | None:
        """The freshest target sighting, moved on to now (None if none is fresh)."""
        return self.table.target(self.now_s())

    def fresh_sighting(self) -> Sighting | None:
        """The newest sighting as reported, if it is still fresh."""
        return self.table.fresh_sighting(self.now_s())

    def peers(self) -> tuple[PeerObs, ...]:
        """The fresh peers, moved on to now."""
        return self.table.live_peers(self.now_s())

    def neighbours(self) -> tuple[Neighbour, ...]:
        """The peers as the separation guard sees them: the fresh ones moved on to now, with the
        velocity they reported (cells per step), and the ones gone silent (``PeerTable.ghosts``)
        standing where they last were, moved on by at most a tick of their velocity (their
        vehicle brakes to a hold). A fresh peer whose report is more than a tick old is listed
        twice: moved on, and held as a ghost would be."""
        now_s, tick_s = self.now_s(), self._tick_s
        fresh: list[Neighbour] = []
        for p in sorted(self.table.peers.values(), key=lambda p: p.sysid):
            if now_s - p.as_of_s > self.table.freshness.live_s:
                continue
            steps = max(0.0, now_s - p.as_of_s) / tick_s
            fresh.append(Neighbour(p.sysid, p.x + p.vx * steps, p.y + p.vy * steps, p.vx, p.vy))
            if steps > 1.0 and (p.vx or p.vy):
                # A report a tick overdue may come from a companion that lost its link and
                # holds (a blind tracker does): until it is heard again it may be anywhere
                # between, so the guard keeps away from where it would have stopped as well.
                fresh.append(Neighbour(p.sysid, p.x + p.vx, p.y + p.vy))
        ghosts = tuple(Neighbour(p.sysid, p.x + p.vx, p.y + p.vy) for p in self.table.ghosts(now_s))
        return (*fresh, *ghosts)

    def heard(self) -> tuple[int, int]:
        """``(heard, counted)`` trackers (``PeerTable.heard``)."""
        return self.table.heard(self.now_s())

    def assignment(self, step: int) -> VtAssignment | None:
        """The main hunter's assignment if still fresh, stamped with ``step``."""
        return self.table.fresh_assignment(self.now_s(), step)

    def take_obstacles(self) -> tuple[ReportedCells, ...]:
        """The obstacle cells peers shared since the last call (judged plausible), per peer."""
        return self.table.take_obstacles()

    @property
    def ended(self) -> tuple[str, int | None] | None:
        """``(outcome, by)`` once a peer announced the end of the chase, else None."""
        return self.table.ended

    @property
    def ended_step(self) -> int | None:
        """The step the announcer said the chase ended at, if it said one (unchecked)."""
        return self.table.ended_step

    # -- outbound ------------------------------------------------------------------------------

    async def publish(
        self,
        *,
        position_ned: LocalNED,
        position_cells: tuple[float, float],
        velocity_ned: VelocityNED | None,
        decision: Decision,
        step: int | None = None,
        chase_s: float | None = None,
    ) -> None:
        """This tick's messages: our state, our newest own sighting (once), the obstacle cells
        not published before, and the assignment when we are the main hunter."""
        bus = self._bus
        await bus.publish_state(
            position_ned=position_ned,
            position_cells=position_cells,
            velocity_ned=velocity_ned or _STILL,
            role=decision.role,
            planner=decision.planner or "-",
            status="tracking",
            step=step,
            chase_s=chase_s,
            goal=decision.goal,
        )
        sighting, self._own_sighting = self._own_sighting, None
        if sighting is not None:
            await bus.publish_target(
                cell=sighting.cell,
                position_ned=sighting.position_ned,
                velocity_ned=sighting.velocity_ned,
                source_sysid=self._sysid,
                age_s=max(0.0, self._clock() - sighting.time_s),
            )
        new_cells = sorted(self._unpublished_obstacles())
        if new_cells:
            await bus.publish_obstacles(new_cells)
        assignment = decision.vt_assignment
        if assignment is not None and assignment.main == self._sysid:
            await bus.publish_assignment(assignment)

    def _unpublished_obstacles(self) -> set[Cell]:
        fresh = self._sensed_since_publish - self._published_obstacles
        self._published_obstacles |= fresh
        self._sensed_since_publish = set()
        return fresh

    # -- conversions ---------------------------------------------------------------------------

    def _transit_s(self, inbound: InboundMessage) -> float:
        # The bus's age does not trust the sender's clock (drones without NTP disagree by
        # seconds); in wall seconds, made simulated here.
        return min(MAX_TRANSIT_S, max(0.0, inbound.age_s)) * self._speed

    def _cells_per_step(self, velocity: VelocityNED) -> tuple[float, float]:
        scale = self._cells_per_step_per_m_s
        return (velocity.east_m_s * scale, velocity.north_m_s * scale)

    def _sighting(
        self,
        cells: tuple[float, float],
        velocity: VelocityNED | None,
        source_sysid: int,
        as_of_s: float | None = None,
    ) -> Sighting:
        vx = vy = None
        if velocity is not None:
            vx, vy = self._cells_per_step(velocity)
        return Sighting(
            x=cells[0],
            y=cells[1],
            vx=vx,
            vy=vy,
            source_sysid=source_sysid,
            as_of_s=self.now_s() if as_of_s is None else as_of_s,
        )
