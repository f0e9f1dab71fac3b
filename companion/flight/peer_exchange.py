"""The peer exchange of one tracker: bus messages into the peer table, decisions onto the bus.

Inbound, every message the bus kept (on an authenticated bus: signed by its author, in the
author's own ``uav/<sysid>/`` subtree, neither a replay nor implausibly stamped; see
``companion/adapters/peer_bus.py``) becomes a ``PeerTable`` update, dated by when its data was
true: the arrival time minus the bus's transit age (capped) and, for a relayed sighting, minus
the age its sender reported. Outbound, each tick publishes this tracker's state, its own newest
sighting, the obstacle cells it sensed that were never published, and, when it is the main
hunter, its virtual-target assignment.

Times. The injected clock gives wall seconds (the link's clock: own sightings are dated on it);
the table keeps simulated seconds, ``speed`` per wall second, so its staleness rule
(``companion/core/peers.py``) is the same in ticks at every ``--speed``. Wire ages stay in wall
seconds: sender and receiver fly at the same speed.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from companion.adapters.peer_bus import InboundMessage, PeerBus
from companion.core.decision import Decision
from companion.core.geometry import GridFrame, LocalNED
from companion.core.grid import Cell
from companion.core.mission import Mission
from companion.core.observation import PeerObs, TargetObs
from companion.core.peers import Freshness, PeerTable, Sighting
from companion.core.vtbt import VtAssignment
from companion.protocol.peer_wire import (
    EventMsg,
    ObstaclesMsg,
    TargetMsg,
    UavStateMsg,
    UavStatusMsg,
    VtAssignmentMsg,
)
from companion.protocol.sensing import TargetSighting
from companion.protocol.vehicle_state import VelocityNED

#: A transit age beyond this (wall seconds) is taken as this: one odd delivery (a clock step the
#: lag window has not forgotten yet) must not age data without bound.
MAX_TRANSIT_S = 5.0
#: The events that end the chase for every tracker.
ENDING_EVENTS = frozenset({"caught", "escaped", "aborted"})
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
        self._bus = bus
        self._sysid = bus.sysid
        self._frame = frame
        self._clock = clock
        self._speed = speed
        # MAVLink velocities are m/s of simulated time; the core wants cells per step.
        self._cells_per_step_per_m_s = tick_s / mission.map.cell_m
        self.table = PeerTable(bus.sysid, Freshness.for_mission(tick_s, speed))
        self._own_sighting: TargetSighting | None = None
        self._sensed_since_publish: set[Cell] = set()
        self._published_obstacles: set[Cell] = set()

    def now_s(self) -> float:
        """Now in simulated seconds, the table's time."""
        return self._clock() * self._speed

    # -- inbound -------------------------------------------------------------------------------

    async def run(self) -> None:
        """Feed every message the bus keeps into the table, until the bus closes."""
        async for inbound in self._bus.messages():
            self.receive(inbound)

    def receive(self, inbound: InboundMessage) -> None:
        """One message from the bus."""
        m = inbound.message
        now_s = self.now_s()
        transit_s = self._transit_s(inbound)
        if isinstance(m, UavStateMsg):
            x, y = m.position_cells
            step_velocity = self._cells_per_step(m.velocity_ned.to_core())
            self.table.update_state(m.sysid, x, y, m.role, now_s, step_velocity, transit_s)
        elif isinstance(m, UavStatusMsg):
            if m.status == "offline":
                self.table.set_offline(m.sysid)
        elif isinstance(m, TargetMsg):
            point = self._frame.ned_to_point(m.position_ned.to_core())
            velocity = m.velocity_ned.to_core() if m.velocity_ned is not None else None
            # A relayed sighting is as old as the peer says plus its time in transit: dated so,
            # it never displaces a newer sighting of our own.
            age_s = m.age_s * self._speed + transit_s
            sighting = self._sighting(point, velocity, m.source_sysid, now_s - age_s)
            self.table.update_sighting(sighting, now_s)
        elif isinstance(m, VtAssignmentMsg):
            self.table.update_assignment(m.to_core(), now_s, age_s=transit_s)
        elif isinstance(m, ObstaclesMsg):
            self.table.add_obstacles(m.to_core())
        elif isinstance(m, EventMsg) and m.event in ENDING_EVENTS:
            by = m.details.get("by", m.sysid)
            self.table.mark_ended(m.event, int(by) if isinstance(by, int | float) else m.sysid)

    def own_sighting(self, sighting: TargetSighting) -> None:
        """Our ADS-B receiver saw the target: into the table now, onto the bus next tick."""
        self._own_sighting = sighting
        own = self._sighting(sighting.position_cells, sighting.velocity_ned, self._sysid)
        self.table.update_sighting(own, self.now_s())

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

    def assignment(self, step: int) -> VtAssignment | None:
        """The main hunter's assignment if still fresh, stamped with ``step``."""
        return self.table.fresh_assignment(self.now_s(), step)

    def take_obstacles(self) -> tuple[Cell, ...]:
        """The obstacle cells peers shared since the last call, sorted."""
        return self.table.take_obstacles()

    @property
    def ended(self) -> tuple[str, int | None] | None:
        """``(outcome, by)`` once a peer announced the end of the chase, else None."""
        return self.table.ended

    # -- outbound ------------------------------------------------------------------------------

    async def publish(
        self,
        *,
        position_ned: LocalNED,
        position_cells: tuple[float, float],
        velocity_ned: VelocityNED | None,
        decision: Decision,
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
